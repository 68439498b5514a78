"""Lemma 3.4 by the velocity-error route (MATH.md section 5): :mod:`verify.edecay.certificate`.
"""

from verify.edecay.certificate import (  # noqa: F401
    EDecayCertificate, cell_edecay, compare_routes, edecay_certificate, edecay_check,
    sample_states, unit_exit_certified,
)

__all__ = [
    'EDecayCertificate', 'cell_edecay', 'compare_routes', 'edecay_certificate', 'edecay_check',
    'sample_states', 'unit_exit_certified',
]
