r"""The ``potnav`` command.

Subcommands
-----------
``demo``      the built-in maze: deployment, kinematic and dynamic runs, paper figures
``simulate``  simulate a deployment of a user's free space from given starts
``bench``     benchmarks, each printed as a ratio against a baseline run alongside
``certify``   build or load a deployment, run every check, write the certificate and report
``report``    re-render a certificate's report from ``certificate.json``
``fuzz``      search the paper's lemmas and our construction claims for counterexamples

Exit codes: 0 success, 1 a run that completed but did not succeed (a check
that does not hold, a start that did not reach the goal) or an internal error
(one line on stderr naming a log file with the traceback), 2 bad input
(one-line message on stderr), 130 interrupted (SIGINT; one line).

Every command that writes files writes them through
:func:`verify.outdir.output_folder`: ``--out`` is checked before any work, the
run is written into a temporary folder beside it and swapped in only when it
completes, so a folder never mixes two runs and an interrupted run leaves the
old one untouched.

Modules: :mod:`~verify.cli.parser` (the parser and its argument types), :mod:`~verify.cli.given` (options given, options a command would
ignore), :mod:`~verify.cli.entry` (``main``, the dispatch), :mod:`~verify.cli.errors` (one line
and an exit code for every failure), :mod:`~verify.cli.common` (what the runners share) and one
runner a command: :mod:`~verify.cli.cmd_certify` (``certify``, ``kbounds``),
:mod:`~verify.cli.cmd_report`, :mod:`~verify.cli.cmd_simulate`.  The entry point is
``verify.cli:main``; ``python -m verify.cli`` runs it too.
"""

from verify.cli.parser import parse_point
from verify.cli.cmd_certify import deployment_json
from verify.cli.cmd_simulate import read_starts
from verify.cli.entry import main
from verify.cli.given import given_options
from verify.cli.parser import build_parser, version

__all__ = ["build_parser", "deployment_json", "given_options", "main", "parse_point", "read_starts", "version"]
