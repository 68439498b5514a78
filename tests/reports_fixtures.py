"""Small certificates for the report tests (tests/fixtures/cert_*.json).

``cert_room_gain.json``: the L-room ``POLYGON ((0 0, 4 0, 4 1, 2 1, 2 3, 0 3, 0 0))``, goal 3.5,0.5,
``certify --gain --edecay`` (K_min 200.5 in cell 0, 1763 in the goal cell 1).
``cert_maze_limits.json``: ``certify --example --V-max 1.5 --U-max 40`` with the bulky evidence
(Gram matrices, hand-off proofs, per-cell evidence) dropped: ``savable.handoff`` falsified for cell 1.
"""

from __future__ import annotations

import json
from pathlib import Path

__all__ = ["FIX", "load_fixture"]

FIX = Path(__file__).parent / "fixtures"


def load_fixture(name: str) -> dict:
    """A certificate of ``tests/fixtures`` parsed."""
    return json.loads((FIX / name).read_text())
