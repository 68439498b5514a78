"""The paper's lemmas and the construction's properties as executable, fuzzable claims.

Modules: :mod:`verify.lemmas.construction` (the paper's construction and its mutants),
:mod:`verify.lemmas.cases` (cases, results), :mod:`verify.lemmas.integrator` (the RK4 step and
runs in a cell), :mod:`verify.lemmas.predicates` (the lemmas' ``check_*`` predicates; their starts in
:mod:`verify.lemmas.starts`), :mod:`verify.lemmas.field_claims` (the construction's ``check_*``),
:mod:`verify.lemmas.claims` (claims: statement, strategy, predicate), :mod:`verify.lemmas.runner`
(:func:`run_claim`), :mod:`verify.lemmas.fuzz` (Hypothesis strategies of cells),
:mod:`verify.lemmas.hypothesis_hook` (the one hook into Hypothesis internals),
:mod:`verify.lemmas.fuzz_cli` (``potnav fuzz``).
"""

from verify.lemmas.cases import Case, ClaimResult, evaluable
from verify.lemmas.claims import CLAIMS, Claim, case_strategy, claim_ids
from verify.lemmas.construction import MUTANTS, PAPER, Construction
from verify.lemmas.integrator import Trajectory, integrate
from verify.lemmas.runner import ClaimReport, run_claim, search_settings

__all__ = ["CLAIMS", "Claim", "case_strategy", "claim_ids", "MUTANTS", "PAPER", "Construction", "Case", "ClaimResult",
           "evaluable", "Trajectory", "integrate", "ClaimReport", "run_claim", "search_settings"]
