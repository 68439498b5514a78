"""Savable sets under speed and acceleration limits.

Modules: :mod:`verify.savable.estimate` (labels, SOS inner estimates), :mod:`verify.savable.sos`
(the SOS machinery), :mod:`verify.savable.slices` (figure slices).
"""

from verify.savable.estimate import (  # noqa: F401
    clopper_pearson_upper, sample_states, label_closed_form, label_by_simulation, SOSEstimate,
    fit_savable_sos, Validation, validate_estimate, SavableReport, estimate_savable,
    goal_safe_error,
)

__all__ = [
    'clopper_pearson_upper', 'sample_states', 'label_closed_form', 'label_by_simulation',
    'SOSEstimate', 'fit_savable_sos', 'Validation', 'validate_estimate', 'SavableReport',
    'estimate_savable', 'goal_safe_error',
]
