r"""Synthetic SLAM-style occupancy images (for the tests, the benchmarks and the shipped example map).

:func:`slam_image` draws what a 2-d SLAM run of an office floor leaves behind:
unknown grey outside the building, black walls two or more pixels thick whose
faces are ragged (laser noise), rooms joined by doorways, furniture blocks,
a few isolated noise pixels (occupied and unknown) in the free space, and a
partly explored corner. Values follow map_server's conventions: 254 free, 0
occupied, 205 unknown (with ``negate: 0``, ``occupied_thresh: 0.65``,
``free_thresh: 0.196``). Same arguments, same image.

Notation
--------
=======  =====================================
n        image side, pixels (square image)
t        wall thickness, pixels
=======  =====================================
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from potnav.errors import InputError

__all__ = ["FREE_VALUE", "OCCUPIED_VALUE", "UNKNOWN_VALUE", "example_map", "map_yaml_text", "pgm_bytes", "slam_image"]

FREE_VALUE, OCCUPIED_VALUE, UNKNOWN_VALUE = 254, 0, 205


def _walls(img: np.ndarray, n: int, t: int, rng: np.random.Generator) -> None:
    """Outer walls and a 3 x 3 grid of rooms with one doorway in every inner wall segment."""
    m = n // 16
    lo, hi = m, n - m
    img[lo:hi, lo:hi] = FREE_VALUE
    for edge in (lo, hi - t):
        img[edge:edge + t, lo:hi] = OCCUPIED_VALUE
        img[lo:hi, edge:edge + t] = OCCUPIED_VALUE
    cuts = [lo + (hi - lo) * k // 3 for k in (1, 2)]
    door = max(3, n // 12)
    bounds = [lo, *cuts, hi]
    for c in cuts:
        img[c:c + t, lo:hi] = OCCUPIED_VALUE   # a horizontal wall at row c
        img[lo:hi, c:c + t] = OCCUPIED_VALUE   # a vertical wall at column c
        for a, b in zip(bounds[:-1], bounds[1:]):
            s = int(rng.integers(a + t + 1, max(a + t + 2, b - door - 1)))
            img[c:c + t, s:s + door] = FREE_VALUE
            s = int(rng.integers(a + t + 1, max(a + t + 2, b - door - 1)))
            img[s:s + door, c:c + t] = FREE_VALUE


def _noise(img: np.ndarray, n: int, rng: np.random.Generator) -> None:
    """Ragged wall faces, furniture, speckles, an unexplored corner."""
    wall = img == OCCUPIED_VALUE
    near = np.zeros_like(wall)
    near[1:, :] |= wall[:-1, :]
    near[:-1, :] |= wall[1:, :]
    near[:, 1:] |= wall[:, :-1]
    near[:, :-1] |= wall[:, 1:]
    rough = near & (img == FREE_VALUE) & (rng.random(img.shape) < 0.3)
    img[rough] = OCCUPIED_VALUE
    for _ in range(6):
        w, h = (int(v) for v in rng.integers(n // 40 + 2, n // 12 + 3, size=2))
        r, c = (int(v) for v in rng.integers(n // 8, n - n // 8 - h, size=2))
        img[r:r + h, c:c + w] = np.where(img[r:r + h, c:c + w] == FREE_VALUE, OCCUPIED_VALUE, img[r:r + h, c:c + w])
    free = img == FREE_VALUE
    speckle = free & (rng.random(img.shape) < 2e-4)
    img[speckle] = OCCUPIED_VALUE
    fog = free & (rng.random(img.shape) < 1e-4)
    img[fog] = UNKNOWN_VALUE
    k = n // 5
    corner = img[-k - n // 16:, -k - n // 16:]
    corner[corner == FREE_VALUE] = UNKNOWN_VALUE


def slam_image(n: int = 400, *, seed: int = 0) -> np.ndarray:
    r"""Return an ``(n, n)`` uint8 SLAM-style occupancy image (row 0 the top).

    Parameters
    ----------
    n : int
        Side in pixels, ``>= 48``.
    seed : int, keyword-only

    Returns
    -------
    (n, n) uint8 array
        254 free, 0 occupied, 205 unknown.

    Examples
    --------
    >>> img = slam_image(64, seed=1)
    >>> img.shape, sorted(np.unique(img).tolist())
    ((64, 64), [0, 205, 254])
    >>> bool((slam_image(64, seed=1) == img).all())
    True
    """
    if not isinstance(n, int) or n < 48:
        raise InputError(f"n must be an integer >= 48, got {n!r}")
    rng = np.random.default_rng(seed)
    img = np.full((n, n), UNKNOWN_VALUE, dtype=np.uint8)
    _walls(img, n, max(2, n // 100), rng)
    _noise(img, n, rng)
    return img


def pgm_bytes(img: np.ndarray) -> bytes:
    r"""Return a binary (P5) 8-bit PGM of a uint8 image.

    Parameters
    ----------
    img : numpy.ndarray of uint8, shape (H, W)
        The image, row 0 at the top.

    Returns
    -------
    bytes
        The PGM file's bytes.

    Examples
    --------
    >>> pgm_bytes(np.array([[0, 254]], dtype=np.uint8))
    b'P5\n2 1\n255\n\x00\xfe'
    """
    img = np.asarray(img, dtype=np.uint8)
    return f"P5\n{img.shape[1]} {img.shape[0]}\n255\n".encode() + img.tobytes()


def map_yaml_text(image: str, *, resolution: float = 0.05, origin=(-10.0, -10.0, 0.0)) -> str:
    r"""Return a map_server YAML for ``image`` with the default thresholds.

    Parameters
    ----------
    image : str
        The image file name the YAML points to.
    resolution : float, keyword-only, optional
        Map units a pixel (default 0.05).
    origin : tuple of float, keyword-only, optional
        ``(x, y, yaw)`` of the lower-left pixel (default ``(-10, -10, 0)``).

    Returns
    -------
    str
        The YAML text.

    Examples
    --------
    >>> print(map_yaml_text("map.pgm"), end="")
    image: map.pgm
    mode: trinary
    resolution: 0.05
    origin: [-10.0, -10.0, 0.0]
    negate: 0
    occupied_thresh: 0.65
    free_thresh: 0.196
    """
    x, y, yaw = (float(v) for v in origin)
    return (f"image: {image}\nmode: trinary\nresolution: {resolution!r}\norigin: [{x!r}, {y!r}, {yaw!r}]\n"
            "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")


def example_map() -> Path:
    r"""Path of the shipped example map ``potnav/data/maps/map.yaml`` (200 x 200 pixels, 0.1 m each).

    It is ``slam_image(200, seed=0)`` written by :func:`pgm_bytes` as ``map.pgm``, with
    ``map_yaml_text("map.pgm", resolution=0.1)``.

    Examples
    --------
    >>> p = example_map()
    >>> p.name, p.with_name("map.pgm").read_bytes() == pgm_bytes(slam_image(200, seed=0))
    ('map.yaml', True)
    """
    from importlib import resources

    return Path(str(resources.files("potnav") / "data" / "maps" / "map.yaml"))
