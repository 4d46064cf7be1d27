"""The closed loop: MuJoCo physics, the paper's-frame state, a controller, the mixer, the Trace.

The loop is compiled (numba; later processes run its saved machine code, ``jit``) and calls
MuJoCo's C ``mj_step`` itself, returning to Python only between blocks of ticks. Per control tick,
``tick`` reads the MuJoCo state, converts it to the paper's frames, runs the controller's kernel,
computes the thrust, mixes to rotor thrusts (clamped in ``rotor`` mode), writes the actuator
controls and the disturbance torque, and records the row; then the physics steps ``decimation``
times with the controls held (zero-order hold).

Thrust (the paper's assumption, Section II): u_z = m g / (cos φ cos θ), with m the simulated
vehicle's actual mass (payload included), so altitude is held while the attitude law works from
Table 1's inertia alone. An optional PD altitude hold adds m (k_p Δz - k_d ż) before the division.
"""

import dataclasses
import functools
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from .. import interrupts, params
from ..controllers import Controller, ControllerError, controller_class, display_name
from ..controllers.loading import raised
from ..controllers.python import PythonController
from ..errors import InputError, SoloSimError
from ..frames import (
    paper_euler_to_mj_quat,
)
from ..plant.config import check_plant_rates
from ..plant.motors import torque_per_servo
from ..plant.pipeline import (
    plant_vectors,
)
from ..scenario import Scenario
from ..trace import (
    N_COLUMNS,
    Trace,
)  # fmt: skip
from ..vehicle import Vehicle, VehicleConfig, build_vehicle
from .loops import loop_entry, loop_for

# Layout of the vehicle parameter vector handed to the compiled tick.
_VP_L, _VP_C, _VP_FMAX, _VP_LIMITED, _VP_MASS, _VP_G, _VP_ALT, _VP_KP, _VP_KD, _VP_ZREF = range(10)

STATUS_OK, STATUS_NONFINITE, STATUS_ENVELOPE, STATUS_MUJOCO = 0, 1, 2, 3
_STATUS_REASON = {
    STATUS_NONFINITE: "a state, control or rotor thrust became NaN or infinite",
    STATUS_ENVELOPE: "roll or pitch left the paper's envelope A.4 (|angle| > 90 deg)",
}
BLOCK_S = 0.25  # the clock is checked, and on_block called, per 0.25 s of simulation
# ... or per this many ticks, if fewer: a stop waits for the block, and at 100 kHz on the solo
# plant 25,000 ticks took 0.6 to 0.9 s of wall time to simulate and log on a busy 2-core machine.
MAX_BLOCK_TICKS = 2500


@dataclass
class RunResult:
    trace: Trace
    vehicle: Vehicle
    status: str  # "ok", "diverged" or "failed" (the controller's output was not one)
    reason: str | None
    wall_s: float


def _vehicle_vector(vehicle: Vehicle, scn: Scenario, z0_m: float) -> np.ndarray:
    vp = np.zeros(10)
    vp[_VP_L] = vehicle.arm_length_m
    vp[_VP_C] = vehicle.yaw_coefficient_m
    vp[_VP_FMAX] = vehicle.rotor_max_thrust_n
    vp[_VP_LIMITED] = 1.0 if vehicle.actuation == "rotor" else 0.0
    vp[_VP_MASS] = vehicle.mass_kg
    vp[_VP_G] = params.GRAVITY_M_S2
    vp[_VP_ALT] = 1.0 if scn.thrust.altitude_hold or scn.plant.altitude_hold else 0.0
    vp[_VP_KP] = params.ALT_HOLD_KP_S2
    vp[_VP_KD] = params.ALT_HOLD_KD_S
    vp[_VP_ZREF] = z0_m
    return vp


WARNING_FLAG = threading.local()


class MujocoWarnings:
    """While entered, MuJoCo's warnings go to a list and a flag for compiled code instead of its
    default handler; ``with`` gives (texts, flag), both fresh. Reusable: an environment enters
    one per step, where building the handler each time cost a tenth of the step.

    The default handler prints them and appends them to MUJOCO_LOG.TXT in the working directory;
    a run reports them itself, with the time, in its status.
    """

    def __init__(self) -> None:
        self.texts: list[str] = []
        self.flag = np.zeros(1)
        self._handler = self._warned  # one bound method: MuJoCo keeps what it is given
        self._previous = None

    def _warned(self, text: str) -> None:
        self.texts.append(text)
        # A batch thread names its own vehicle's flag; MuJoCo calls back on the stepping thread.
        getattr(WARNING_FLAG, "flag", self.flag)[0] = 1.0

    def __enter__(self) -> tuple[list[str], np.ndarray]:
        self.texts = []
        self.flag[0] = 0.0
        self._previous = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(self._handler)
        return self.texts, self.flag

    def __exit__(self, *exc) -> None:
        mujoco.set_mju_user_warning(self._previous)


