r"""Names of the SpaceEx export: the namespace, the scenarios, location names, the semantics note.

Shared by the writer (:mod:`verify.model.spaceex`), the cfg (:mod:`verify.model.spaceex_cfg`)
and the reader (:mod:`verify.model.spaceex_read`).

Examples
--------
>>> location_name("c3.nominal", "centre")
'c3_nominal_centre'
"""

from __future__ import annotations

import re

from verify.model.expressions import CELL_FUNCTIONS

__all__ = ["SPACEEX_NS", "SCENARIOS", "SPACEEX_SEMANTICS", "location_name"]

#: XML namespace of the SX format.
SPACEEX_NS = "http://www-verimag.imag.fr/xml-namespaces/sspaceex"
#: Accepted ``scenario`` values of the ``.cfg``.
SCENARIOS = ("supp", "phaver")
#: A potnav location name: ``c<cell>_<policy>[_centre]``.
LOCATION_PATTERN = re.compile(r"c(0|[1-9][0-9]*)_(save|intermediate|nominal|goal)(_centre)?")
#: A call of one of the automaton's cell functions (``X1(``, ...), which SpaceEx does not define.
CELL_CALL = re.compile(r"\b(" + "|".join(CELL_FUNCTIONS) + r")\s*\(")

#: What the export encodes of potnav's semantics (also in the XML note, the cfg and certificates).
SPACEEX_SEMANTICS = (
    "urgency (switch up as soon as a higher domain holds) and priority (first enabled transition) of "
    "potnav's automaton are encoded through invariants: save holds while |v|^2 >= V_max^2, intermediate "
    "while |u_nom|^2 >= U_max^2; not encoded: on those closed boundaries both successors are allowed, and "
    "a run may stop on an outlet guard; transitions are listed in priority order per source"
)


def location_name(mode_id: str, piece: str | None) -> str:
    """SX location name of a mode piece (``"c3.nominal", "centre"`` -> ``"c3_nominal_centre"``).

    Parameters
    ----------
    mode_id : str
        The automaton's mode id (``c<cell>.<policy>``).
    piece : {"outer", "centre"} or None
        The field's piece (``None`` for Save).

    Examples
    --------
    >>> location_name("c3.nominal", "outer"), location_name("c0.save", None)
    ('c3_nominal', 'c0_save')
    """
    base = mode_id.replace(".", "_")
    return base + "_centre" if piece == "centre" else base
