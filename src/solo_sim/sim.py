"""The closed loop: MuJoCo physics, the paper's-frame state, a controller, the mixer, the Trace.

The loop is compiled (numba) and calls MuJoCo's C ``mj_step`` itself, returning to Python only
between blocks of ticks. Per control tick, ``tick`` reads the MuJoCo state, converts it to the
paper's frames, runs the controller's kernel, computes the thrust, mixes to rotor thrusts (clamped
in ``rotor`` mode), writes the actuator controls and the disturbance torque, and records the row;
then the physics steps ``decimation`` times with the controls held (zero-order hold).

Thrust (the paper's assumption, Section II): u_z = m g / (cos φ cos θ), with m the simulated
vehicle's actual mass (payload included), so altitude is held while the attitude law works from
Table 1's inertia alone. An optional PD altitude hold adds m (k_p Δz - k_d ż) before the division.
"""

import ctypes
import dataclasses
import math
import threading
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numba import njit

from . import interrupts, params
from .controllers import Controller, ControllerError, controller_class
from .errors import InputError
from .frames import (
    body_rates_to_euler_rates,
    mj_quat_to_paper_euler,
    mj_to_paper_vec,
    paper_euler_to_mj_quat,
)
from .mixer import clamp, thrusts_from_wrench
from .plant.config import check_plant_rates
from .plant.motors import thrust_from_pwm, torque_per_servo
from .plant.pipeline import (
    P_ACTUATE,
    P_BATTERY,
    P_EXPO,
    P_FIRMWARE,
    P_FREF,
    P_PWM_MAX,
    P_PWM_MIN,
    P_SMAX,
    P_VMAX,
    S_THRUST,
    S_V,
    actuate,
    allocate_firmware,
    plant_vectors,
    sense_estimate,
)
from .scenario import Scenario
from .trace import (
    I_BATT,
    I_CMD,
    I_DIST,
    I_EST,
    I_IMU,
    I_OUT,
    I_POS,
    I_PWM,
    I_QUAT,
    I_REF,
    I_ROTOR,
    I_SAT,
    I_T,
    I_THRUST,
    I_WIND,
    I_X,
    N_COLUMNS,
    Trace,
)  # fmt: skip
from .vehicle import Vehicle, build_vehicle

# Layout of the vehicle parameter vector handed to the compiled tick.
_VP_L, _VP_C, _VP_FMAX, _VP_LIMITED, _VP_MASS, _VP_G, _VP_ALT, _VP_KP, _VP_KD, _VP_ZREF = range(10)

STATUS_OK, STATUS_NONFINITE, STATUS_ENVELOPE, STATUS_MUJOCO = 0, 1, 2, 3
_STATUS_REASON = {
    STATUS_NONFINITE: "a state, control or rotor thrust became NaN or infinite",
    STATUS_ENVELOPE: "roll or pitch left the paper's envelope A.4 (|angle| > 90 deg)",
}
BLOCK_S = 0.25  # the clock is checked, and on_block called, per 0.25 s of simulation


@dataclass
class RunResult:
    trace: Trace
    vehicle: Vehicle
    status: str  # "ok", "diverged" or "failed" (the controller's output was not one)
    reason: str | None
    wall_s: float


_LOOPS: dict[object, object] = {}


