"""The Python API: run a scenario with any controller and get its signals, metrics and log.

::

    import solo_sim

    result = solo_sim.simulate("nominal", controller="examples/pd_controller.py:PD")
    result.status, result["roll"], result.metrics["axes"]["roll"]["settling_time_s"]
    result.to_pandas()                   # one column per log field (the extra "pandas")
    result.write_mcap("pd.mcap")         # the same log `solo-sim run` writes

``scenario`` is a bundled scenario's name, a path, TOML text, a dict of the file's tables, or a
``Scenario``; each form is validated exactly as a file is (the same one-line messages, raised as
``solo_sim.InputError``). ``controller`` is a name as on the command line, a ``Controller``
subclass, or a plain Python callback (a function or a callable object, see
``solo_sim.controllers.python``); an in-memory callback runs in this process only (sweep workers
import controllers from files).
"""

import inspect
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .controllers import IN_MEMORY_PREFIX, Controller, register, unused_name
from .controllers.python import python_controller
from .errors import InputError, checked_path, load_toml
from .resources import resolve_file
from .runner import RunOutput, prepare_out_dir, run_scenario
from .scenario import Scenario, load_scenario, parse_scenario, scenario_from_data, with_overrides
from .trace import COLUMNS
from .vehicle_file import VEHICLE_NAMES, open_vehicle, with_vehicle

_OVERRIDES = ("duration_s", "seed", "plant", "vehicle")
# Each callback handed over in memory, by id, with its name: the same callback keeps its name
# (and so its log's name) from run to run. Holding it here, as its registered class does, keeps
# its id from being reused.
_CALLBACK_NAMES: dict[int, tuple[Any, str]] = {}


@dataclass
class Result:
    """A finished run: ``status`` ("ok", "diverged" or "failed"), ``reason``, ``t`` (s), each
    recorded signal by its log name (``result["roll"]``, rad; ``result["tau_roll"]``, N m; the
    Trace's columns, ``Result.columns``), and ``metrics`` (as in ``metrics.json``)."""

    output: RunOutput

    columns = COLUMNS

    @property
    def status(self) -> str:
        return self.output.result.status

    @property
    def reason(self) -> str | None:
        return self.output.result.reason

    @property
    def scenario(self) -> Scenario:
        return self.output.scenario

    @property
    def t(self) -> np.ndarray:
        return self.output.result.trace["t_s"]

    @property
    def metrics(self) -> dict[str, Any]:
        return self.output.metrics

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in COLUMNS:
            raise KeyError(f"{name!r}: not a recorded signal (see Result.columns)")
        return self.output.result.trace[name]

    def to_pandas(self):
        """A ``pandas.DataFrame``, one column per signal, indexed by ``t_s``."""
        try:
            import pandas as pd
        except ImportError:
            raise InputError(
                "to_pandas: needs pandas, the optional extra 'pandas': "
                "pip install -e '.[pandas]' (or pip install pandas)"
            ) from None
        trace = self.output.result.trace
        return pd.DataFrame(trace.data, columns=list(COLUMNS)).set_index("t_s")

    def write_mcap(self, path: str | Path) -> Path:
        """The run's log, as ``solo-sim run`` writes it (``/tf``, ``/solo/*``, ``/scene``)."""
        from .logging.mcap_log import McapLog
        from .sim import scenario_vehicle

        scn = self.scenario
        log = McapLog(checked_path(path, "path"), scenario_vehicle(scn).model,
                      {"scenario_name": scn.name, "controller": scn.controller.name,
                       "seed": str(scn.seed), "plant": scn.plant.preset},
                      plant_channels=not scn.plant.is_paper)  # fmt: skip
        log.log_block(self.output.result.trace)
        return log.finish({"status": self.status, "reason": self.reason or ""})


def load(scenario: Any) -> Scenario:
    """A validated ``Scenario`` from any of the forms ``simulate`` takes.

    Parameters
    ----------
    scenario : str, pathlib.Path, dict or Scenario
        A bundled scenario's name, a path, TOML text (a string holding ``=`` or a newline), a
        dict of the file's tables, or a ``Scenario`` (returned as it is).

    Raises
    ------
    InputError
        A missing file, an unknown key or a bad value, named with the file (or form) and key.
    """
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, dict):
        return scenario_from_data(scenario, "<dict>", "")
    if isinstance(scenario, Path):
        return load_scenario(scenario)
    if isinstance(scenario, str):
        if "\n" in scenario or "=" in scenario:
            return parse_scenario(scenario, "<string>")
        return load_scenario(resolve_file(scenario))
    raise InputError(
        f"scenario: expected a name, a path, TOML text, a dict or a Scenario; got "
        f"{type(scenario).__name__}"
    )


