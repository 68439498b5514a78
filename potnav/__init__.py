r"""potnav: composed local potential fields for robot navigation.

The model of Conner, Rizzi and Choset (IROS 2003): a free space cut into
convex cells, ordered toward a goal, each with a harmonic potential pulled
back through a map :math:`\varphi` to the unit disk, whose field drives a
kinematic or a dynamic robot out through one outlet face.

Main entry points: :class:`FreeSpace`, :func:`deploy`, :class:`Deployment`,
:class:`Cell`, :func:`simulate`, :func:`simulate_hybrid` (under speed and acceleration limits).
"""

import sys
import types
from importlib import import_module

_WHERE = {
    "Cell": "potnav.cell",
    "Controller": "potnav.controller",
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
    "HybridResult": "potnav.hybrid",
    "simulate_hybrid": "potnav.hybrid",
    **{
        name: "potnav.errors"
        for name in (
            "PotnavError", "InputError", "FormatError", "GeometryError", "OutsideFreeSpaceError",
            "DecompositionError", "DeploymentError", "UnreachableError", "NumericalError",
        )
    },
}


class _Package(types.ModuleType):
    """The package's module type: a public function keeps its name when its same-named submodule loads.

    ``potnav.simulate`` and ``potnav.decompose`` are functions living in submodules of the
    same name.  Loading such a submodule makes the import system bind it on the package,
    which would shadow the function (``from potnav import simulate`` would then give a
    module).  Here the binding is redirected to the function; the submodule itself stays
    importable (``from potnav.simulate import simulate``, ``importlib.import_module``).
    """

    def __setattr__(self, name, value):
        if (isinstance(value, types.ModuleType) and _WHERE.get(name) == value.__name__
                and value.__name__.rpartition(".")[2] == name):
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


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
    "HybridResult",
    "simulate_hybrid",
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
