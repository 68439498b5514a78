r"""potnav: composed local potential fields for robot navigation.

The model of Conner, Rizzi and Choset (IROS 2003): a free space cut into
convex cells, ordered toward a goal, each with a harmonic potential pulled
back through a map :math:`\varphi` to the unit disk, whose field drives a
kinematic or a dynamic robot out through one outlet face.

Main entry points: :class:`FreeSpace`, :func:`deploy`, :class:`Deployment`,
:class:`Cell`, :func:`simulate`, :func:`simulate_hybrid` (under speed and acceleration limits).
Every public name is listed once, in ``_WHERE`` (name -> defining module), and imported on
first use, so ``import potnav`` stays light.  No submodule shares a public function's name
(:mod:`potnav.simulation` holds :func:`simulate`, :mod:`potnav.decomposition` holds
:func:`decompose`), so ``from potnav import simulate`` is always the function.

>>> import potnav
>>> potnav.simulate.__module__, potnav.decompose.__module__
('potnav.simulation', 'potnav.decomposition')
"""

from importlib import import_module

_WHERE = {
    "Cell": "potnav.cell",
    "Controller": "potnav.controller",
    "Deployment": "potnav.deployment",
    "FreeSpace": "potnav.geometry",
    "SimulationResult": "potnav.simulation",
    "KinematicPolicy": "potnav.policies",
    "NominalPolicy": "potnav.policies",
    "GoalPolicy": "potnav.policies",
    "check_exact": "potnav.decomposition",
    "decompose": "potnav.decomposition",
    "deploy": "potnav.deployment",
    "simulate": "potnav.simulation",
    "HybridResult": "potnav.hybrid",
    "simulate_hybrid": "potnav.hybrid",
    "PotnavError": "potnav.errors",
    "InputError": "potnav.errors",
    "FormatError": "potnav.errors",
    "GeometryError": "potnav.errors",
    "OutsideFreeSpaceError": "potnav.errors",
    "DecompositionError": "potnav.errors",
    "DeploymentError": "potnav.errors",
    "UnreachableError": "potnav.errors",
    "NumericalError": "potnav.errors",
}

__all__ = list(_WHERE)  # noqa: PLE0605 (built from the one table above)


def __getattr__(name: str):
    """Import a public name on first use (keeps ``import potnav`` light)."""
    try:
        module = _WHERE[name]
    except KeyError:
        raise AttributeError(f"module 'potnav' has no attribute {name!r}") from None
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    """Return the public names (``__all__``) and nothing of the machinery."""
    return sorted(__all__)


__version__ = "0.1.0"
