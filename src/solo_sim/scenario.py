"""Scenario files: loading, validating, and the frozen configuration they become.

A scenario is a TOML file (schema in docs/reference.md). Every key is checked: an unknown key, a
wrong type, a non-finite number or a value outside its physical range is a ``ScenarioError`` whose
one-line message starts with the file and the dotted key. Angles are degrees in the file (the
edge) and radians everywhere after loading.
"""

import dataclasses
import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .controllers import canonical_name, controller_class
from .disturbances import TorqueDisturbance
from .errors import (
    InputError,
    ScenarioError,
    cut,
    load_toml,
    number_problem,
    range_problem,
    read_input_text,
    shown,
)
from .plant.config import PAPER, PRESETS, PlantConfig, check_plant_rates, plant_from_table
from .references import SampledReference, Step, StepReference
from .trace import AXES
from .vehicle import ACTUATIONS, VehicleConfig

MAX_DURATION_S = 1000.0  # longer runs are almost surely a typo (hours, or ms meant as s)


def checked_duration(value: Any, name: str, error: type[InputError] = InputError) -> float:
    """``value`` as a run's duration in s (a finite number in (0, MAX_DURATION_S]); anything
    else is one ``error`` line naming ``name`` (``duration_s``, ``--duration``, ``file: key``)."""
    if isinstance(value, np.floating | np.integer):  # numpy's scalars are numbers too
        value = value.item()
    if (problem := range_problem(value, 0.0, MAX_DURATION_S, lo_open=True)) is not None:
        raise error(f"{name}: {problem}")
    return float(value)


def checked_seed(value: Any, name: str, error: type[InputError] = InputError) -> int:
    """``value`` as a seed (an integer, numpy's too, in [0, 2^63)); anything else is one
    ``error`` line naming ``name``."""
    if isinstance(value, np.integer):
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int):
        raise error(f"{name}: expected an integer, got {shown(value)}")
    if not 0 <= value < 2**63:
        raise error(f"{name}: must be between 0 and 2^63 - 1, got {shown(value)}")
    return value


@dataclass(frozen=True)
class SimConfig:
    """Rates (Hz) and actuation; checked on construction, whether from a file or from code."""

    physics_rate_hz: int = 1000
    control_rate_hz: int = 1000
    actuation: str = "ideal"

    def __post_init__(self) -> None:
        for key, lo, hi in (("physics_rate_hz", 100, 100_000),
                            ("control_rate_hz", 1, self.physics_rate_hz)):  # fmt: skip
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int):
                raise ScenarioError(f"sim.{key}: expected an integer, got {shown(v)}")
            if not lo <= v <= hi:
                raise ScenarioError(f"sim.{key}: must be between {lo} and {hi}, got {shown(v)}")
        if self.physics_rate_hz % self.control_rate_hz:
            raise ScenarioError(
                f"sim.control_rate_hz: {self.control_rate_hz} Hz does not divide the physics "
                f"rate {self.physics_rate_hz} Hz exactly"
            )
        if self.actuation not in ACTUATIONS:
            raise ScenarioError(
                f"sim.actuation: must be one of {', '.join(ACTUATIONS)}; got {self.actuation!r}"
            )

    @property
    def decimation(self) -> int:
        return self.physics_rate_hz // self.control_rate_hz


@dataclass(frozen=True)
class ThrustConfig:
    """u_z = m g / (cos φ cos θ) (the paper's assumption), optionally with a PD altitude hold."""

    altitude_hold: bool = False


@dataclass(frozen=True)
class ControllerConfig:
    name: str = "atsmc"
    gains: Any = None  # the controller's Gains dataclass; None: its defaults (Table 2 for ATSMC)


