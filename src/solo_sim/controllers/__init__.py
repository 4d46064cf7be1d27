"""Attitude controllers, all behind the interface in ``base.py``, selectable by name.

Built-in: ``atsmc``, ``smc``, ``atsm``, ``aqcsm``, ``pid``. Any other name is found by
``loading.py``: an installed plugin, ``package.module:Name`` or ``path/to/file.py:Name``, either a
compiled controller or a plain Python callback (``python.py``).
"""

from ..errors import InputError
from .aqcsm import AQCSM
from .atsm import ATSM
from .atsmc import ATSMC
from .base import Controller
from .loading import IN_MEMORY_PREFIX, canonical_name, display_name, entry_points, load
from .pid import PID
from .python import ControllerError, Reference, State
from .smc import SMC

REGISTRY: dict[str, type[Controller]] = {cls.name: cls for cls in (ATSMC, SMC, ATSM, AQCSM, PID)}


# Controllers handed over in memory (``solo_sim.simulate(..., controller=obj)``): this process
# only.
_IN_MEMORY: dict[str, type[Controller]] = {}


def register(cls: type[Controller], name: str | None = None) -> str:
    """Make ``cls`` findable by ``name`` (default: its own) in this process; returns the name."""
    name = name or cls.name
    if name in REGISTRY and REGISTRY[name] is not cls:
        raise InputError(f"controller: {name!r} is a built-in controller's name")
    _IN_MEMORY[name] = cls
    return name


def unused_name(base: str) -> str:
    """``base``, or ``base#2``, ``base#3``, ...: the first no controller in this process has."""
    name, n = base, 1
    while name in _IN_MEMORY:
        n += 1
        name = f"{base}#{n}"
    return name


def controller_class(name: str, where: str = "--controller") -> type[Controller]:
    """The controller class called ``name``; an unknown or broken one is an input error."""
    if name in _IN_MEMORY:
        return _IN_MEMORY[name]
    return load(name, REGISTRY, where)


def available() -> dict[str, str]:
    """Every controller solo-sim can see without being told a file: name -> where it is from."""
    out = {name: f"built-in ({cls.__module__})" for name, cls in REGISTRY.items()}
    out.update({name: f"entry point {ep.value}" for name, ep in entry_points().items()})
    return out


__all__ = [
    "IN_MEMORY_PREFIX",
    "REGISTRY",
    "Controller",
    "ControllerError",
    "Reference",
    "State",
    "available",
    "canonical_name",
    "controller_class",
    "display_name",
    "register",
    "unused_name",
]
