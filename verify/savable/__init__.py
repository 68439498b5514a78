"""Savable sets under speed and acceleration limits.

Modules: :mod:`verify.savable.labels` (labels of sampled states, the sampling bound),
:mod:`verify.savable.fit` (the SOS inner estimate of a cell and its validation),
:mod:`verify.savable.estimate` (the per-cell report, the goal-cell closed form),
:mod:`verify.savable.sos` (the SOS machinery), :mod:`verify.savable.levels` (SOS-certified
sublevel sets), :mod:`verify.savable.slices` (figure slices).  Hand-offs between cells are
in :mod:`verify.checks.handoff`.
"""

from verify.savable.estimate import (
    estimate_savable,
    fit_savable_sos,
    goal_safe_error,
    SavableReport,
    SOSEstimate,
    validate_estimate,
    Validation,
)
from verify.savable.labels import (  # noqa: F401
    clopper_pearson_upper, label_by_simulation, label_closed_form, OnCell, sample_states,
    sim_deployment,
)

__all__ = [
    'estimate_savable', 'fit_savable_sos', 'goal_safe_error', 'SavableReport', 'SOSEstimate',
    'validate_estimate', 'Validation', 'clopper_pearson_upper', 'label_by_simulation',
    'label_closed_form', 'OnCell', 'sample_states', 'sim_deployment',
]
