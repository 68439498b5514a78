"""Checks of a deployment: order, exact geometry, hand-offs, hybrid runs, the independent recheck.

Modules: :mod:`verify.checks.order` (graph and geometry checks), :mod:`verify.checks.exact_geometry`
(exact predicates on float input), :mod:`verify.checks.handoff` (hand-offs between cells),
:mod:`verify.checks.hybrid_check` (the hybrid automaton run from random starts),
:mod:`verify.checks.recheck` (``potnav recheck``, standard library only).
Nothing is imported here: import the module you need.
"""
