"""A sound minimum gain K for a cell (MATH.md section 6): the bound, its symbolic ratio, figure data.

Modules: :mod:`verify.gain.bound` (domain, boxes, branch and bound, falsifier, curves),
:mod:`verify.gain.symbolic` (sympy derivation of the ratio A/B), :mod:`verify.gain.mpfield`
(a 60-digit reference field), :mod:`verify.gain.kbounds` (figure data of ``potnav kbounds``).
"""

from verify.gain.bound import (  # noqa: F401
    GainBound, GainCurve, GainMap, gain_bound, gain_curve_delta, gain_curve_theta, ratio_at,
    required_gain_map, omega_contains,
)

__all__ = [
    'GainBound', 'GainCurve', 'GainMap', 'gain_bound', 'gain_curve_delta', 'gain_curve_theta',
    'ratio_at', 'required_gain_map', 'omega_contains',
]
