"""``potnav report``: re-render a certificate's report from its ``certificate.json``."""

from __future__ import annotations

from pathlib import Path

from verify.cli.common import output

__all__ = ["run_report"]


def run_report(args) -> int:
    """Re-render a certificate's report: in place (beside it), or into a new run folder ``--out``.

    A figure the report links but cannot draw (savable slices, hybrid runs) is copied when it
    exists beside the certificate; otherwise the report does not link it.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``certificate``, ``out``).

    Returns
    -------
    int
        0 (a certificate that cannot be read or is not valid raises a :class:`~potnav.errors.PotnavError`).
    """
    import shutil

    from potnav.textio import parse_json, read_text
    from reports.certificate import artefacts_in, linked_figures, render_all, without_figures
    from verify.model.certificate_schema import validate_certificate
    from verify.outdir import add_to_manifest

    cert = args.certificate
    doc = parse_json(read_text(cert, what="certificate"), source=str(cert))
    validate_certificate(doc, name=str(cert))
    here = cert.resolve().parent
    present = [n for n in linked_figures(doc) if Path(n).name == n and not n.startswith(".") and (here / n).is_file()]
    doc = without_figures(doc, [n for n in linked_figures(doc) if n not in present])
    if args.out is None or args.out.resolve() == here:
        files = render_all(doc, here, artefacts="all")
        add_to_manifest(here, [p.name for p in files])
        out = args.out or cert.parent
    else:
        # the artefacts beside the certificate (automaton files, kbounds.md, gain maps, figures) come along,
        # so that the new folder's report links the same files as the original
        beside = list(dict.fromkeys([*present, *(n for n in artefacts_in(here) if n not in linked_figures(doc)
                                                  and n not in ("report.md", "report.html", "certificate.json"))]))
        with output(args, args.out) as tmp:
            shutil.copyfile(cert, tmp / "certificate.json")
            for name in beside:
                shutil.copyfile(here / name, tmp / name)
            files = [tmp / "certificate.json", *render_all(doc, tmp, artefacts="all"), *(tmp / n for n in beside)]
        out = args.out
    print(f"wrote {out}/{', '.join(p.name for p in files)}")
    return 0