def scenario_vehicle_config(scn: Scenario) -> VehicleConfig:
    """The scenario's vehicle with the plant's moments of inertia in place of Table 1's where
    it has its own."""
    cfg = scn.vehicle
    if scn.plant.inertia_kg_m2 is not None:
        own = np.diag(scn.plant.inertia_kg_m2) - np.diag(params.INERTIA_KG_M2)
        delta = np.asarray(cfg.inertia_delta_kg_m2) + own
        cfg = dataclasses.replace(cfg, inertia_delta_kg_m2=tuple(map(tuple, delta.tolist())))
    return cfg


def scenario_vehicle(scn: Scenario) -> Vehicle:
    """The scenario's vehicle (:func:`scenario_vehicle_config`), compiled (and cached) for its
    physics rate and plant frame."""
    cfg = scenario_vehicle_config(scn)
    # Behind the firmware's mixer the PWM range limits each rotor (thrust_from_pwm): MuJoCo's clamp
    # to the paper model's F_max (9.94 N, below the Solo's 13 N) would cut thrust silently.
    actuation = "ideal" if scn.plant.allocation == "firmware" else scn.sim.actuation
    v = build_vehicle(
        cfg, actuation, 1.0 / scn.sim.physics_rate_hz, scn.source, scn.plant.rotor_layout
    )
    if scn.plant.allocation == "firmware":
        # The firmware's top PWM at full battery: the most one rotor gives.
        v = dataclasses.replace(v, rotor_max_thrust_n=scn.plant.motors.ref_thrust_n)
    return v


def controller_for(scn: Scenario, vehicle: Vehicle) -> Controller:
    """The scenario's controller, its gains adapted to the plant's mixer (on the ``solo`` plant
    the PID's output unit is the firmware mixer's own servo unit)."""
    cls = controller_class(scn.controller.name, f"{scn.source}: controller.name")
    gains = scn.controller.gains or cls.default_gains()
    if scn.plant.allocation == "firmware":
        m = scn.plant.motors
        k_rp, k_yaw = torque_per_servo.python(
            vehicle.arm_length_m, vehicle.yaw_coefficient_m, m.pwm_min_us, m.pwm_max_us,
            m.ref_thrust_n,
        )  # fmt: skip
        gains = cls.on_servo_scale(gains, k_rp, k_yaw)
    ctl = _own_code(scn, cls, "__init__", cls, 1.0 / scn.sim.control_rate_hz, gains=gains)
    _own_code(scn, cls, "bind_plant", ctl.bind_plant, vehicle.arm_length_m,
              vehicle.yaw_coefficient_m, scn.plant.rotor_layout)  # fmt: skip
    _own_code(scn, cls, f"reset({scn.seed})", ctl.reset, scn.seed)
    return ctl


# The controller's state in ``Prepared.args`` (see ``prepare``): qpos, qvel, qacc, ctrl, qfrc,
# refs, dist, cparams, cstate, ...
ARG_CSTATE = 8


def _own_code(scn: Scenario, cls: type[Controller], call: str, fn: Callable, *args, **kwargs):
    """``fn(*args, **kwargs)``, the controller's own code (a user's class may define any of it):
    what it raises is one line naming the controller, never a traceback. A failure is the
    run's, ``ControllerError`` (exit 1), except a ``ValueError`` from ``__init__`` given the
    scenario's ``[controller.gains]``: the controller refusing the user's gains (exit 2). The
    original stays chained for a caller of the Python API; the command line prints the line."""
    try:
        return fn(*args, **kwargs)
    except SoloSimError:  # already its own one line (solo-sim's code the controller called)
        raise
    except Exception as exc:
        name, what = display_name(scn.controller.name), raised(exc, cls)
        if call == "__init__" and scn.controller.gains is not None and isinstance(exc, ValueError):
            raise InputError(
                f"{scn.source}: controller.gains: {name} refused them: {what}"
            ) from exc
        raise ControllerError(f"controller {name}: {call} raised {what}", 0) from exc