def controller_name(controller: Any) -> str:
    """The name a scenario records for ``controller`` (registered if it lives in memory)."""
    if isinstance(controller, str):
        return controller
    if inspect.isclass(controller) and issubclass(controller, Controller):
        return register(controller)
    if callable(controller):
        if (known := _CALLBACK_NAMES.get(id(controller))) is not None:
            return known[1]
        label = getattr(controller, "__name__", type(controller).__name__)
        # An instance's calls are the callback; wrap it as a function so it is not rebuilt.
        target = controller if inspect.isfunction(controller) or inspect.isclass(controller) \
            else _bound(controller)  # fmt: skip
        name = unused_name(f"{IN_MEMORY_PREFIX}{label}")
        register(python_controller(target, name, "in memory"), name)
        _CALLBACK_NAMES[id(controller)] = (controller, name)
        return name
    raise InputError(
        f"controller: expected a name, a Controller subclass or a callable; got "
        f"{type(controller).__name__}"
    )


def _bound(obj: Any):
    def call(t, state, ref):
        return obj(t, state, ref)

    call.output = getattr(obj, "output", "torques")  # type: ignore[attr-defined]
    call.reset = getattr(obj, "reset", None)  # type: ignore[attr-defined]
    call.__name__ = type(obj).__name__
    return call


def simulate(
    scenario: Any,
    controller: Any = None,
    *,
    out_dir: str | Path | None = None,
    **overrides: Any,
) -> Result:
    """Run ``scenario`` (with ``controller`` if given) and return its :class:`Result`.

    Parameters
    ----------
    scenario : str, pathlib.Path, dict or Scenario
        A bundled scenario's name (``"nominal"``), a path to a scenario file, TOML text, a dict
        of the file's tables, or a ``Scenario`` (:func:`load`).
    controller : str, callable or Controller class, optional
        A controller's name (``"pid"``, ``"FILE.py:NAME"``), a function ``control(t, state,
        ref) -> (tau_roll, tau_pitch, tau_yaw)`` (N m, FRD), a class of such callables, or a
        compiled controller class; default: the scenario's.
    out_dir : str or pathlib.Path, optional
        Where to write the run's MCAP log and ``metrics.json`` (``metrics_solo.json`` on the
        solo plant), as ``solo-sim run`` does; default: nothing is written.
    **overrides
        ``duration_s`` (float, s, > 0), ``seed`` (int in [0, 2^63)), ``plant`` (``"paper"`` or
        ``"solo"``), ``vehicle`` (a vehicle file's path, or a folder ``solo-sim calibrate``
        wrote: its ``[plant]`` replaces the scenario's and its ``[vehicle]`` keys the
        scenario's, and its name is in the log's name, as with ``solo-sim run --vehicle``; not
        with ``plant``).

    Returns
    -------
    Result
        The run's signals, metrics, status and, with ``out_dir``, its log's path.

    Raises
    ------
    InputError
        A wrong type or value, named as this function spells the argument
        (``duration_s: expected a number, got '1'``); nothing is written then.
    """
    unknown = sorted(set(overrides) - set(_OVERRIDES))
    if unknown:
        raise InputError(
            f"simulate: unknown override {unknown[0]!r} (known: {', '.join(_OVERRIDES)})"
        )
    out = None if out_dir is None else checked_path(out_dir, "out_dir")
    scn = load(scenario)
    name = None if controller is None else controller_name(controller)
    vehicle = overrides.pop("vehicle", None)
    scn = with_overrides(scn, controller=name, **overrides)
    if vehicle is not None:
        scn = with_vehicle(scn, open_vehicle(vehicle, overrides.get("plant"), VEHICLE_NAMES))
    if out is not None:
        from .sim import scenario_vehicle

        scenario_vehicle(scn)  # a vehicle no body could be is refused before the folder exists
        prepare_out_dir(out, "out_dir")
    return Result(run_scenario(scn, out))


def scenario_text(path: str | Path) -> dict[str, Any]:
    """A scenario file's tables, to edit and hand to ``simulate`` as a dict."""
    try:
        text = checked_path(path, "path").read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the scenario: {exc}") from None
    return load_toml(text, str(path))
