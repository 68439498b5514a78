"""``potnav certify`` and ``potnav kbounds``: run :func:`verify.certify.certify`, write the reports, print the verdict."""

from __future__ import annotations

from pathlib import Path

from potnav.errors import InputError
from reports.text import plural
from verify.cli.common import gain_options, load_options, output, print_json

__all__ = ["deployment_json", "run_certify"]


def _certify_lines(doc: dict, args, *, kbounds: bool, written: list) -> tuple[list[str], int]:
    """Return what ``certify`` / ``kbounds`` print about ``doc``, and the exit code."""
    lines = []
    if kbounds:
        for cell in doc["cells"]:
            g = cell.get("gain")
            if g is not None:
                lines.append(f"cell {cell['id']:>3}: K_min {g['K_min']:.6g}  K_found {g['K_found']:.6g}  "
                             f"{g['status']}  {g['seconds']:.1f} s")
            e = cell.get("edecay")
            rows = [r for r in (e or {}).get("comparison", {}).get("rows", []) if r["K"] == args.K]
            if rows:
                r = rows[0]
                lines.append(f"          Lemma 3.4 at K={args.K:g}: e-decay route certifies exit for {r['exit']:.0%} "
                             f"and q_dot.X > 0 throughout for {r['aligned']:.0%} of sampled states; orientation "
                             f"route {r['orientation']:.0%}" if r.get("orientation") is not None else "")
        bad = [c for c in doc["checks"] if not c["status"] in ("proven", "estimated")]
        lines.append(f"wrote {args.out}/certificate.json and {len(written)} report files: "
                     f"{', '.join(p.name for p in written[:4])}{', ...' if len(written) > 4 else ''}")
        return lines, (0 if not bad else 1)
    for c in doc["checks"]:
        lines.append(f"{c['status']:>9}  {c['name']}: {c['message']}")
    verdict = doc["summary"]["message"]
    lines.append(f"{plural(len(doc['cells']), 'cell')}; {verdict}; wrote {args.out}/certificate.json, deployment.json, "
                 "report.md, report.html")
    return lines, (0 if doc["summary"]["holds"] else 1)


def deployment_json(doc: dict) -> str:
    """Return the deployment a certificate is about, as a deployment file (:mod:`verify.model.deployfile`).

    Its cells, order, outlets, goal and parameters; the free space is the goal's component (the
    components not connected to the goal have no cells). ``potnav certify`` writes it beside the
    certificate as ``deployment.json``: edit the order there and certify it again.

    Parameters
    ----------
    doc : dict
        The certificate document (as :func:`verify.certify.certify` returns it).
    """
    import shapely

    from verify.model.deployfile import DeploymentSpec

    reachable = {c["component"] for c in doc.get("components", []) if c.get("status") == "reachable"}
    parts = [shapely.Polygon(p["rings"][0], p["rings"][1:]) for p in doc["free_space"]["parts"]
             if not reachable or p["component"] in reachable]
    free_space = parts[0] if len(parts) == 1 else shapely.MultiPolygon(parts)
    cells = doc["cells"]
    spec = DeploymentSpec.from_parts([c["vertices"] for c in cells], successor=[c["target"] for c in cells],
                                     outlet=[c["outlet"] for c in cells], goal=doc["inputs"]["goal"],
                                     goal_cell=doc["goal_cell"], free_space=free_space,
                                     parameters={k: v for k, v in doc["parameters"].items()
                                                 if k in ("V_b", "eps_frac", "goal_a", "goal_radius")})
    return spec.to_json()


def run_certify(args, *, kbounds: bool = False) -> int:
    """Run ``potnav certify`` (or, with ``kbounds``, ``potnav kbounds``); return the exit code.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``certify`` or ``kbounds`` command line.
    kbounds : bool, optional
        Run ``kbounds``: the gain and e-decay certificates and the K-bounds report, without the
        field checks and the hybrid runs (default False).

    Returns
    -------
    int
        0 when every check holds and the verdict allows it, 1 otherwise.
    """
    from reports.certificate import render_all
    from reports.io import atomic_write_text
    from reports.verdict import verdict, verdict_lines
    from verify.certify import certify

    if (args.input is None) == (not args.example):
        raise InputError("give either INPUT or --example")
    gain = gain_options(args) if kbounds or args.gain else None
    if not kbounds and (args.V_max is None) != (args.U_max is None):
        raise InputError("give --V-max and --U-max together")
    with output(args, args.out) as out:
        source = args.input
        if args.example:
            import shapely

            from potnav.examples import maze

            ex = maze()
            source = atomic_write_text(out / "maze.wkt", shapely.to_wkt(ex.free_space.geometry) + "\n")
            args.goal = args.goal or tuple(ex.goal.tolist())
        map_options, deploy_options = load_options(args)
        opts = dict(field_kind=args.kind, gain=gain, jobs=args.jobs, out=out, K=args.K,
                    edecay={} if args.edecay else None, map_options=map_options, deploy_options=deploy_options)
        if not kbounds:
            opts.update(V_max=args.V_max, U_max=args.U_max, speed_profile=args.speed_profile,
                        hybrid_runs=args.hybrid_runs)
        from verify.progress import Phases

        phases = Phases(enabled=not getattr(args, "quiet", False), verbose=getattr(args, "verbose", 0) > 0)
        with phases:  # every phase its own line and clock: load, decompose, build cells, ..., cells, writing
            doc = certify(source, goal=args.goal, method=args.method, fields=not kbounds, phase=phases,
                          geometry_atol=args.geometry_atol, figures=not args.no_figures, **opts)
            written = _kbounds_outputs(args, doc, out, gain=gain, phases=phases)
            if not kbounds:
                atomic_write_text(out / "deployment.json", deployment_json(doc))
                update = phases("figures and reports")
                render_all(doc, out, K=args.K, field_kind=args.kind, figures=not args.no_figures, artefacts="all",
                           progress=lambda done, total, name: update(done, total))
        lines, rc = _certify_lines(doc, args, kbounds=kbounds, written=written)
    v = verdict(doc, K=args.K, field_kind=args.kind)
    if args.json:
        print_json({"command": args.command, "verdict": v, "summary": doc["summary"],
                     "checks": [{k: c[k] for k in ("name", "status", "message")} for c in doc["checks"]],
                     "cells": len(doc["cells"]), "out": str(args.out), "exit_code": max(rc, v["exit_code"])})
    else:
        print("\n".join([*verdict_lines(v), *lines]))
    return max(rc, v["exit_code"])


def _kbounds_outputs(args, doc: dict, out: Path, *, gain, phases) -> list:
    """With ``--gain``/``--edecay`` (or ``kbounds``): the heat maps, curves and ``kbounds.md``; the files written."""
    if gain is None and not args.edecay:
        return []
    from reports.kbounds import render_kbounds

    from verify.gain.kbounds import gain_curves, gain_maps

    n_curves = getattr(args, "curves", 0)
    n_maps = getattr(args, "maps", 1)
    curves = gain_curves(doc, max_cells=n_curves) if n_curves else ()
    maps = gain_maps(doc, max_cells=n_maps, progress=phases("heat maps", max(n_maps, 1))) if n_maps else ()
    update = phases("K-bounds report")
    return render_kbounds(doc, out, gain_maps=maps, curves=curves, K=args.K, field_kind=args.kind,
                          figures=not args.no_figures, progress=lambda done, total, name: update(done, total))