@dataclass(frozen=True)
class Scenario:
    name: str
    source: str  # the file it came from, for messages and metadata
    text: str  # the file's text, recorded in the log
    duration_s: float = 5.0
    seed: int = 0
    description: str = ""
    sim: SimConfig = SimConfig()
    thrust: ThrustConfig = ThrustConfig()
    controller: ControllerConfig = ControllerConfig()
    reference: StepReference | SampledReference = StepReference()
    initial_attitude_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)  # φ, θ, ψ at t = 0
    disturbance: TorqueDisturbance = TorqueDisturbance()
    vehicle: VehicleConfig = VehicleConfig()
    plant: PlantConfig = PAPER
    vehicle_name: str = ""  # a vehicle file's name (vehicle_file.with_vehicle): in output names

    def __post_init__(self) -> None:
        # A Scenario built in code gets the checks a file gets (the file's are done already,
        # with its keys; these repeat the ones a constructor call can break).
        d = checked_duration(self.duration_s, f"{self.source}: duration_s", ScenarioError)
        # Stored as Python's own types: a numpy scalar would reach the log's metadata and JSON.
        object.__setattr__(self, "duration_s", d)
        seed = checked_seed(self.seed, f"{self.source}: seed", ScenarioError)
        object.__setattr__(self, "seed", seed)
        if not isinstance(self.sim, SimConfig):
            raise ScenarioError(f"{self.source}: sim: expected a SimConfig")
        _check_timing(self.sim, d, self.source, "duration_s")
        check_plant_rates(self.plant, self.sim.physics_rate_hz, self.source)

    @property
    def n_ticks(self) -> int:
        return round(self.duration_s * self.sim.control_rate_hz)


