r"""The one hook into Hypothesis internals: draw without its pool of harvested local constants.

Hypothesis (>= 6.131) mixes constants found in the source of imported non-library modules into
its draws.  Which modules are imported differs between callers (the test suite, the CLI), so the
draws of one seed would too.  :func:`without_local_constants` swaps the pool for an empty one
for the duration of a search, through three private names of
``hypothesis.internal.conjecture.providers`` (:data:`PRIVATE_NAMES`).

Pinned: the hook was tested with the Hypothesis versions in :data:`TESTED_VERSIONS` (lowest and
highest).  On a version where the private names are missing nothing is changed (the draws
then depend on the imported modules); ``tests/test_fuzz.py`` fails on such a version
(``test_hypothesis_hook_is_available``), so a Hypothesis upgrade that drops them is noticed.

Notation
--------
=================  =====================================================
``providers``      ``hypothesis.internal.conjecture.providers``
=================  =====================================================
"""

from __future__ import annotations

import contextlib

__all__ = ["PRIVATE_NAMES", "TESTED_VERSIONS", "hook_available", "without_local_constants"]

#: The private names the hook uses: the harvesting function, its cache and the pool type.
PRIVATE_NAMES = ("_get_local_constants", "CONSTANTS_CACHE", "Constants")

#: Lowest and highest Hypothesis versions the hook was tested with.
TESTED_VERSIONS = ("6.131.0", "6.177.0")


def _providers():
    try:
        from hypothesis.internal.conjecture import providers
    except ImportError:  # pragma: no cover - other Hypothesis layouts
        return None
    return providers


def hook_available() -> bool:
    """Return True when the installed Hypothesis has every name of :data:`PRIVATE_NAMES`.

    Examples
    --------
    >>> hook_available()
    True
    """
    providers = _providers()
    return providers is not None and all(hasattr(providers, n) for n in PRIVATE_NAMES)


@contextlib.contextmanager
def without_local_constants():
    """Generate without Hypothesis's constants harvested from imported local modules.

    The pool is swapped for an empty one for the duration and restored after (with its cache
    cleared both times); without the private names (:func:`hook_available` false) nothing is
    changed.

    Examples
    --------
    >>> from hypothesis.internal.conjecture import providers
    >>> before = providers._get_local_constants
    >>> with without_local_constants():
    ...     len(providers._get_local_constants().integers)
    0
    >>> providers._get_local_constants is before
    True
    """
    if not hook_available():  # pragma: no cover - a Hypothesis without the hook
        yield
        return
    providers = _providers()
    get, cache, empty = (getattr(providers, n) for n in PRIVATE_NAMES)
    cache.cache.clear()
    providers._get_local_constants = lambda: empty()
    try:
        yield
    finally:
        providers._get_local_constants = get
        cache.cache.clear()