def _make_tick(kernel):
    @njit
    def tick(qpos, qvel, qacc, ref, dist, cparams, cstate, vp, pp, ps, noise, wind, ctrl, qfrc,
             row, t):  # fmt: skip
        row[I_T] = t
        for k in range(3):
            row[I_POS + k] = qpos[k]
        for k in range(4):
            row[I_QUAT + k] = qpos[3 + k]
        phi, theta, psi = mj_quat_to_paper_euler(qpos[3], qpos[4], qpos[5], qpos[6])
        p, q, r = mj_to_paper_vec(qvel[3], qvel[4], qvel[5])
        dphi, dtheta, dpsi = body_rates_to_euler_rates(phi, theta, p, q, r)
        x = row[I_X : I_X + 9]
        x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8] = (
            phi, theta, psi, p, q, r, dphi, dtheta, dpsi,
        )  # fmt: skip
        for k in range(9):
            row[I_REF + k] = ref[k]
        # Sense and estimate: what the controller sees (the truth on the paper plant).
        xc = row[I_EST : I_EST + 9]
        sense_estimate(qpos, qacc, pp, ps, noise, x, xc, row[I_IMU : I_IMU + 6])
        # out[9] is the thrust column: NaN unless the controller allocates itself.
        kernel(xc, row[I_REF : I_REF + 9], cparams, cstate, row[I_OUT : I_THRUST + 1])
        thrust = row[I_THRUST]
        if not math.isfinite(thrust):
            accel = vp[_VP_G]
            if vp[_VP_ALT] != 0.0:
                accel += vp[_VP_KP] * (vp[_VP_ZREF] - qpos[2]) - vp[_VP_KD] * qvel[2]
            tilt = max(math.cos(xc[0]) * math.cos(xc[1]), params.MIN_TILT_COSINE)
            thrust = vp[_VP_MASS] * accel / tilt
            row[I_THRUST] = thrust
        for k in range(3):
            row[I_DIST + k] = dist[k]
            row[I_WIND + k] = wind[k]
        if pp[P_FIRMWARE] != 0.0:
            pwm = row[I_PWM : I_PWM + 4]
            row[I_SAT] = allocate_firmware(row[I_OUT], row[I_OUT + 1], row[I_OUT + 2], thrust,
                                           pp, ps, pwm)  # fmt: skip
            for k in range(4):
                row[I_CMD + k] = thrust_from_pwm(
                    pwm[k],
                    ps[S_V],
                    pp[P_PWM_MIN],
                    pp[P_PWM_MAX],
                    pp[P_EXPO],
                    pp[P_SMAX],
                    pp[P_VMAX],
                    pp[P_FREF],
                )
                row[I_ROTOR + k] = ps[S_THRUST + k]
            row[I_BATT] = ps[S_V] if pp[P_BATTERY] != 0.0 else np.nan
        else:
            f = thrusts_from_wrench(
                row[I_OUT], row[I_OUT + 1], row[I_OUT + 2], thrust, vp[_VP_L], vp[_VP_C]
            )
            saturated = 0.0
            for k in range(4):
                row[I_CMD + k] = f[k]
                fk = f[k]
                if vp[_VP_LIMITED] != 0.0:
                    fk = clamp(fk, 0.0, vp[_VP_FMAX])
                    if fk != f[k]:
                        saturated = 1.0
                row[I_ROTOR + k] = fk
                ctrl[k] = fk
            row[I_SAT] = saturated
            # The disturbance is a body torque: the free joint's rotational generalized forces
            # are in the body frame (FLU), so FRD -> FLU is the only conversion.
            qfrc[3], qfrc[4], qfrc[5] = mj_to_paper_vec(dist[0], dist[1], dist[2])

        for k in range(I_EST):
            # σ and α are NaN by contract for controllers that have none. The plant's columns
            # after I_EST feed the columns checked here (or are NaN by contract, PWM and
            # battery on plants without them).
            if not math.isfinite(row[k]) and not I_OUT + 3 <= k < I_OUT + 9:
                return STATUS_NONFINITE
        if abs(phi) > params.ROLL_PITCH_LIMIT_RAD or abs(theta) > params.ROLL_PITCH_LIMIT_RAD:
            return STATUS_ENVELOPE
        return STATUS_OK

    return tick


def _libmujoco_step():
    """MuJoCo's C ``mj_step``, callable from compiled code, so the loop never returns to Python
    between ticks (a Python-level mj_step call costs about as much as the physics itself)."""
    here = Path(mujoco.__file__).parent
    libs = (
        sorted(here.glob("libmujoco.so*"))
        + sorted(here.glob("libmujoco*.dylib"))
        + sorted(here.glob("mujoco.dll"))
    )
    if not libs:
        raise RuntimeError(f"MuJoCo's shared library was not found in {here}")
    step = ctypes.CDLL(str(libs[0])).mj_step
    step.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    step.restype = None
    return step


