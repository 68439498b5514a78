"""The structure of docs/architecture.md holds: imports point one way, no circle, no private name crosses."""

from __future__ import annotations

import ast
import itertools

import networkx as nx
from helpers import ROOT


def _imports(package: str):
    """(importing module, imported module, names) for every ``from X import ...`` under ``package``."""
    for path in sorted((ROOT / package).rglob("*.py")):
        mod = ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                yield mod, node.module, [a.name for a in node.names], path.name == "__init__.py"
            elif isinstance(node, ast.Import):
                for a in node.names:
                    yield mod, a.name, [], path.name == "__init__.py"


def test_potnav_and_reports_import_nothing_above_them():
    for mod, target, _, _ in itertools.chain(_imports("potnav"), _imports("reports")):
        top = target.split(".")[0]
        assert top not in ({"verify", "reports"} if mod.startswith("potnav") else {"verify", "potnav"}), (mod, target)


def test_no_private_name_is_imported_across_modules():
    bad = [(mod, target, n) for mod, target, names, _ in _imports("verify")
           if target.split(".")[0] in ("verify", "potnav", "reports") for n in names if n.startswith("_")]
    assert not bad


def test_no_import_circle_between_modules_or_subpackages():
    def package(mod: str) -> str:
        parts = mod.split(".")
        return parts[1] if len(parts) > 2 or (ROOT / "verify" / parts[-1]).is_dir() else mod

    mods = nx.DiGraph()
    pkgs = nx.DiGraph()
    for mod, target, _, is_init in _imports("verify"):
        if not target.startswith("verify.") or is_init:
            continue  # a package's face re-exports its own modules
        mods.add_edge(mod, target)
        if package(mod) != package(target):
            pkgs.add_edge(package(mod), package(target))
    assert not list(nx.simple_cycles(mods))
    assert not list(nx.simple_cycles(pkgs)), list(nx.simple_cycles(pkgs))
    assert not nx.has_path(pkgs, "edecay", "certify")  # the circle of issue 12
