"""solo-sim: a MuJoCo testbed for quadrotor attitude control on the 3DR Solo.

The Python API (``docs/api.md``)::

    import solo_sim
    result = solo_sim.simulate("nominal", controller=my_callback)

``simulate`` and ``load`` (``api.py``) take a scenario as a bundled name, a path, TOML text, a
dict or a ``Scenario``; ``Result`` holds the signals, metrics and log; ``run_batch`` runs many
seeds of one scenario, ``run_sweep`` a sweep file; ``State`` and ``Reference`` are what a Python
controller callback receives. Every mistake of the caller's is an ``InputError`` with one line
that names the file (or form) and the key; every exception solo-sim raises on purpose is a
``SoloSimError``, importable from ``solo_sim`` and ``solo_sim.errors``.
"""

from .errors import FOLDER_ERRORS as _FOLDER_ERRORS  # light: no MuJoCo, no numba

__version__ = "0.1.0"

_LAZY = {
    "simulate": "api", "load": "api", "Result": "api",
    "Scenario": "scenario", "run_batch": "batch", "run_sweep": "sweep",
    "State": "controllers.python", "Reference": "controllers.python",
    "Controller": "controllers.base",
    "InputError": "errors", "SoloSimError": "errors", "RunFailed": "errors",
    "ScenarioError": "errors", "UnphysicalVehicleError": "errors", "ActionError": "errors",
    **dict.fromkeys(_FOLDER_ERRORS, "errors"),
}  # fmt: skip
__all__ = ["__version__", *_LAZY]
_SUBMODULES = ("api", "batch", "controllers", "envs", "plant", "scenario", "sim", "sweep")


def __getattr__(name: str):
    # Imported on first use: `solo-sim --help` and `import solo_sim` stay instant (no MuJoCo,
    # numba or matplotlib until something needs them).
    import importlib

    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'solo_sim' has no attribute {name!r}")