class _Table:
    """One TOML table being read: typed getters that name the file and key, and a final check
    that no key was left unread (an unknown key is an error, not ignored; one close to a key the
    reader asked for gets a "did you mean")."""

    def __init__(self, data: Any, where: str, prefix: str) -> None:
        if not isinstance(data, dict):
            raise ScenarioError(f"{where}: {prefix.rstrip('.')}: expected a table")
        self.data, self.where, self.prefix, self.seen = data, where, prefix, set()
        self.known: set[str] = set()  # every key asked for, present or not: the table's schema

    def _fail(self, key: str, msg: str) -> None:
        raise ScenarioError(f"{self.where}: {self.prefix}{key}: {msg}")

    def has(self, key: str) -> bool:
        self.known.add(key)
        return key in self.data

    def raw(self, key: str, default: Any) -> Any:
        self.seen.add(key)
        self.known.add(key)
        return self.data.get(key, default)

    def table(self, key: str) -> "_Table":
        return _Table(self.raw(key, {}), self.where, f"{self.prefix}{key}.")

    def number(self, key: str, default: float, lo: float, hi: float, *, lo_open=False) -> float:
        v = self.raw(key, default)
        if (problem := range_problem(v, lo, hi, lo_open)) is not None:
            self._fail(key, problem)
        return float(v)

    def integer(self, key: str, default: int, lo: int, hi: int) -> int:
        v = self.raw(key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            self._fail(key, f"expected an integer, got {shown(v)}")
        if not lo <= v <= hi:
            self._fail(key, f"must be between {lo} and {hi}, got {shown(v)}")
        return v

    def string(self, key: str, default: str, choices: tuple[str, ...] | None = None) -> str:
        v = self.raw(key, default)
        if not isinstance(v, str):
            self._fail(key, f"expected a string, got {shown(v)}")
        if choices is not None and v not in choices:
            self._fail(key, f"must be one of {', '.join(choices)}; got {shown(v)}")
        return v

    def boolean(self, key: str, default: bool) -> bool:
        v = self.raw(key, default)
        if not isinstance(v, bool):
            self._fail(key, f"expected true or false, got {shown(v)}")
        return v

    def vector(self, key: str, default: tuple, n: int, lo: float, hi: float) -> tuple:
        v = self.raw(key, default)
        if not isinstance(v, list | tuple) or len(v) != n:
            self._fail(key, f"expected a list of {n} numbers, got {shown(v)}")
        out = tuple(self._num(key, x) for x in v)
        for x in out:
            if not lo <= x <= hi:
                self._fail(key, f"every element must be between {lo:g} and {hi:g}, got {x:g}")
        return out

    def _num(self, key: str, v: Any) -> float:
        if (problem := number_problem(v)) is not None:
            self._fail(key, problem)
        return float(v)

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.seen)
        if unknown:
            close = difflib.get_close_matches(unknown[0], sorted(self.known - set(self.data)), 1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            self._fail(cut(unknown[0]), f"unknown key{hint}")


def _steps(tbl: _Table, axis: str) -> tuple[Step, ...]:
    key = f"{axis}_deg"
    pairs = tbl.raw(key, [])
    limit = 180.0 if axis == "yaw" else 90.0
    if not isinstance(pairs, list):
        tbl._fail(key, f"expected a list of [time_s, angle_deg] pairs, got {shown(pairs)}")
    steps, last = [], -math.inf
    for pair in pairs:
        if not isinstance(pair, list) or len(pair) != 2:
            tbl._fail(key, f"expected [time_s, angle_deg] pairs, got {shown(pair)}")
        t, deg = tbl._num(key, pair[0]), tbl._num(key, pair[1])
        if t < 0.0 or t <= last:
            tbl._fail(key, f"step times must be >= 0 s and increasing, got {t:g} s")
        outside = abs(deg) > limit if axis == "yaw" else abs(deg) >= limit
        if outside:
            tbl._fail(key, f"angle must be within ±{limit:g} deg (paper A.4), got {deg:g}")
        steps.append(Step(axis, t, math.radians(deg)))
        last = t
    return tuple(steps)


def resolve_rates(sim: SimConfig, controller: str) -> SimConfig:
    """The rates a run uses: a controller with a native loop rate (``pid``: the Solo's 400 Hz)
    runs at it, and physics then runs at the least common multiple of the scenario's physics rate
    and that rate (2 kHz for the paper's 1 kHz scenarios), so the control period stays exact."""
    native = controller_class(controller).native_rate_hz
    if native is None or native == sim.control_rate_hz:
        return sim
    return dataclasses.replace(
        sim, physics_rate_hz=math.lcm(sim.physics_rate_hz, native), control_rate_hz=native
    )


def _check_timing(sim: SimConfig, duration_s: float, where: str, key: str) -> None:
    if sim.physics_rate_hz % sim.control_rate_hz:
        raise ScenarioError(
            f"{where}: sim.control_rate_hz: {sim.control_rate_hz} Hz does not divide the physics "
            f"rate {sim.physics_rate_hz} Hz exactly"
        )
    ticks = duration_s * sim.control_rate_hz
    if abs(ticks - round(ticks)) > 1e-6 or round(ticks) < 1:
        raise ScenarioError(
            f"{where}: {key}: {duration_s:g} s is not a whole number of control periods "
            f"(1/{sim.control_rate_hz} s)"
        )


def _optional(t: "_Table", key: str, hi: float, default: float | None) -> float | None:
    """A number in (0, hi] where the table has ``key``, else ``default`` (None: the model
    file's value)."""
    return t.number(key, 0.0, 0.0, hi, lo_open=True) if t.has(key) else default


def vehicle_from_table(t: "_Table", base: VehicleConfig | None = None) -> VehicleConfig:
    """The vehicle of a ``[vehicle]`` table (a scenario's, or a vehicle file's over a
    scenario's vehicle ``base``): each key the table does not set keeps ``base``'s value
    (None: the defaults, a scenario's own)."""
    base = base or VehicleConfig()
    delta = t.raw("inertia_delta", [list(r) for r in base.inertia_delta_kg_m2])
    if (
        not isinstance(delta, list)
        or len(delta) != 3
        or not all(isinstance(r, list) and len(r) == 3 for r in delta)
    ):
        t._fail("inertia_delta", f"expected a 3x3 matrix (kg m^2), got {shown(delta)}")
    delta_m = tuple(tuple(t._num("inertia_delta", v) for v in row) for row in delta)
    if any(abs(v) > 1.0 for row in delta_m for v in row):
        t._fail("inertia_delta", "elements must be within ±1 kg m^2")
    if any(delta_m[i][j] != delta_m[j][i] for i in range(3) for j in range(3)):
        t._fail("inertia_delta", "must be symmetric (an inertia matrix is)")
    vehicle = VehicleConfig(
        payload_mass_kg=t.number("payload_mass_kg", base.payload_mass_kg, 0.0, 10.0),
        payload_offset_m=t.vector("payload_offset_m", base.payload_offset_m, 3, -1.0, 1.0),
        payload_size_m=t.vector("payload_size_m", base.payload_size_m, 3, 1e-3, 1.0),
        inertia_delta_kg_m2=delta_m,
        rotor_max_thrust_n=_optional(t, "rotor_max_thrust_n", 100.0, base.rotor_max_thrust_n),
        # The vehicle's own body (a vehicle file, vehicle_file.py); the ranges are assumed, far
        # past any quad ArduCopter flies, to catch a unit slip (g for kg, cm for m).
        mass_kg=_optional(t, "mass_kg", 100.0, base.mass_kg),
        arm_length_m=_optional(t, "arm_length_m", 2.0, base.arm_length_m),
    )
    t.finish()
    return vehicle


def parse_scenario(text: str, source: str) -> Scenario:
    """A Scenario from TOML text.

    Parameters
    ----------
    text : str
        The scenario file's text (``docs/scenarios.md``).
    source : str
        What messages call it (a file's path, ``<string>``).

    Raises
    ------
    ScenarioError
        Invalid TOML, an unknown key or a bad value, named with ``source`` and the key.
    """
    text = text.removeprefix("\ufeff")  # a byte-order mark some Windows editors write
    return scenario_from_data(load_toml(text, source, ScenarioError), source, text)


def scenario_from_data(data: dict[str, Any], source: str, text: str) -> Scenario:
    """A Scenario from parsed TOML data (a sweep edits the data of its base scenario)."""
    top = _Table(data, source, "")
    name = top.string("name", Path(source).stem)
    description = top.string("description", "")
    duration = top.number("duration_s", 5.0, 0.0, MAX_DURATION_S, lo_open=True)
    seed = top.integer("seed", 0, 0, 2**63 - 1)

    t = top.table("sim")
    physics = t.integer("physics_rate_hz", 1000, 100, 100_000)
    control = t.integer("control_rate_hz", 1000, 1, physics)
    actuation = t.string("actuation", "ideal", ACTUATIONS)
    try:
        sim = SimConfig(physics, control, actuation)
    except ScenarioError as exc:
        raise ScenarioError(f"{source}: {exc}") from None
    t.finish()
    _check_timing(sim, duration, source, "duration_s")

    t = top.table("thrust")
    thrust = ThrustConfig(t.boolean("altitude_hold", False))
    t.finish()

    t = top.table("controller")
    # A controller file is relative to the scenario file's folder.
    here = Path(source).parent if Path(source).is_file() else None
    cname = canonical_name(t.string("name", "atsmc"), here)
    cls = controller_class(cname, f"{source}: controller.name")
    gains_tbl = t.raw("gains", {})
    if not isinstance(gains_tbl, dict):
        t._fail("gains", "expected a table")
    gains = cls.gains_from_mapping(gains_tbl, source) if gains_tbl else None
    t.finish()
    controller = ControllerConfig(cname, gains)
    sim = resolve_rates(sim, cname)
    _check_timing(sim, duration, source, "duration_s")

    t = top.table("reference")
    reference = StepReference(tuple(s for axis in AXES for s in _steps(t, axis)))
    t.finish()

    t = top.table("initial")
    initial = tuple(
        math.radians(t.number(f"{a}_deg", 0.0, -lim, lim))
        for a, lim in (("roll", 89.0), ("pitch", 89.0), ("yaw", 180.0))
    )
    t.finish()

    t = top.table("disturbance")
    disturbance = TorqueDisturbance(
        mean_n_m=t.vector("torque_mean_n_m", (0.0, 0.0, 0.0), 3, -10.0, 10.0),
        std_n_m=t.vector("torque_std_n_m", (0.0, 0.0, 0.0), 3, 0.0, 10.0),
        start_s=t.number("start_s", 0.0, 0.0, MAX_DURATION_S),
    )
    t.finish()

    vehicle = vehicle_from_table(top.table("vehicle"))
    plant = plant_from_table(top.table("plant"))
    check_plant_rates(plant, sim.physics_rate_hz, source)
    top.finish()
    return Scenario(
        name=name, source=source, text=text, duration_s=duration, seed=seed,
        description=description, sim=sim, thrust=thrust, controller=controller,
        reference=reference, initial_attitude_rad=initial, disturbance=disturbance,
        vehicle=vehicle, plant=plant,
    )  # fmt: skip


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file.

    Parameters
    ----------
    path : str or pathlib.Path
        The scenario file; paths in it (a controller's file, a calibration) are resolved from
        its folder.

    Raises
    ------
    ScenarioError
        A missing or unreadable file, invalid TOML, an unknown key or a bad value, named with
        the file and the key.
    """
    p = Path(path)
    # utf-8-sig (read_input_text's default): a leading byte-order mark is dropped.
    return parse_scenario(read_input_text(p, "scenario", ScenarioError), str(p))


def late_steps(scn: Scenario) -> list[str]:
    """The reference steps at or after the end of the run (so never flown), as ``roll -10 deg at
    0.5 s``, in time order; empty for a sampled reference or when every step is flown."""
    if not isinstance(scn.reference, StepReference):
        return []
    return [
        f"{s.axis} {math.degrees(s.value_rad):g} deg at {s.time_s:g} s"
        for s in sorted(scn.reference.steps, key=lambda s: (s.time_s, AXES.index(s.axis)))
        if s.time_s >= scn.duration_s - 1e-9
    ]


_LATE_LISTED = 5


def late_steps_warning(scn: Scenario) -> str | None:
    """One line for ``solo-sim: warning:`` when a reference step falls at or after the end of the
    run (a ``--duration`` or ``duration_s`` shorter than the scenario's steps); else None."""
    late = late_steps(scn)
    if not late:
        return None
    # A scenario may hold thousands of steps: the line lists the first few.
    listed = ", ".join(late[:_LATE_LISTED])
    more = f" and {len(late) - _LATE_LISTED} more" if len(late) > _LATE_LISTED else ""
    return (
        f"{scn.source}: reference: the run ends at {scn.duration_s:g} s, so "
        f"{'this step is' if len(late) == 1 else 'these steps are'} never flown: {listed}{more}"
    )


# How each override is named in its messages: by default as the Python API spells the argument;
# the command line passes its flags.
OVERRIDE_NAMES = {"duration_s": "duration_s", "seed": "seed", "controller": "controller",
                  "plant": "plant"}  # fmt: skip
OVERRIDE_FLAGS = {"duration_s": "--duration", "seed": "--seed", "controller": "--controller",
                  "plant": "--plant"}  # fmt: skip


def _plant_with_preset(scn: Scenario, name: Any, where: str) -> PlantConfig:
    if not isinstance(name, str) or name not in PRESETS:
        raise InputError(f"{where}: must be one of {', '.join(PRESETS)}; got {shown(name)}")
    try:
        table = dict(load_toml(scn.text, scn.source).get("plant", {}))
    except InputError:  # a scenario built in code (replay) has no [plant] text
        table = {}
    table["preset"] = name
    if name != "solo":
        table.pop("calibration", None)
    return plant_from_table(_Table(table, scn.source, "plant."))


def with_overrides(
    scn: Scenario,
    *,
    duration_s: float | None = None,
    seed: int | None = None,
    controller: str | None = None,
    plant: str | None = None,
    names: Mapping[str, str] = OVERRIDE_NAMES,
) -> Scenario:
    """The scenario with overrides applied and checked (a new, frozen ``Scenario``).

    Parameters
    ----------
    scn : Scenario
        The scenario to change.
    duration_s : float, optional
        Simulated seconds, > 0 (the references hold; a step after the end is never flown).
    seed : int, optional
        The run's seed, in [0, 2^63).
    controller : str, optional
        A controller's name (the built-in ones, ``FILE.py:NAME``, ``package.module:NAME``);
        its control rate replaces the scenario's where it has its own (the PID's 400 Hz).
    plant : str, optional
        ``"paper"`` or ``"solo"``: replaces the preset of the scenario's ``[plant]`` table; the
        table's other keys still apply on top of it.
    names : mapping
        How messages name the overrides: ``OVERRIDE_NAMES``, the arguments' own names, by
        default; the command line passes ``OVERRIDE_FLAGS`` (``--duration`` ...).

    Raises
    ------
    InputError
        A wrong type or value, in one line naming the override as ``names`` spells it.
    """
    changes: dict[str, Any] = {}
    if plant is not None:
        changes["plant"] = _plant_with_preset(scn, plant, names["plant"])
    if duration_s is not None:
        changes["duration_s"] = checked_duration(duration_s, names["duration_s"])
    if seed is not None:
        changes["seed"] = checked_seed(seed, names["seed"])
    if controller is not None:
        if not isinstance(controller, str):
            raise InputError(f"{names['controller']}: expected a controller's name, got "
                             f"{shown(controller)}")  # fmt: skip
        controller = canonical_name(controller)
    if controller is not None and controller != scn.controller.name:
        controller_class(controller, names["controller"])
        changes["controller"] = ControllerConfig(controller)
        changes["sim"] = resolve_rates(scn.sim, controller)
    sim = changes.get("sim", scn.sim)
    check_plant_rates(changes.get("plant", scn.plant), sim.physics_rate_hz, scn.source)
    _check_timing(
        sim,
        changes.get("duration_s", scn.duration_s),
        scn.source,
        names["duration_s"] if duration_s is not None else "duration_s",
    )
    return dataclasses.replace(scn, **changes)
