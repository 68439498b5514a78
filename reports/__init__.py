r"""reports: renders plain data (certificate documents, arrays) to Markdown, HTML and figures.

Imports nothing of potnav or verify: a certificate made elsewhere renders the same.  Entry
points, imported on first use (matplotlib loads only when a figure is drawn):

==========================  =============================================================
:func:`render_all`          ``report.md``, ``report.html`` and the figures of a certificate
:func:`render_markdown`     the certificate as Markdown (str)
:func:`render_html`         the certificate as HTML (str)
:func:`render_kbounds`      the K-bounds report (``potnav kbounds``)
:func:`write_fuzz_report`   ``fuzz.md`` and figures of a ``potnav fuzz`` run
:func:`atomic_write_text`   write a file atomically (every writer of ours uses it)
==========================  =============================================================

>>> import reports
>>> reports.render_markdown.__module__
'reports.certificate'
"""

from importlib import import_module

_WHERE = {
    "render_all": "reports.certificate",
    "render_markdown": "reports.certificate",
    "render_html": "reports.certificate",
    "render_kbounds": "reports.kbounds",
    "write_fuzz_report": "reports.fuzz",
    "atomic_write_text": "reports.io",
}

__all__ = list(_WHERE)


def __getattr__(name: str):
    """Import a public name on first use."""
    try:
        module = _WHERE[name]
    except KeyError:
        raise AttributeError(f"module 'reports' has no attribute {name!r}") from None
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    """Return the public names (``__all__``)."""
    return sorted(__all__)
