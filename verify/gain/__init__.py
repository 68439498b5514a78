"""A sound minimum gain K for a cell (MATH.md section 6): the bound, its domain, curves, figure data.

Modules: :mod:`verify.gain.bound` (the result and the branch and bound beside a falsifier),
:mod:`verify.gain.boxes` (the boxes: cover, bounds, samples, splits, the recorded tree's decoder),
:mod:`verify.gain.falsifier` (local maximization of A/B),
:mod:`verify.gain.ratio` (the reduced ratio A/B and its box bounds), :mod:`verify.gain.domain`
(the domain Omega), :mod:`verify.gain.curves` (K_min curves, the sampled heat map),
:mod:`verify.gain.symbolic` (sympy derivation of the ratio), :mod:`verify.gain.mpfield`
(a 60-digit reference field), :mod:`verify.gain.kbounds` (figure data of ``potnav kbounds``).
"""

from verify.gain.bound import GainBound, gain_bound
from verify.gain.boxes import decode_boxes
from verify.gain.curves import GainCurve, GainMap, gain_curve_delta, gain_curve_theta, required_gain_map
from verify.gain.domain import omega_contains
from verify.gain.ratio import ratio_at

__all__ = ["GainBound", "gain_bound", "decode_boxes", "GainCurve", "GainMap", "gain_curve_delta", "gain_curve_theta",
           "required_gain_map", "omega_contains", "ratio_at"]
