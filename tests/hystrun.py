"""HyST (an external client, ``<repo>/../shared/tools/hyst``) and its pysim output, for the tests.

HyST is located beside the repository (``<repo>/../shared/tools/hyst/Hyst.jar``) or under
``$POTNAV_SHARED/tools/hyst`` (the maps are the package's, :func:`potnav.examples.data_path`).  Every
JVM start and every parse of a large model costs seconds, so :func:`run_hyst` runs the jobs through a
small client on HyST's public API (``_CLIENT``, compiled with ``javac`` at test time): each model is
parsed once and printed by every printer asked for, in one or a few JVMs.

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

_CLIENT = """
import com.verivital.hyst.grammar.formula.Expression;
import com.verivital.hyst.importer.ConfigurationMaker;
import com.verivital.hyst.importer.SpaceExImporter;
import com.verivital.hyst.importer.TemplateImporter;
import com.verivital.hyst.ir.Configuration;
import com.verivital.hyst.main.Hyst;
import com.verivital.hyst.printers.*;
import com.verivital.hyst.printers.hycreate2.HyCreate2Printer;
import java.lang.management.ManagementFactory;
import java.lang.management.ThreadMXBean;
import java.nio.file.*;
import java.util.*;

/** Jobs (HyST's arguments, one line each): a model is parsed once for the consecutive jobs reading it. */
public class HystClient {
    static final ThreadMXBean T = ManagementFactory.getThreadMXBean();

    static ToolPrinter printer(String flag) {
        ToolPrinter[] all = {new FlowstarPrinter(), new DReachPrinter(), new HyCreate2Printer(),
                             new HyCompPrinter(), new SpaceExPrinter(), new PySimPrinter()};
        for (ToolPrinter p : all) if (p.getCommandLineFlag().equals(flag)) return p;
        return null;
    }

    static void times(String what, String out, int rc, long t0, long c0) {
        System.out.println(what + " rc=" + rc + " ms=" + (System.nanoTime() - t0) / 1000000 + " cpu_ms="
                           + (T.getCurrentThreadCpuTime() - c0) / 1000000 + " out=" + out);
        System.out.flush();
    }

