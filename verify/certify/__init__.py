"""``potnav certify``: build or load a deployment, run every check, write the certificate.

Modules: :mod:`verify.certify.driver` (the driver and the CLI glue).
"""

from verify.certify.driver import (  # noqa: F401
    certify, cell_field_checks, cell_gain, cell_savable_check, CERTIFICATE_FORMAT,
    GAIN_DEFAULTS, MAX_DELTA_FRAC, check_gain_options, SAVABLE_DEFAULTS,
    SAVABLE_FIGURES_MAX_CELLS, load_input, write_certificate,
)

__all__ = [
    'certify', 'cell_field_checks', 'cell_gain', 'cell_savable_check', 'CERTIFICATE_FORMAT',
    'GAIN_DEFAULTS', 'MAX_DELTA_FRAC', 'check_gain_options', 'SAVABLE_DEFAULTS',
    'SAVABLE_FIGURES_MAX_CELLS', 'load_input', 'write_certificate',
]
