"""``potnav recheck`` / ``python -m verify.recheck``: the independent checker (see :mod:`verify.recheck.cli`).

It imports nothing of potnav and nothing of :mod:`verify` outside this package; no solver.
"""

from verify.recheck.base import CONFIRMED, NOT_RECHECKABLE, REJECTED, BadCertificate, Verdict
from verify.recheck.cli import add_arguments, format_table, main, recheck, recheck_file, run

__all__ = ["CONFIRMED", "REJECTED", "NOT_RECHECKABLE", "BadCertificate", "Verdict", "recheck", "recheck_file",
           "format_table", "add_arguments", "run", "main"]
