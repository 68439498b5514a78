"""Lemma 3.4 by the velocity-error route (MATH.md section 5): the trajectory leaves only through the outlet.

Modules: :mod:`verify.edecay.certificate` (the certificate and its branch and bound),
:mod:`verify.edecay.geometry` (inlet distances, the domain D_e, enclosures on boxes),
:mod:`verify.edecay.compare` (beside the orientation route on sampled states).  The per-cell glue
(:func:`verify.certify.searches.cell_edecay`, ``edecay_check``) lives with the other per-cell work,
so this package imports nothing of :mod:`verify.certify`.
"""

from verify.edecay.certificate import EDecayCertificate, edecay_certificate
from verify.edecay.compare import compare_routes, sample_states
from verify.edecay.geometry import unit_exit_certified

__all__ = ["EDecayCertificate", "edecay_certificate", "compare_routes", "sample_states", "unit_exit_certified"]
