"""HyST (an external client, ``<repo>/../shared/tools/hyst``) and its pysim output, for the tests.

HyST is located beside the repository (``<repo>/../shared/tools/hyst/Hyst.jar``) or under
``$POTNAV_SHARED/tools/hyst`` (the maps are the package's, :func:`potnav.examples.data_path`).  Every
call of the jar costs seconds of start-up, so calls are batched in one JVM through
HyST's own ``Hyst.runWithArguments`` (a single-file Java launcher, compiled on the fly).

A pysim model (Python printed by HyST) is evaluated vectorised: the lambdas HyST wrote are
recompiled from the file's syntax tree with ``and`` turned into ``&`` and ``math`` bound
to numpy, so HyST's expressions are evaluated as HyST printed them, by Python.
"""

from __future__ import annotations

import ast
import importlib.machinery
import importlib.util
import os
import re
import resource
import shutil
import subprocess
import sys
import types
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

_BATCH = """
import com.verivital.hyst.main.Hyst;
import java.lang.management.ManagementFactory;
import java.nio.file.*;

public class HystBatch {
    public static void main(String[] a) throws Exception {
        for (String line : Files.readAllLines(Paths.get(a[0]))) {
            if (line.isEmpty()) continue;
            long t0 = System.nanoTime(), c0 = ManagementFactory.getThreadMXBean().getCurrentThreadCpuTime();
            int rc = Hyst.runWithArguments(line.split("\\t", -1));
            long cpu = ManagementFactory.getThreadMXBean().getCurrentThreadCpuTime() - c0;
            System.out.println("HYSTBATCH rc=" + rc + " ms=" + (System.nanoTime() - t0) / 1000000 + " cpu_ms=" + cpu / 1000000);
            System.out.flush();
        }
    }
}
"""


def _shared_candidates(*parts) -> list[Path]:
    out = [REPO.parent / "shared" / Path(*parts)]
    if os.environ.get("POTNAV_SHARED"):
        out.insert(0, Path(os.environ["POTNAV_SHARED"]) / Path(*parts))
    return out


def hyst_dir() -> Path | None:
    """The HyST folder (with ``Hyst.jar`` and ``hybridpy``), or ``None``."""
    for d in _shared_candidates("tools", "hyst"):
        if (d / "Hyst.jar").is_file() and (d / "hybridpy").is_dir():
            return d
    return None


def hyst_missing() -> str | None:
    """Why HyST cannot run here (a sentence), or ``None``."""
    if shutil.which("java") is None:
        return "java is not installed"
    if hyst_dir() is None:
        return "HyST is absent (<repo>/../shared/tools/hyst/Hyst.jar, or $POTNAV_SHARED/tools/hyst)"
    try:
        import future  # noqa: F401  (hybridpy needs it)
    except ImportError:
        return "the 'future' package (HyST's pysim needs it) is not installed"
    return None


#: JVM heap (10 GiB; the default is a quarter of the memory): HyST's HyCreate printer expands nonlinear invariants
#: into large trees; on arena-merged with limits (32 MB) its JVM reached 10.8 GB resident and printed 524 MB.
HEAP = "-Xmx10g"


def run_hyst(jobs: list[list[str]], workdir: Path, *, timeout: float = 7200.0) -> list[int]:
    """Run HyST once per job (its command-line arguments) in one JVM; the exit codes.

    ``<workdir>/hyst.log`` keeps HyST's output with one ``HYSTBATCH rc=.. ms=.. cpu_ms=..`` line per
    job (wall and the batch thread's CPU milliseconds; :func:`hyst_times` reads them) and a last
    ``HYSTBATCH jvm_cpu_s=..`` line: the whole JVM's CPU seconds (compiler and GC threads included).
    """
    workdir = Path(workdir)
    src = workdir / "HystBatch.java"
    src.write_text(_BATCH)
    (workdir / "jobs.txt").write_text("".join("\t".join(j) + "\n" for j in jobs))
    jar = hyst_dir() / "Hyst.jar"
    log = workdir / "hyst.log"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    with open(log, "w") as out:  # streamed: the times of the jobs done survive a timeout
        try:
            subprocess.run(["java", "-Xss256m", HEAP, "-cp", str(jar), str(src), str(workdir / "jobs.txt")],
                           cwd=workdir, stdout=out, stderr=subprocess.STDOUT, timeout=timeout, check=False)
        finally:
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
            out.write(f"HYSTBATCH jvm_cpu_s={cpu:.1f}\n")
    text = log.read_text(errors="replace")
    codes = [int(m) for m in re.findall(r"^HYSTBATCH rc=(-?\d+)", text, re.MULTILINE)]
    if len(codes) != len(jobs):
        raise RuntimeError(f"HyST batch ended early: {text[-4000:]}")
    return codes


