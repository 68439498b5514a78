"""The paper's lemmas as executable, fuzzable claims.

Modules: :mod:`verify.lemmas.claims` (claims, cases, predicates, runner), :mod:`verify.lemmas.fuzz`
(Hypothesis strategies of cells), :mod:`verify.lemmas.fuzz_cli` (``potnav fuzz``).
"""

from verify.lemmas.claims import (  # noqa: F401
    CLAIMS, MUTANTS, PAPER, Case, Claim, ClaimReport, ClaimResult, Construction, Trajectory,
    case_strategy, claim_ids, evaluable, integrate, run_claim, search_settings,
)

__all__ = [
    'CLAIMS', 'MUTANTS', 'PAPER', 'Case', 'Claim', 'ClaimReport', 'ClaimResult', 'Construction',
    'Trajectory', 'case_strategy', 'claim_ids', 'evaluable', 'integrate', 'run_claim',
    'search_settings',
]
