r"""potnav: composed local potential fields for robot navigation.

The model of Conner, Rizzi and Choset (IROS 2003): a free space cut into
convex cells, ordered toward a goal, each with a harmonic potential pulled
back through a map :math:`\varphi` to the unit disk, whose field drives a
kinematic or a dynamic robot out through one outlet face.

Main entry points: :class:`FreeSpace`, :func:`deploy`, :class:`Deployment`,
:class:`Cell`, :func:`simulate`.
"""

from importlib import import_module

_WHERE = {
    "Cell": "potnav.cell",
    "check_exact": "potnav.decompose",
    "decompose": "potnav.decompose",
    "Deployment": "potnav.deployment",
    "deploy": "potnav.deployment",
    "FreeSpace": "potnav.geometry",
    "GoalPolicy": "potnav.policies",
    "KinematicPolicy": "potnav.policies",
    "NominalPolicy": "potnav.policies",
    "SimulationResult": "potnav.simulate",
    "simulate": "potnav.simulate",
    **{
        name: "potnav.errors"
        for name in (
            "PotnavError", "InputError", "FormatError", "GeometryError", "OutsideFreeSpaceError",
            "DecompositionError", "DeploymentError", "UnreachableError", "NumericalError",
        )
    },
}


def __getattr__(name: str):
    """Import public names on first use (keeps ``import potnav`` light)."""
    try:
        module = _WHERE[name]
    except KeyError:
        raise AttributeError(f"module 'potnav' has no attribute {name!r}") from None
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)


__all__ = [
    "Cell",
    "Deployment",
    "FreeSpace",
    "SimulationResult",
    "KinematicPolicy",
    "NominalPolicy",
    "GoalPolicy",
    "check_exact",
    "decompose",
    "deploy",
    "simulate",
    "PotnavError",
    "InputError",
    "FormatError",
    "GeometryError",
    "OutsideFreeSpaceError",
    "DecompositionError",
    "DeploymentError",
    "UnreachableError",
    "NumericalError",
]

__version__ = "0.1.0"
