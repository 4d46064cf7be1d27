"""The attitude-tracking task: its options, the episode scenarios, action scales, observation size.

Nothing here imports gymnasium: ``attitude.py`` and ``vector.py`` build the spaces, and the
policy wrapper (``policy.py``) reuses the same task to scale actions and build observations.
"""

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import params
from ..errors import InputError, number_problem, shown
from ..plant.motors import LAYOUT_CODES
from ..references import Step, StepReference
from ..scenario import OVERRIDE_NAMES, ControllerConfig, Scenario, with_overrides
from ..sim import scenario_vehicle
from ..trace import AXES
from ..vehicle_file import VEHICLE_NAMES, open_vehicle, with_vehicle
from . import injected
from .kernels import N_BASE_OBS

ACTION_MODES = ("torque", "rotors")
REFERENCES = ("random", "scenario")

# Default torque scale (N m, FRD): what the rotor limits allow on the paper's "+" frame, l F_max on
# roll and pitch (one rotor at F_max, its opposite at 0) and 2 c F_max on yaw (one pair at F_max).
DEFAULT_MAX_TORQUE_N_M: tuple[float, float, float] = (
    params.ARM_LENGTH_M * params.ROTOR_MAX_THRUST_N,
    params.ARM_LENGTH_M * params.ROTOR_MAX_THRUST_N,
    2.0 * params.YAW_COEFFICIENT_M * params.ROTOR_MAX_THRUST_N,
)


@dataclass(frozen=True)
class TaskConfig:
    """The options of ``SoloAttitude-v0`` (keyword arguments of the environment).

    * ``plant``: ``"paper"`` or ``"solo"`` (None: the scenario's own plant; paper by default);
    * ``vehicle``: a vehicle file's path (a vehicle.toml, or a folder ``solo-sim calibrate``
      wrote), whose ``[plant]`` replaces the scenario's and ``[vehicle]`` keys the scenario's,
      as ``solo-sim run --vehicle`` does (not with ``plant``: one plant flies);
    * ``action_mode``: ``"torque"`` (3 normalised torques) or ``"rotors"`` (4 thrust fractions);
    * ``episode_s``: steps per episode = ``episode_s`` x control rate (1 kHz), then truncation;
    * ``max_torque_n_m``: torque per unit action (default ``DEFAULT_MAX_TORQUE_N_M``);
    * ``reference``: ``"random"`` steps each episode, or ``"scenario"``: the scenario's own;
    * ``steps_per_axis``, ``max_step_deg``: random steps per axis, uniform within ±max (deg);
    * ``error_weights``, ``action_rate_penalty``, ``crash_penalty``: the reward (see the package);
    * ``scenario``: the base scenario (a bundled name, path, TOML text, dict or ``Scenario``):
      its vehicle, plant table, disturbance, initial attitude and rates are used.
    """

    plant: str | None = None
    action_mode: str = "torque"
    episode_s: float = 5.0
    max_torque_n_m: tuple[float, float, float] | None = None
    reference: str = "random"
    steps_per_axis: int = 2
    max_step_deg: tuple[float, float, float] = (20.0, 20.0, 45.0)
    error_weights: tuple[float, float, float] = (1.0, 1.0, 0.5)
    action_rate_penalty: float = 0.01
    crash_penalty: float = 100.0
    scenario: Any = None
    vehicle: Any = None

    def __post_init__(self) -> None:
        where = "SoloAttitude"
        if self.action_mode not in ACTION_MODES:
            raise InputError(f"{where}: action_mode: must be one of {', '.join(ACTION_MODES)}; "
                             f"got {self.action_mode!r}")  # fmt: skip
        if self.reference not in REFERENCES:
            raise InputError(f"{where}: reference: must be one of {', '.join(REFERENCES)}; "
                             f"got {self.reference!r}")  # fmt: skip
        for key in ("max_torque_n_m", "max_step_deg", "error_weights"):
            v = getattr(self, key)
            if v is None:
                continue
            # numpy's scalars (an array's elements) as Python's, which number_problem knows.
            xs = [x.item() if isinstance(x, np.generic) else x for x in v] \
                if isinstance(v, list | tuple | np.ndarray) else None  # fmt: skip
            if xs is None or len(xs) != 3 or any(number_problem(x) or x < 0.0 for x in xs):
                raise InputError(f"{where}: {key}: expected 3 finite numbers >= 0, got {shown(v)}")
        if self.max_torque_n_m is not None and min(self.max_torque_n_m) <= 0.0:
            raise InputError(f"{where}: max_torque_n_m: must be > 0, got {self.max_torque_n_m}")
        if self.max_step_deg[0] >= 90.0 or self.max_step_deg[1] >= 90.0:
            raise InputError(f"{where}: max_step_deg: roll and pitch must be below 90 deg")
        if self.max_step_deg[2] > 180.0:
            raise InputError(f"{where}: max_step_deg: yaw must be at most 180 deg")
        if isinstance(self.steps_per_axis, bool) or not isinstance(self.steps_per_axis, int) \
                or self.steps_per_axis < 0:  # fmt: skip
            raise InputError(f"{where}: steps_per_axis: expected an integer >= 0")
        for key in ("episode_s", "action_rate_penalty", "crash_penalty"):
            v = getattr(self, key)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0.0):
                raise InputError(f"{where}: {key}: expected a finite number >= 0, got {v!r}")