def hyst_times(workdir: Path) -> list[tuple[int, int]]:
    """(wall ms, CPU ms) of each job of the last batch run in ``workdir``."""
    text = (Path(workdir) / "hyst.log").read_text(errors="replace")
    return [(int(a), int(b)) for a, b in re.findall(r"^HYSTBATCH rc=-?\d+ ms=(\d+) cpu_ms=(\d+)", text, re.MULTILINE)]


def hyst_job(xml: Path, cfg: Path, out: Path, printer: str, *params: str) -> list[str]:
    """Arguments of one HyST call: read ``xml``/``cfg``, print with ``printer`` to ``out``."""
    return ["-i", str(xml), str(cfg), "-o", str(out), "-t", printer, " ".join(params)]


class _Vectorise(ast.NodeTransformer):
    """``a and b`` -> ``(a) & (b)``; ``a or b`` -> ``(a) | (b)`` (elementwise on arrays)."""

    def visit_BoolOp(self, node):
        self.generic_visit(node)
        op = ast.BitAnd() if isinstance(node.op, ast.And) else ast.BitOr()
        out = node.values[0]
        for v in node.values[1:]:
            out = ast.BinOp(left=out, op=op, right=v)
        return ast.copy_location(out, node)


_MATH = types.SimpleNamespace(sqrt=np.sqrt, exp=np.exp, log=np.log, sin=np.sin, cos=np.cos, tan=np.tan,
                              pow=np.power, fabs=np.abs)


class PysimModel:
    """A HyST pysim model: vectorised flows, invariants and guards by mode name, and its automaton.

    Attributes
    ----------
    der, inv : dict
        Mode name -> function of states ``(M, 4)``: derivatives ``(M, 4)`` / bool ``(M,)``.
    guards : list of (str, str, function)
        ``(source, target, guard)`` in the order HyST wrote them.
    module : module
        The generated module itself (``define_ha``, ``define_init_states``, ``sim``).
    """

    def __init__(self, path: Path) -> None:
        path = Path(path)
        hp = str(hyst_dir() / "hybridpy")
        if hp not in sys.path:
            sys.path.insert(0, hp)
        tree = ast.parse(path.read_text())
        fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "define_ha")
        var_mode, self.der, self.inv, self.guards = {}, {}, {}, []
        pending = None
        for st in fn.body:
            if not isinstance(st, ast.Assign) or len(st.targets) != 1:
                continue
            tgt, val = st.targets[0], st.value
            if isinstance(tgt, ast.Name) and isinstance(val, ast.Call) and getattr(val.func, "attr", "") == "new_mode":
                var_mode[tgt.id] = val.args[0].value
            elif isinstance(tgt, ast.Name) and isinstance(val, ast.Call) and getattr(val.func, "attr", "") == \
                    "new_transition":
                pending = (var_mode[val.args[0].id], var_mode[val.args[1].id])
            elif isinstance(tgt, ast.Attribute) and isinstance(val, ast.Lambda):
                f = self._compile(val)
                if tgt.attr == "der":
                    self.der[var_mode[tgt.value.id]] = lambda s, f=f: np.stack(np.broadcast_arrays(
                        *f(0.0, s.T)), axis=-1)
                elif tgt.attr == "inv":
                    self.inv[var_mode[tgt.value.id]] = lambda s, f=f: np.broadcast_to(f(s.T), s.shape[:1])
                elif tgt.attr == "guard":
                    self.guards.append((*pending, lambda s, f=f: np.broadcast_to(f(s.T), s.shape[:1])))
        name = f"pysim_{abs(hash(str(path)))}"
        spec = importlib.util.spec_from_loader(name, importlib.machinery.SourceFileLoader(name, str(path)))
        self.module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(self.module)

    @staticmethod
    def _compile(node: ast.Lambda):
        expr = ast.fix_missing_locations(ast.Expression(_Vectorise().visit(node)))
        with np.errstate(all="ignore"):
            return eval(compile(expr, "<pysim>", "eval"), {"math": _MATH, "np": np})  # HyST's own output


def pysim_modes(text: str) -> tuple[int, int]:
    """Numbers of modes and transitions in a pysim model's text."""
    return len(re.findall(r"= ha\.new_mode\(", text)), len(re.findall(r"= ha\.new_transition\(", text))