_mj_step = _libmujoco_step()


def _make_loop(kernel):
    tick = _make_tick(kernel)

    @njit(nogil=True)
    def loop(mp, dp, qpos, qvel, qacc, ctrl, qfrc, refs, dist, cp, cs, vp, pp, ps, noise, wind,
             rows, t, j0, j1, decim, flag):  # fmt: skip
        """Ticks j0..j1-1; returns (ticks done, status). ``flag[0]`` is set by the warning
        handler during mj_step, so a MuJoCo warning stops the loop at the step it happened.
        ``noise`` and ``wind`` have one row per tick, or a single row when the stage is off."""
        for j in range(j0, j1):
            nj = noise[min(j, noise.shape[0] - 1)]
            wj = wind[min(j, wind.shape[0] - 1)]
            code = tick(qpos, qvel, qacc, refs[j], dist[j], cp, cs, vp, pp, ps, nj, wj, ctrl,
                        qfrc, rows[j], t[j])  # fmt: skip
            if code != STATUS_OK:
                return j + 1, code
            for _ in range(decim):
                if pp[P_ACTUATE] != 0.0:
                    actuate(qpos, qvel, pp, ps, wj, dist[j], ctrl, qfrc)
                _mj_step(mp, dp)
            if flag[0] != 0.0:
                return j + 1, STATUS_MUJOCO
        return j1, STATUS_OK

    return loop


def _loop_for(kernel):
    """The compiled loop around ``kernel`` (one per kernel: every Python callback shares one)."""
    if kernel not in _LOOPS:
        _LOOPS[kernel] = _make_loop(kernel)
    return _LOOPS[kernel]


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


@contextmanager
def _captured_mujoco_warnings():
    """MuJoCo's warnings as a list and a flag for compiled code, instead of its default handler.

    The default prints them and appends them to MUJOCO_LOG.TXT in the working directory; a run
    reports them itself, with the time, in its status.
    """
    texts: list[str] = []
    flag = np.zeros(1)

    def handler(text: str) -> None:
        texts.append(text)
        # A batch thread names its own vehicle's flag; MuJoCo calls back on the stepping thread.
        getattr(WARNING_FLAG, "flag", flag)[0] = 1.0

    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(handler)
    try:
        yield texts, flag
    finally:
        mujoco.set_mju_user_warning(previous)


