r"""A strict reader for ROS ``map_server`` / Nav2 map YAML files (no YAML library, no eval).

A map YAML is a flat ``key: value`` file; this reader accepts exactly the
map_server keys and nothing else, so a typo is an error rather than a silently
ignored setting:

==================  ==========================================================
``image``           path of the PGM/PNG image, relative to the YAML's folder
``resolution``      metres per pixel, finite and > 0
``origin``          ``[x, y, yaw]``: pose of the lower-left pixel corner, yaw in radians
``occupied_thresh`` pixels with occupancy probability p > this are occupied, in [0, 1]
``free_thresh``     pixels with p < this are free, in [0, 1], <= occupied_thresh
``negate``          0/1 or false/true (default 0): whether white means occupied
``mode``            ``trinary`` (default), ``scale`` or ``raw``
==================  ==========================================================

Values may be quoted (``'...'`` or ``"..."``); ``#`` starts a comment outside
quotes; a leading ``---`` line is allowed. Anything else (nested mappings,
anchors, repeated keys, unknown keys) raises a one-line
:class:`~potnav.errors.FormatError`.

Notation
--------
==========  ============================================
res         ``resolution``, map units per pixel
(x0, y0)    ``origin[:2]``; yaw ``origin[2]``
p           occupancy probability of a pixel, in [0, 1]
==========  ============================================
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from potnav.errors import FormatError

__all__ = ["MODES", "MapYaml", "parse_map_yaml"]

MODES = ("trinary", "scale", "raw")
_REQUIRED = ("image", "resolution", "origin", "occupied_thresh", "free_thresh")
_KEYS = (*_REQUIRED, "negate", "mode")
_LINE = re.compile(r"^([A-Za-z_]+)\s*:\s*(.*)$")
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


@dataclass(frozen=True)
class MapYaml:
    r"""The settings of a map YAML file (validated).

    Attributes
    ----------
    image : str
        As written (relative to the YAML's folder unless absolute).
    resolution : float
    origin : tuple of 3 floats
        ``(x0, y0, yaw)``.
    occupied_thresh, free_thresh : float
    negate : bool
    mode : {"trinary", "scale", "raw"}
    """

    image: str
    resolution: float
    origin: tuple[float, float, float]
    occupied_thresh: float
    free_thresh: float
    negate: bool = False
    mode: str = "trinary"


def _strip_comment(line: str) -> str:
    quote = None
    for k, ch in enumerate(line):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (k == 0 or line[k - 1].isspace()):
            return line[:k]
    return line


def _unquote(value: str, where: str) -> str:
    if len(value) >= 2 and value[0] == value[-1] and value[0] in "'\"":
        return value[1:-1]
    if value[:1] in "'\"":
        raise FormatError(f"{where}: unterminated quoted string")
    return value


def _number(value: str, where: str) -> float:
    text = _unquote(value.strip(), where)
    if not _NUMBER.match(text):
        raise FormatError(f"{where} must be a number, got {value.strip()!r}")
    number = float(text)
    if not math.isfinite(number):
        raise FormatError(f"{where} must be finite, got {value.strip()!r}")
    return number


def _origin(value: str, where: str) -> tuple[float, float, float]:
    text = value.strip()
    if not (text.startswith("[") and text.endswith("]")):
        raise FormatError(f"{where} must be a list [x, y, yaw], got {text!r}")
    items = [t for t in text[1:-1].split(",")]
    if len(items) != 3:
        raise FormatError(f"{where} must have 3 numbers [x, y, yaw], got {len(items)}")
    x, y, yaw = (_number(t, f"{where}[{k}]") for k, t in enumerate(items))
    return (x, y, yaw)


def _negate(value: str, where: str) -> bool:
    text = _unquote(value.strip(), where).lower()
    if text in ("0", "false", "no"):
        return False
    if text in ("1", "true", "yes"):
        return True
    raise FormatError(f"{where} must be 0, 1, false or true, got {value.strip()!r}")


def _fields(text: str, source: str) -> dict[str, str]:
    fields: dict[str, str] = {}
    for number, raw in enumerate(text.splitlines(), start=1):
        line = _strip_comment(raw).rstrip()
        if not line.strip() or (number == 1 or not fields) and line.strip() == "---":
            continue
        match = _LINE.match(line)
        if match is None:
            raise FormatError(f"{source} line {number}: expected 'key: value', got {line.strip()[:60]!r}")
        key, value = match.groups()
        if key not in _KEYS:
            raise FormatError(f"{source} line {number}: unknown key {key!r} (map_server keys: {', '.join(_KEYS)})")
        if key in fields:
            raise FormatError(f"{source} line {number}: repeated key {key!r}")
        if not value.strip():
            raise FormatError(f"{source} line {number}: {key} has no value")
        fields[key] = value.strip()
    missing = [k for k in _REQUIRED if k not in fields]
    if missing:
        raise FormatError(f"{source} lacks {', '.join(missing)}")
    return fields


def parse_map_yaml(text: str, *, source: str = "map YAML") -> MapYaml:
    r"""Parse and validate the text of a map_server YAML file.

    Parameters
    ----------
    text : str
    source : str, keyword-only
        Named in error messages.

    Returns
    -------
    MapYaml

    Raises
    ------
    FormatError
        A line that is not ``key: value``, an unknown or repeated key, a missing
        key, a value of the wrong type, a resolution <= 0, thresholds outside
        [0, 1] or ``free_thresh > occupied_thresh``, an unknown mode.

    Examples
    --------
    >>> m = parse_map_yaml("image: map.pgm\nresolution: 0.05\norigin: [-10.0, -10.0, 0.0]\n"
    ...                    "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196  # Nav2 default\n")
    >>> m.image, m.resolution, m.origin, m.mode
    ('map.pgm', 0.05, (-10.0, -10.0, 0.0), 'trinary')
    >>> parse_map_yaml("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n"
    ...                "occupied_thresh: 1.5\nfree_thresh: 0.2\n")
    Traceback (most recent call last):
    ...
    potnav.errors.FormatError: map YAML: occupied_thresh = 1.5 is outside [0, 1]
    """
    f = _fields(text, source)
    image = _unquote(f["image"], f"{source}: image")
    if not image:
        raise FormatError(f"{source}: image is empty")
    resolution = _number(f["resolution"], f"{source}: resolution")
    if resolution <= 0:
        raise FormatError(f"{source}: resolution = {resolution:g} must be > 0")
    thresholds = {k: _number(f[k], f"{source}: {k}") for k in ("occupied_thresh", "free_thresh")}
    for key, value in thresholds.items():
        if not 0.0 <= value <= 1.0:
            raise FormatError(f"{source}: {key} = {value:g} is outside [0, 1]")
    if thresholds["free_thresh"] > thresholds["occupied_thresh"]:
        raise FormatError(f"{source}: free_thresh = {thresholds['free_thresh']:g} exceeds "
                          f"occupied_thresh = {thresholds['occupied_thresh']:g}")
    mode = _unquote(f.get("mode", "trinary"), f"{source}: mode").lower()
    if mode not in MODES:
        raise FormatError(f"{source}: mode {mode!r} is not one of {', '.join(MODES)}")
    return MapYaml(image=image, resolution=resolution, origin=_origin(f["origin"], f"{source}: origin"),
                   negate=_negate(f.get("negate", "0"), f"{source}: negate"), mode=mode, **thresholds)
