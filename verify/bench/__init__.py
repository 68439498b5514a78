"""Benchmarks run by ``potnav bench`` (ratios against baselines run in the same process).

Modules: :mod:`verify.bench.bench` (the three core benchmarks), :mod:`verify.bench.gain_bench`,
:mod:`verify.bench.edecay_bench`, :mod:`verify.bench.savable_bench`, :mod:`verify.bench.maps` (occupancy grids),
:mod:`verify.bench.scale` (generated maps), :mod:`verify.bench.controller` (the Controller).
"""

from verify.bench.bench import (  # noqa: F401
    SUITES, run_bench, bench_field, bench_simulation, bench_decomposition, bench_growth,
    growth_exponent, holey_free_space, solve_ivp_trajectory,
)

__all__ = [
    'SUITES', 'run_bench', 'bench_field', 'bench_simulation', 'bench_decomposition', 'bench_growth',
    'growth_exponent', 'holey_free_space', 'solve_ivp_trajectory',
]
