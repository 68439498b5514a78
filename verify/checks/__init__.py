"""Checks of a deployment: order, exact geometry, hand-offs, hybrid runs.

Modules: :mod:`verify.checks.order` (graph and geometry checks), :mod:`verify.checks.automaton_checks`
(the automaton's partial order and guards, re-exported by ``order``), :mod:`verify.checks.exact_geometry`
(exact predicates on float input), :mod:`verify.checks.exact_partition` (the exact partition check,
shared segments), :mod:`verify.checks.handoff` (hand-offs between cells; their interval proof in
:mod:`verify.checks.outlet_proof`), :mod:`verify.checks.hybrid_check` (the hybrid automaton run from
random starts).
The independent checker ``potnav recheck`` is :mod:`verify.recheck`.
Nothing is imported here: import the module you need.
"""
