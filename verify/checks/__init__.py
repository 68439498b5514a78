"""Checks of a deployment: order, exact geometry, hand-offs, hybrid runs.

Modules: :mod:`verify.checks.order` (graph and geometry checks), :mod:`verify.checks.exact_geometry`
(exact predicates on float input), :mod:`verify.checks.handoff` (hand-offs between cells),
:mod:`verify.checks.hybrid_check` (the hybrid automaton run from random starts).
The independent checker ``potnav recheck`` is :mod:`verify.recheck`.
Nothing is imported here: import the module you need.
"""
