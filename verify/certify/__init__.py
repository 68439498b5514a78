"""``potnav certify``: build or load a deployment, run every check, write the certificate.

Modules: :mod:`verify.certify.driver` (loading, the phases, the files),
:mod:`verify.certify.cellrun` (the run over cells through an executor, in chunks, and the merge
per check), :mod:`verify.certify.document` (the certificate document and its canonical text) and
:mod:`verify.certify.cells` (the per-cell work: one frozen :class:`CellTask` in, plain data out).
"""

from verify.certify.driver import (  # noqa: F401
    certify, CERTIFICATE_FORMAT, SAVABLE_FIGURES_MAX_CELLS, SPEED_PROFILES, load_input,
    write_certificate,
)
from verify.certify.cells import (  # noqa: F401
    CellTask, run_cell_task, cell_field_checks, cell_savable_check, cell_gain, cell_edecay,
    gain_check, edecay_check, check_gain_options, GAIN_DEFAULTS, MAX_DELTA_FRAC,
    SAVABLE_DEFAULTS,
)

__all__ = [
    'certify', 'CERTIFICATE_FORMAT', 'SAVABLE_FIGURES_MAX_CELLS', 'SPEED_PROFILES',
    'load_input', 'write_certificate', 'CellTask', 'run_cell_task', 'cell_field_checks',
    'cell_savable_check', 'cell_gain', 'cell_edecay', 'gain_check', 'edecay_check',
    'check_gain_options', 'GAIN_DEFAULTS', 'MAX_DELTA_FRAC', 'SAVABLE_DEFAULTS',
]
