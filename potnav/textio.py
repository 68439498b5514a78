r"""Reading a user's text and JSON files: one clear error, never a crash.

Every file a user hands to potnav or verify goes through :func:`read_text`
(and, for JSON, :func:`parse_json`):

* an empty or whitespace-only file, bytes that are not UTF-8 and JSON that is
  invalid or nested deeper than ``max_depth`` raise :class:`FormatError` naming
  the file (one line);
* a UTF-8 byte-order mark is stripped (logged at INFO);
* an :class:`OSError` (missing file, no permission, a folder) passes through
  unchanged, for the caller (the CLI turns it into one line).

The nesting depth is measured by a scan of the text *before* :func:`json.loads`
runs, so a document nested 10^5 deep never reaches the recursive decoder (nor
any recursive consumer of the parsed data).
"""

from __future__ import annotations

import json
import logging
import os
import re
from pathlib import Path

import numpy as np

from potnav.errors import FormatError

__all__ = ["read_text", "parse_json", "json_depth", "MAX_JSON_DEPTH"]

log = logging.getLogger(__name__)

#: Default limit of :func:`parse_json` on the nesting depth of arrays and objects.
MAX_JSON_DEPTH = 64

_BOM = "\ufeff"
_STRING = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"')
_NOT_BRACKET = re.compile(r"[^\[\]{}]+")


def read_text(path: str | os.PathLike[str], *, what: str = "file") -> str:
    r"""Return the UTF-8 text of a user's file.

    Parameters
    ----------
    path : str or path-like
    what : str, keyword-only
        What the file is meant to hold (``"free space"``, ``"certificate"``...), for the log.

    Returns
    -------
    str
        The text, without a leading byte-order mark.

    Raises
    ------
    FormatError
        ``"<path>: file is empty"`` (also whitespace only) or
        ``"<path>: not UTF-8 text (a binary file?)"``.
    OSError
        The file cannot be read (passed through unchanged).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "a.txt").write_bytes(b"\xef\xbb\xbf0 0\n")
    >>> read_text(d / "a.txt", what="vertex list")
    '0 0\n'
    >>> _ = (d / "b.txt").write_bytes(b" \n")
    >>> read_text(d / "b.txt")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    potnav.errors.FormatError: ...b.txt: file is empty
    """
    name = os.fspath(path)
    data = Path(name).read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise FormatError(f"{name}: not UTF-8 text (a binary file?)") from None
    if text.startswith(_BOM):
        log.info("%s (%s): stripped a UTF-8 byte-order mark", name, what)
        text = text[1:]
    if not text.strip():
        raise FormatError(f"{name}: file is empty")
    if "\x00" in text:
        raise FormatError(f"{name}: not UTF-8 text (a binary file?)")
    return text


def json_depth(text: str) -> int:
    r"""Return the deepest nesting of arrays and objects in JSON ``text`` (brackets in strings do not count).

    Strings are removed first (a regular expression), then the brackets are counted
    (a cumulative sum); no recursion, and valid JSON is not required.

    Parameters
    ----------
    text : str
        JSON text (valid or not).

    Returns
    -------
    int
        The depth (0 for a scalar).

    Examples
    --------
    >>> json_depth('{"a": [1, [2, "]]]"]]}')
    3
    >>> json_depth("7")
    0
    """
    bare = _NOT_BRACKET.sub("", _STRING.sub("", text))
    if not bare:
        return 0
    steps = np.frombuffer(bare.encode("ascii"), dtype=np.uint8)
    level = np.cumsum(np.where((steps == ord("[")) | (steps == ord("{")), 1, -1))
    return max(int(level.max()), 0)


def parse_json(text: str, *, source: str, max_depth: int = MAX_JSON_DEPTH):
    r"""Parse JSON ``text`` after checking that it is nested at most ``max_depth`` deep.

    Parameters
    ----------
    text : str
    source : str, keyword-only
        The file (or other origin) named in errors.
    max_depth : int, keyword-only
        Largest nesting depth of arrays and objects accepted.

    Returns
    -------
    object
        The parsed document.

    Raises
    ------
    FormatError
        Nested deeper than ``max_depth`` (checked first, by :func:`json_depth`), or
        invalid JSON (with line and column).

    Examples
    --------
    >>> parse_json('{"a": [1, 2]}', source="x.json")
    {'a': [1, 2]}
    >>> parse_json("[" * 100 + "]" * 100, source="x.json")
    Traceback (most recent call last):
    ...
    potnav.errors.FormatError: x.json: JSON nested 100 deep; the limit is 64
    >>> parse_json('{"a": }', source="x.json")
    Traceback (most recent call last):
    ...
    potnav.errors.FormatError: x.json: not valid JSON: Expecting value at line 1 column 7
    """
    depth = json_depth(text)
    if depth > max_depth:
        raise FormatError(f"{source}: JSON nested {depth} deep; the limit is {max_depth}")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError(f"{source}: not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None
    except RecursionError:  # unreachable after the depth check unless max_depth is set huge
        raise FormatError(f"{source}: JSON nested too deeply") from None