class Task:
    """A ``TaskConfig`` made concrete: the base scenario, its vehicle, scales and sizes."""

    def __init__(self, cfg: TaskConfig) -> None:
        from ..api import load

        self.cfg = cfg
        base = load(cfg.scenario) if cfg.scenario is not None else Scenario(
            name="soloattitude", source="solo_sim.envs", text=""
        )  # fmt: skip
        if cfg.vehicle is not None:
            vf = open_vehicle(cfg.vehicle, cfg.plant, VEHICLE_NAMES, "SoloAttitude: ")
            base = with_vehicle(base, vf)
        elif cfg.plant is not None:
            base = with_overrides(
                base, plant=cfg.plant, names={**OVERRIDE_NAMES, "plant": "SoloAttitude: plant"}
            )
        rate = base.sim.control_rate_hz
        steps = cfg.episode_s * rate
        if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
            raise InputError(f"SoloAttitude: episode_s: {cfg.episode_s:g} s is not a whole number "
                             f"(>= 1) of control periods (1/{rate} s)")  # fmt: skip
        self.n_steps = round(steps)
        self.control_rate_hz = rate
        # Tick 0 is run by reset (the first observation); steps run ticks 1 .. n_steps.
        self.base = dataclasses.replace(
            base,
            controller=ControllerConfig(injected.CONTROLLER_NAME),
            duration_s=(self.n_steps + 1) / rate,
        )
        self.vehicle = scenario_vehicle(self.base)
        v = self.vehicle
        self.rotors = cfg.action_mode == "rotors"
        self.n_act = 4 if self.rotors else 3
        self.n_obs = N_BASE_OBS + self.n_act
        self.rotor_max_thrust_n = v.rotor_max_thrust_n
        torque = DEFAULT_MAX_TORQUE_N_M if cfg.max_torque_n_m is None else cfg.max_torque_n_m
        self.max_torque_n_m = tuple(float(x) for x in torque)
        self.scale = (np.full(3, v.rotor_max_thrust_n) if self.rotors
                      else np.asarray(self.max_torque_n_m, dtype=np.float64))  # fmt: skip
        self.geom = np.array([v.arm_length_m, v.yaw_coefficient_m,
                              LAYOUT_CODES[self.base.plant.rotor_layout]])  # fmt: skip
        self.weights = np.asarray(cfg.error_weights, dtype=np.float64)
        self.low = 0.0 if self.rotors else -1.0
        # The action in effect before the first step: hover thrust on every rotor, or no torque.
        hover = v.mass_kg * params.GRAVITY_M_S2 / (4.0 * v.rotor_max_thrust_n)
        self.neutral = np.full(self.n_act, hover) if self.rotors else np.zeros(3)

    def episode_scenario(self, rng: np.random.Generator) -> Scenario:
        """The next episode's scenario: the plant's seed, then (``reference="random"``) the steps,
        drawn from ``rng`` in that order."""
        seed = int(rng.integers(0, 2**63 - 1))
        if self.cfg.reference == "scenario":
            return dataclasses.replace(self.base, seed=seed)
        return dataclasses.replace(self.base, seed=seed, reference=self.random_reference(rng))

    def random_reference(self, rng: np.random.Generator) -> StepReference:
        """``steps_per_axis`` steps per axis at uniform times in (0, episode_s), uniform values
        within ±``max_step_deg``; the reference starts at zero (hover)."""
        steps = []
        for axis, limit_deg in zip(AXES, self.cfg.max_step_deg, strict=True):
            times = np.sort(rng.uniform(0.0, self.cfg.episode_s, self.cfg.steps_per_axis))
            values = rng.uniform(-1.0, 1.0, self.cfg.steps_per_axis) * math.radians(limit_deg)
            steps += [Step(axis, float(t), float(a)) for t, a in zip(times, values, strict=True)]
        return StepReference(tuple(steps))