    public static void main(String[] a) throws Exception {
        String model = null;
        Configuration config = null;
        for (String line : Files.readAllLines(Paths.get(a[0]))) {
            if (line.isEmpty()) continue;
            String[] f = line.split("\\\\t", -1);  // -i XML CFG -o OUT -t PRINTER PARAMS
            ToolPrinter p = f.length == 8 && f[0].equals("-i") && f[3].equals("-o") && f[5].equals("-t")
                            ? printer(f[6]) : null;
            long t0 = System.nanoTime(), c0 = T.getCurrentThreadCpuTime();
            if (p == null) {  // anything else: HyST's own command line
                times("HYSTBATCH", f.length > 4 ? f[4] : "", Hyst.runWithArguments(f), t0, c0);
                continue;
            }
            String key = f[1] + "\\\\t" + f[2];
            if (!key.equals(model)) {
                model = key;
                config = null;
                int rc = 0;
                try {
                    var doc = SpaceExImporter.importModels(f[2], f[1]);
                    config = ConfigurationMaker.fromSpaceEx(doc, TemplateImporter.createComponentTemplates(doc));
                } catch (Exception e) {
                    e.printStackTrace(System.out);
                    rc = 1;
                }
                times("HYSTPARSE", f[1], rc, t0, c0);
                t0 = System.nanoTime();
                c0 = T.getCurrentThreadCpuTime();
            }
            int rc = 1;
            if (config != null) {
                try {
                    Hyst.programArguments = Hyst.makeSingleArgument(f);
                    Expression.expressionPrinter = null;
                    p.setOutputFile(f[4]);
                    p.print(config.copy(), f[7], f[1]);
                    p.flush();
                    rc = 0;
                } catch (Exception e) {
                    e.printStackTrace(System.out);
                }
            }
            times("HYSTBATCH", f[4], rc, t0, c0);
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


#: Relative cost of a print per byte read (HyCreate writes each nonlinear condition 16 times) and of a parse.
_PRINT_COST, _PARSE_COST = {"hycreate": 3.0}, 0.5


def _shares(jobs: list[list[str]], processes: int) -> list[list[int]]:
    """The jobs split into at most ``processes`` lists, balanced by estimated cost (longest first).

    A list runs the jobs of one model one after the other, so it parses that model once; a model
    whose prints go to two lists is parsed in both.
    """
    size = {j[1]: Path(j[1]).stat().st_size for j in jobs}
    cost = [size[j[1]] * _PRINT_COST.get(j[6], 1.0) for j in jobs]
    shares: list = [{} for _ in range(max(1, min(processes, len(jobs))))]
    load = [0.0] * len(shares)
    for k in sorted(range(len(jobs)), key=lambda k: -cost[k]):
        key = tuple(jobs[k][1:3])
        total = [load[i] + cost[k] + (0.0 if key in shares[i] else _PARSE_COST * size[key[0]])
                 for i in range(len(shares))]
        i = total.index(min(total))
        shares[i].setdefault(key, []).append(k)
        load[i] = total[i]
    return [[k for group in s.values() for k in sorted(group)] for s in shares if s]


def _client(workdir: Path, jar: Path) -> list[str]:
    """The java command running the client (compiled once with javac, else from source)."""
    src = workdir / "HystClient.java"
    src.write_text(_CLIENT)
    java = ["java", "-Xss256m", HEAP, "-XX:+UseSerialGC"]
    if shutil.which("javac") is not None:
        subprocess.run(["javac", "-nowarn", "-cp", str(jar), "-d", str(workdir / "classes"), str(src)],
                       check=True, capture_output=True)
        return java + ["-cp", f"{jar}{os.pathsep}{workdir / 'classes'}", "HystClient"]
    return java + ["-cp", str(jar), str(src)]


def run_hyst(jobs: list[list[str]], workdir: Path, *, processes: int | None = None,
             timeout: float = 7200.0) -> list[int]:
    """Run HyST's printers for the jobs (HyST's command-line arguments each); the exit codes, in order.

    A small client (``_CLIENT``, compiled here against the jar; HyST's public API, none of its
    code) parses each model once and runs every printer reading it on a copy of the parsed
    configuration (the outputs are byte for byte those of ``java -jar Hyst.jar`` with the same
    arguments).  ``processes`` JVMs (default ``$POTNAV_HYST_PROCESSES``, else 1) share the models
    and run at once.  ``<workdir>/hyst.log`` keeps HyST's output with a ``HYSTPARSE`` line per
    model and a ``HYSTBATCH rc=.. ms=.. cpu_ms=.. out=..`` line per job (wall and the client
    thread's CPU milliseconds of the print alone; :func:`hyst_times` reads them), and a last
    ``HYSTBATCH jvm_cpu_s=..`` line: the JVMs' whole CPU seconds (compiler and GC threads included).
    """
    workdir = Path(workdir)
    if any(len(j) != 8 or j[0] != "-i" for j in jobs):
        raise ValueError("every job is hyst_job(...)'s arguments")
    if processes is None:
        processes = int(os.environ.get("POTNAV_HYST_PROCESSES", "1"))
    cmd = _client(workdir, hyst_dir() / "Hyst.jar")
    shares = _shares(jobs, processes)
    log = workdir / "hyst.log"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    procs, logs = [], []
    try:
        for k, share in enumerate(shares):
            (workdir / f"jobs{k}.txt").write_text("".join("\t".join(jobs[i]) + "\n" for i in share))
            logs.append(open(workdir / f"hyst{k}.log", "w"))  # streamed: the jobs done survive a timeout
            procs.append(subprocess.Popen(cmd + [str(workdir / f"jobs{k}.txt")], cwd=workdir, stdout=logs[-1],
                                          stderr=subprocess.STDOUT))
        for p in procs:
            p.wait(timeout=timeout)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
        for f in logs:
            f.close()
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        log.write_text("".join((workdir / f"hyst{k}.log").read_text(errors="replace") for k in range(len(logs)))
                       + f"HYSTBATCH jvm_cpu_s={cpu:.1f} processes={len(shares)}\n")
    text = log.read_text(errors="replace")
    done = dict((out, int(rc)) for rc, out in re.findall(r"^HYSTBATCH rc=(-?\d+) .*? out=(.*)$", text, re.MULTILINE))
    if any(j[4] not in done for j in jobs):
        raise RuntimeError(f"HyST batch ended early: {text[-4000:]}")
    return [done[j[4]] for j in jobs]


def hyst_times(workdir: Path) -> dict[str, tuple[int, int]]:
    """(wall ms, CPU ms) per output file of the last batch run in ``workdir`` (the print, not the parse)."""
    text = (Path(workdir) / "hyst.log").read_text(errors="replace")
    return {out: (int(a), int(b)) for a, b, out in
            re.findall(r"^HYSTBATCH rc=-?\d+ ms=(\d+) cpu_ms=(\d+) out=(.*)$", text, re.MULTILINE)}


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
