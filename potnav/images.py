r"""Reading occupancy-grid images: PGM (P2/P5, 8 or 16 bit) exactly, PNG and others via Pillow.

Every reader returns the channels as floats in [0, 1] (a value divided by the
format's maximum: ``maxval`` of a PGM, 255 or 65535 of a PNG), with shape
``(H, W, C)``, row 0 the top of the image, and whether the last channel is
alpha. Gray is ``C = 1``, gray + alpha ``C = 2``, RGB ``3``, RGBA ``4``;
palette images are expanded to RGB(A), 1-bit images to gray.

Notation
--------
=======  ================================================
H, W     image height (rows) and width (columns), pixels
C        channels
v        a channel value scaled to [0, 1]
=======  ================================================
"""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path

import numpy as np

from potnav.errors import FormatError

__all__ = ["parse_pgm", "read_image"]

_PGM_TOKEN = re.compile(rb"(?:\s|#[^\n\r]*[\n\r])*(\S+)")


def _pgm_header(data: bytes, where: str) -> tuple[bytes, int, int, int, int]:
    """Magic, width, height, maxval and the offset after the header's last token."""
    values, pos = [], 0
    for _ in range(4):
        match = _PGM_TOKEN.match(data, pos)
        if match is None:
            raise FormatError(f"{where}: truncated PGM header")
        values.append(match.group(1))
        pos = match.end()
    magic, *numbers = values
    if not all(n.isdigit() for n in numbers):
        raise FormatError(f"{where}: PGM header width, height and maxval must be integers")
    width, height, maxval = (int(n) for n in numbers)
    if width < 1 or height < 1:
        raise FormatError(f"{where}: PGM size {width} x {height} is empty")
    if not 1 <= maxval <= 65535:
        raise FormatError(f"{where}: PGM maxval {maxval} is outside [1, 65535]")
    return magic, width, height, maxval, pos


def parse_pgm(data: bytes, *, where: str = "PGM image") -> np.ndarray:
    r"""Decode a PGM (``P2`` plain or ``P5`` binary, 8 or 16 bit) to values in [0, 1].

    Parameters
    ----------
    data : bytes
    where : str, keyword-only
        Named in error messages.

    Returns
    -------
    (H, W) float array
        ``value / maxval``; row 0 is the top.

    Raises
    ------
    FormatError
        Not a PGM, a bad header, too few or too many samples, a sample above maxval.

    Examples
    --------
    >>> parse_pgm(b"P2\n# a comment\n3 1\n255\n0 127 255\n").round(3).tolist()
    [[0.0, 0.498, 1.0]]
    >>> parse_pgm(b"P5 2 1 65535\n" + bytes([0, 1, 255, 255])).tolist()
    [[1.5259021896696422e-05, 1.0]]
    """
    magic, width, height, maxval, pos = _pgm_header(data, where)
    n = width * height
    if magic == b"P5":
        depth = 1 if maxval < 256 else 2
        body = data[pos + 1:]  # exactly one whitespace byte after maxval
        if len(body) < n * depth:
            raise FormatError(f"{where}: {len(body)} bytes of pixel data, the {width} x {height} header needs {n * depth}")
        values = np.frombuffer(body, dtype=">u2" if depth == 2 else np.uint8, count=n).astype(float)
    elif magic == b"P2":
        tokens = re.sub(rb"#[^\n\r]*", b" ", data[pos:]).split()
        if len(tokens) != n or not all(t.isdigit() for t in tokens):
            raise FormatError(f"{where}: {len(tokens)} samples, the {width} x {height} header needs {n} integers")
        values = np.array([int(t) for t in tokens], dtype=float)
    else:
        raise FormatError(f"{where}: not a PGM image (magic {magic[:8]!r}; P2 or P5 expected)")
    if values.max() > maxval:
        raise FormatError(f"{where}: a sample exceeds maxval {maxval}")
    return (values / maxval).reshape(height, width)


def _pillow(path: Path, where: str) -> tuple[np.ndarray, bool]:
    from PIL import Image, UnidentifiedImageError

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(path) as image:
                image.load()
                mode = image.mode
                if mode == "P":
                    image = image.convert("RGBA" if "transparency" in image.info else "RGB")
                elif mode == "1":
                    image = image.convert("L")
                mode = image.mode
                array = np.asarray(image)
    except (UnidentifiedImageError, Image.DecompressionBombError, Image.DecompressionBombWarning) as error:
        raise FormatError(f"{where}: cannot read the image ({type(error).__name__}: {error})") from None
    except OSError as error:
        if isinstance(error, FileNotFoundError | IsADirectoryError | PermissionError):
            raise
        raise FormatError(f"{where}: cannot decode the image ({error})") from None
    scale = {"L": 255.0, "LA": 255.0, "RGB": 255.0, "RGBA": 255.0, "I;16": 65535.0, "I;16B": 65535.0,
             "I;16L": 65535.0, "I": 65535.0}
    if mode not in scale:
        raise FormatError(f"{where}: image mode {mode} is not supported (gray, gray+alpha, RGB, RGBA, 16-bit gray)")
    values = array.astype(float) / scale[mode]
    if values.ndim == 2:
        values = values[:, :, None]
    if mode == "I" and (values.min() < 0 or values.max() > 1):
        raise FormatError(f"{where}: 32-bit integer image values outside [0, 65535]")
    return values, mode in ("LA", "RGBA")


def read_image(path: str | os.PathLike[str]) -> tuple[np.ndarray, bool]:
    r"""Read a map image: channels in [0, 1] and whether the last channel is alpha.

    PGM files (magic ``P2``/``P5``) are decoded by :func:`parse_pgm`; anything
    else goes through Pillow.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    channels : (H, W, C) float array
    has_alpha : bool

    Raises
    ------
    OSError
        The file cannot be read (passed through).
    FormatError
        Not an image, an unsupported mode, a corrupt file, an empty image.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     p = Path(tmp) / "m.pgm"
    ...     _ = p.write_bytes(b"P5 2 2 255\n" + bytes([0, 255, 254, 205]))
    ...     channels, alpha = read_image(p)
    >>> channels.shape, alpha
    ((2, 2, 1), False)
    """
    path = Path(path)
    where = f"map image {os.fspath(path)}"
    with open(path, "rb") as handle:
        head = handle.read(2)
    if head in (b"P2", b"P5"):
        values, alpha = parse_pgm(path.read_bytes(), where=where)[:, :, None], False
    else:
        values, alpha = _pillow(path, where)
    if values.shape[0] == 0 or values.shape[1] == 0:
        raise FormatError(f"{where}: the image is empty")
    return values, alpha