@dataclass
class Prepared:
    """Everything one run's compiled loop needs, built from a scenario (``run`` and ``batch``)."""

    scn: Scenario
    vehicle: Vehicle
    data: mujoco.MjData
    controller: Controller  # kept alive for the run (a Python callback is looked up by id)
    args: tuple  # the loop's arguments after (mp, dp) and before (rows, t, j0, j1, ...)
    t: np.ndarray
    rows: np.ndarray

    def ticks_done(self, j0: int) -> int:
        """The ticks finished when an exception (a stop) left ``loop(j0, ...)``: a Python
        controller's count; a compiled loop runs no Python, so the exception came before its
        first tick (while it compiled)."""
        ctl = self.controller
        return ctl.ticks_done(self.args[ARG_CSTATE]) if isinstance(ctl, PythonController) else j0

    def loop(self, j0: int, j1: int, flag: np.ndarray, per_tick: bool = False) -> tuple[int, int]:
        """Ticks ``j0 .. j1 - 1``: (ticks done, status). ``per_tick``: the caller enters the loop
        once per tick (an environment's step), so numba's dispatcher is called, which passes 22
        arguments in about 2 µs in C; saved machine code is called through ctypes, about 1 µs
        per argument, which only a block of ticks repays."""
        d = self.data
        cls = type(self.controller)
        return (loop_for(cls).dispatcher if per_tick else loop_entry(cls))(
            self.vehicle.model._address,
            d._address,
            *self.args,
            self.rows,
            self.t,
            j0,
            j1,
            self.scn.sim.decimation,
            flag,
        )


def _reference_rows(reference, n: int, control_rate_hz: int) -> np.ndarray:
    """The reference per tick, shared by every run of the same reference (a batch's vehicles):
    the loop only reads it. Sampling it was a third of a batch vehicle's set-up. A reference
    that holds arrays (a replayed log's) is not hashable, and is sampled per run."""
    try:
        hash(reference)
    except TypeError:
        return _sampled(reference, n, control_rate_hz)
    return _shared_rows(reference, n, control_rate_hz)


def _sampled(reference, n: int, control_rate_hz: int) -> np.ndarray:
    return reference.sample(np.arange(n) * (1.0 / control_rate_hz))


_shared_rows = functools.lru_cache(maxsize=16)(_sampled)


def prepare(scn: Scenario, data: mujoco.MjData | None = None) -> Prepared:
    """Build the model, the controller, the references and the plant's random streams.

    One generator per run, seeded by the scenario; its draws come in a fixed order (the
    disturbance, then the plant's gyro bias, IMU noise and wind, each only when it is on).
    ``data`` (of the scenario's model) is reused if given: creating an MjData costs about 1 ms,
    more than a short run, and ``mj_resetDataKeyframe`` below sets all of it."""
    sim = scn.sim
    check_plant_rates(scn.plant, sim.physics_rate_hz, scn.source)
    vehicle = scenario_vehicle(scn)
    model = vehicle.model
    if data is None:
        data = mujoco.MjData(model)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "hover")
    if key < 0:
        raise InputError("models/solo_quad.xml: the 'hover' keyframe is missing")
    mujoco.mj_resetDataKeyframe(model, data, key)
    data.qpos[3:7] = paper_euler_to_mj_quat.python(*scn.initial_attitude_rad)
    mujoco.mj_forward(model, data)

    ctl = controller_for(scn, vehicle)
    cparams = _own_code(scn, type(ctl), "parameter_vector", ctl.parameter_vector)
    cstate = _own_code(scn, type(ctl), "initial_state", ctl.initial_state)

    rng = np.random.default_rng(scn.seed)
    n = scn.n_ticks
    t = np.arange(n) * (1.0 / sim.control_rate_hz)
    refs = _reference_rows(scn.reference, n, sim.control_rate_hz)
    dist = scn.disturbance.sample(t, rng)
    pp, ps, noise, wind = plant_vectors(
        scn.plant, vehicle.arm_length_m, vehicle.yaw_coefficient_m, vehicle.mass_kg,
        sim.control_rate_hz, sim.physics_rate_hz, n, rng,
    )  # fmt: skip
    rows = np.full((n, N_COLUMNS), np.nan)
    vp = _vehicle_vector(vehicle, scn, float(data.qpos[2]))
    args = (data.qpos, data.qvel, data.qacc, data.ctrl, data.qfrc_applied, refs, dist, cparams,
            cstate, vp, pp, ps, noise, wind)  # fmt: skip
    return Prepared(scn, vehicle, data, ctl, args, t, rows)