def scenario_vehicle(scn: Scenario) -> Vehicle:
    """The scenario's vehicle, compiled (and cached) for its physics rate and plant frame, with
    the plant's moments of inertia in place of Table 1's where it has its own."""
    cfg = scn.vehicle
    if scn.plant.inertia_kg_m2 is not None:
        own = np.diag(scn.plant.inertia_kg_m2) - np.diag(params.INERTIA_KG_M2)
        delta = np.asarray(cfg.inertia_delta_kg_m2) + own
        cfg = dataclasses.replace(cfg, inertia_delta_kg_m2=tuple(map(tuple, delta.tolist())))
    v = build_vehicle(cfg, scn.sim.actuation, 1.0 / scn.sim.physics_rate_hz, scn.source,
                      scn.plant.frame)  # fmt: skip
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
        k_rp, k_yaw = torque_per_servo(vehicle.arm_length_m, vehicle.yaw_coefficient_m,
                                       m.pwm_min_us, m.pwm_max_us, m.ref_thrust_n)  # fmt: skip
        gains = cls.on_servo_scale(gains, k_rp, k_yaw)
    ctl = cls(1.0 / scn.sim.control_rate_hz, gains=gains)
    ctl.bind_plant(vehicle.arm_length_m, vehicle.yaw_coefficient_m, scn.plant.frame)
    ctl.reset(scn.seed)
    return ctl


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

    def loop(self, j0: int, j1: int, flag: np.ndarray) -> tuple[int, int]:
        d = self.data
        return _loop_for(type(self.controller).kernel)(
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
    data.qpos[3:7] = paper_euler_to_mj_quat(*scn.initial_attitude_rad)
    mujoco.mj_forward(model, data)

    ctl = controller_for(scn, vehicle)
    cparams, cstate = ctl.parameter_vector(), ctl.initial_state()

    rng = np.random.default_rng(scn.seed)
    n = scn.n_ticks
    t = np.arange(n) * (1.0 / sim.control_rate_hz)
    refs = scn.reference.sample(t)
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


def run(
    scn: Scenario,
    on_block: Callable[[Trace], None] | None = None,
    block_s: float = BLOCK_S,
) -> RunResult:
    """Run ``scn`` to its end or to the first divergence. Bad input raises ``InputError``.

    ``on_block``, if given, receives each finished block of ``block_s`` simulated seconds as a
    Trace of its rows (``first_tick`` set), in order, as the run goes (live viewing).
    """
    start = time.perf_counter()
    sim = scn.sim
    interrupts.check()
    with interrupts.deferred():
        run_ = prepare(scn)
    data, rows, t, n = run_.data, run_.rows, run_.t, scn.n_ticks
    decim = sim.decimation
    status, reason, done = "ok", None, n
    block = max(1, round(block_s * sim.control_rate_hz))
    sent = 0
    with _captured_mujoco_warnings() as (texts, flag):
        for j0 in range(0, n, block):
            # A stop waits for the block (and its first call's compilation) to end and be handed
            # on, so a partial log holds every block simulated (interrupts.py).
            interrupts.check()
            with interrupts.deferred():
                j1 = min(n, j0 + block)
                try:
                    done, code = run_.loop(j0, j1, flag)
                except ControllerError as exc:  # the tick it failed on is not recorded
                    done, status, reason = exc.tick, "failed", str(exc)
                    break
                if code == STATUS_MUJOCO:  # MuJoCo may already have reset the state: stop here
                    status = "diverged"
                    reason = (
                        f"MuJoCo: {texts[0].strip()} (in the step from t = {t[done - 1]:.4f} s)"
                    )
                    break
                if code != STATUS_OK:
                    status = "diverged"
                    reason = f"{_STATUS_REASON[code]} at t = {t[done - 1]:.4f} s"
                    break
                # A reset without a warning would send the clock back; half a step of slack
                # absorbs the rounding that accumulates in data.time over a long run.
                if abs(data.time - done * decim / sim.physics_rate_hz) > 0.5 / sim.physics_rate_hz:
                    status, reason = "diverged", f"MuJoCo reset the clock (t = {data.time:.4f} s)"
                    break
                if on_block is not None:
                    on_block(Trace(rows[j0:done], sim.control_rate_hz, first_tick=j0))
                    sent = done
    if on_block is not None and done > sent:  # the rows of a block cut short by a divergence
        on_block(Trace(rows[sent:done], sim.control_rate_hz, first_tick=sent))

    trace = Trace(rows[:done], sim.control_rate_hz,
                  meta={"controller": run_.controller.name, "plant": scn.plant.preset})  # fmt: skip
    return RunResult(trace, run_.vehicle, status, reason, time.perf_counter() - start)


def warm_up(controllers: list[str]) -> None:
    """Compile the loop of each controller now, with a one-tick run (a forked worker pool then
    inherits the machine code instead of compiling it again in every worker)."""
    from .scenario import ControllerConfig, SimConfig, resolve_rates

    for name in dict.fromkeys(controllers):
        sim = resolve_rates(SimConfig(), name)
        run(Scenario(name="warm-up", source="warm-up", text="", controller=ControllerConfig(name),
                     sim=sim, duration_s=1.0 / sim.control_rate_hz))  # fmt: skip
