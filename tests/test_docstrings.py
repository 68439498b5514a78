"""Numpydoc completeness of the public API (issue 12 item 8).

After the idea of python-control's ``control/tests/docstrings_test.py`` (our own code): every
public function and method named in an ``__all__`` of potnav, verify or reports documents each
parameter of its signature in a ``Parameters`` section (keyword-only ones included, the names as
in the signature), documents no parameter it does not have, and takes no ``*args`` /
``**kwargs`` (no ``**options`` sinks: every option is named).

No gap is allowed (the frozen list of gaps that predated the gate is empty and gone).  To list
the gaps a change makes: ``python -c "from tests.test_docstrings import gaps, _lines;
print(*sorted(_lines(gaps())), sep=chr(10))"``.  Parameters whose names start with an
underscore are private hooks (``_tape``) and are not required.

Public means: named in the ``__all__`` of the module that defines it; for a class, its methods
and properties without a leading underscore, defined in the class itself (inherited ones are
checked where they are defined), and its ``__init__`` when written by hand (documented in the
class docstring, as numpydoc does).  Dataclass-generated ``__init__`` methods are not checked:
their fields are the class's Attributes.
"""

import importlib
import inspect
import pkgutil
import re


import potnav
import reports
import verify

PACKAGES = (potnav, verify, reports)
_HEADER = re.compile(r"^([A-Z][A-Za-z ]*)\n-{3,}$", re.MULTILINE)
_ENTRY = re.compile(r"^(\*{0,2}[A-Za-z_][\w, *]*?)(?:\s*:.*)?$")


def _modules():
    """Every module of the three packages, imported (sorted by name)."""
    names = []
    for pkg in PACKAGES:
        names.append(pkg.__name__)
        names += [m.name for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + ".")]
    return [importlib.import_module(n) for n in sorted(names) if not n.endswith("__main__")]


def documented_parameters(doc: str | None) -> list[str] | None:
    """Names in the ``Parameters`` section of ``doc``, or None without one.

    >>> documented_parameters('''Sum.
    ...
    ...     Parameters
    ...     ----------
    ...     a, b : float
    ...         The terms.
    ...     kind : {"x", "y"}, optional
    ...
    ...     Returns
    ...     -------
    ...     float
    ...     ''')
    ['a', 'b', 'kind']
    """
    text = inspect.cleandoc(doc or "")
    heads = list(_HEADER.finditer(text))
    for k, head in enumerate(heads):
        if head.group(1).strip() != "Parameters":
            continue
        end = heads[k + 1].start() if k + 1 < len(heads) else len(text)
        names = []
        for line in text[head.end():end].splitlines():
            if line and not line[0].isspace():
                m = _ENTRY.match(line)
                names += [n.strip().lstrip("*") for n in m.group(1).split(",")] if m else [line]
        return names
    return None


def _callables(module):
    """``(qualified name, function, doc)`` of every public callable that ``module`` defines."""
    for name in getattr(module, "__all__", ()):
        obj = getattr(module, name, None)
        if getattr(obj, "__module__", None) != module.__name__:
            continue  # a re-export, checked where it is defined
        if inspect.isfunction(obj):
            yield f"{module.__name__}.{name}", obj, obj.__doc__
        elif inspect.isclass(obj):
            yield from _methods(f"{module.__name__}.{name}", obj)


def _methods(qual, cls):
    """The class's own public methods, and its hand-written ``__init__`` (class docstring)."""
    for name, attr in vars(cls).items():
        func = attr.__func__ if isinstance(attr, (staticmethod, classmethod)) else attr
        if name == "__init__" and inspect.isfunction(func) and not _generated_init(cls):
            yield f"{qual}.__init__", func, cls.__doc__
        elif not name.startswith("_") and inspect.isfunction(func):
            yield f"{qual}.{name}", func, func.__doc__


def _generated_init(cls) -> bool:
    """True when ``cls.__init__`` was not written in its module (a dataclass's, a Protocol's)."""
    init = vars(cls)["__init__"]
    return init.__module__ != cls.__module__ or init.__code__.co_filename.startswith("<")


def problems(func, doc) -> list[str]:
    """What is missing or wrong in the documentation of ``func``'s parameters."""
    params = list(inspect.signature(func).parameters.values())
    if params and params[0].name in ("self", "cls") and "." in func.__qualname__:
        params = params[1:]
    out = [f"takes {'*' if p.kind is p.VAR_POSITIONAL else '**'}{p.name}" for p in params
           if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
    names = [p.name for p in params if not p.name.startswith("_")]
    documented = documented_parameters(doc)
    if documented is None:
        return out + ([f"no Parameters section for {', '.join(names)}"] if names else [])
    missing = [n for n in names if n not in documented]
    extra = [n for n in documented if n not in names]
    return (out + ([f"undocumented: {', '.join(missing)}"] if missing else [])
            + ([f"documented but not in the signature: {', '.join(extra)}"] if extra else []))


def gaps() -> dict[str, list[str]]:
    """Every public callable with a documentation problem, and its problems."""
    found = {}
    for module in _modules():
        for qual, func, doc in _callables(module):
            if found_problems := problems(func, doc):
                found[qual] = found_problems
    return found


def test_the_checker_finds_what_is_wrong():
    def good(a, b, *, kind="x"):
        """Sum.

        Parameters
        ----------
        a, b : float
        kind : str
        """

    def bad(a, *args, tol=1e-9, **options):
        """Sum.

        Parameters
        ----------
        a : float
        c : float
        """

    def bare(a):
        """Sum."""

    assert problems(good, good.__doc__) == []
    assert problems(bad, bad.__doc__) == ["takes *args", "takes **options", "undocumented: args, tol, options",
                                          "documented but not in the signature: c"]
    assert problems(bare, bare.__doc__) == ["no Parameters section for a"]


def test_the_walk_sees_the_public_api():
    quals = {q for m in _modules() for q, _, _ in _callables(m)}
    assert {"potnav.deployment.deploy", "potnav.cell.Cell.field", "verify.certify.driver.certify",
            "reports.text.md_table"} <= quals
    assert len(quals) > 100


def _lines(found: dict) -> set[str]:
    return {f"{q}: {'; '.join(p)}" for q, p in found.items()}


def test_every_public_callable_documents_its_parameters():
    found = sorted(_lines(gaps()))
    assert not found, "public callables whose parameters are not documented:\n" + "\n".join(found)