def _divergence(code: int, done: int, run_: Prepared, warnings: list[str]) -> str | None:
    """Why a block that ended after tick ``done`` with status ``code`` ends the run, or None."""
    t = run_.t
    if code == STATUS_MUJOCO:  # MuJoCo may already have reset the state: stop here
        return f"MuJoCo: {warnings[0].strip()} (in the step from t = {t[done - 1]:.4f} s)"
    if code != STATUS_OK:
        return f"{_STATUS_REASON[code]} at t = {t[done - 1]:.4f} s"
    # A reset without a warning would send the clock back; half a step of slack absorbs the
    # rounding that accumulates in data.time over a long run.
    step_s = 1.0 / run_.scn.sim.physics_rate_hz
    clock_s = run_.data.time
    if abs(clock_s - done * run_.scn.sim.decimation * step_s) > 0.5 * step_s:
        return f"MuJoCo reset the clock (t = {clock_s:.4f} s)"
    return None


def run(
    scn: Scenario,
    on_block: Callable[[Trace], None] | None = None,
    block_s: float = BLOCK_S,
) -> RunResult:
    """Run ``scn`` to its end or to the first divergence. Bad input raises ``InputError``.

    ``on_block``, if given, receives each finished block of ``block_s`` simulated seconds (at
    most ``MAX_BLOCK_TICKS`` ticks) as a Trace of its rows (``first_tick`` set), in order, as the
    run goes (live viewing), and the rows of a block cut short (a divergence, a failure, a stop).
    A stop (Ctrl-C, SIGTERM under ``interrupts.handling``) raises ``KeyboardInterrupt`` once the
    ticks before it are handed on: at the end of the block, or at once from a Python
    controller's callback.
    """
    start = time.perf_counter()
    sim = scn.sim
    interrupts.check()
    with interrupts.deferred():
        run_ = prepare(scn)
    rows, n = run_.rows, scn.n_ticks
    status, reason = "ok", None
    block = min(MAX_BLOCK_TICKS, max(1, round(block_s * sim.control_rate_hz)))
    done = sent = 0  # ticks simulated; ticks handed to on_block

    def hand_on() -> None:
        nonlocal sent
        if on_block is not None and done > sent:
            first, sent = sent, done  # never handed on twice, even if on_block raises
            with interrupts.held():  # a second Ctrl-C must not cut a block in two
                on_block(Trace(rows[first:done], sim.control_rate_hz, first_tick=first))

    with MujocoWarnings() as (texts, flag):
        try:
            for j0 in range(0, n, block):
                # A stop waits for the block (and its first call's compilation) to end and be
                # handed on, so a partial log holds every block simulated (interrupts.py); a
                # Python controller's callback takes it at once, ending the block at that tick.
                interrupts.check()
                with interrupts.deferred():
                    j1 = min(n, j0 + block)
                    try:
                        done, code = run_.loop(j0, j1, flag)
                    except ControllerError as exc:  # the tick it failed on is not recorded
                        done, status, reason = exc.tick, "failed", str(exc)
                        break
                    except KeyboardInterrupt:
                        done = run_.ticks_done(j0)
                        raise
                    if (reason := _divergence(code, done, run_, texts)) is not None:
                        status = "diverged"
                        break
                    hand_on()
        except KeyboardInterrupt:
            hand_on()  # the block cut short: the ticks before the stop
            raise
    hand_on()  # the rows of a block cut short by a divergence or a failure

    trace = Trace(rows[:done], sim.control_rate_hz,
                  meta={"controller": run_.controller.name, "plant": scn.plant.preset})  # fmt: skip
    return RunResult(trace, run_.vehicle, status, reason, time.perf_counter() - start)


def warm_up(controllers: list[str]) -> None:
    """Compile the loop of each controller now, with a one-tick run (a forked worker pool then
    inherits the machine code instead of compiling it again in every worker)."""
    from ..scenario import ControllerConfig, SimConfig, resolve_rates

    for name in dict.fromkeys(controllers):
        sim = resolve_rates(SimConfig(), name)
        run(Scenario(name="warm-up", source="warm-up", text="", controller=ControllerConfig(name),
                     sim=sim, duration_s=1.0 / sim.control_rate_hz))  # fmt: skip
