"""PID: ArduCopter's attitude controller as the Solo flies it, with the Solo's own gains.

The gains are read from the PARM records of the real Solo log shipped in ``data/solo-flight/``
(firmware APM:Copter V3.3-dev, the stock Solo tune). The structure follows the firmware the log
was flown with (3drobotics/ardupilot-solo at ae3192b8, ``libraries/AC_AttitudeControl/
AC_AttitudeControl.cpp``), run at the Solo's 400 Hz main loop, per axis:

1. input shaping with feed-forward (``angle_ef_roll_pitch_rate_ef_yaw_smooth``): an attitude
   target moves towards the reference at a rate from the square-root controller (linear with
   gain k_s = 2 + RC_FEEL_RP/10 inside a/k_s², sqrt(2 a (|Δ| - a/(2 k_s²))) outside), changed by
   at most a dt per tick, with a = ATC_ACCEL_*_MAX;
2. angle to body rate (``update_rate_bf_targets``): the earth-frame angle error converted to the
   body frame with Eq. 1 (``frame_conversion_ef_to_bf``), then the square-root controller again,
   ``sqrt_controller(error, STB_*_P, a_s)`` with a_s = ATC_ACCEL_*_MAX / 2 limited to
   [36000, 72000] cdeg/s² on roll and pitch and [18000, 36000] on yaw
   (AC_ATTITUDE_ACCEL_*_CONTROLLER_MIN/MAX; the flag ``limit_angle_to_rate_request`` is on in
   every mode but AutoTune): STB_*_P x error for small errors (the Solo: below 4.0, 5.6 and
   3.7 deg), sqrt(2 a_s (|e| - a_s/(2 P²))) beyond; plus the precession terms p += e_q r,
   q -= e_p r (body-frame angle errors times the gyro's yaw rate), plus the feed-forward rate
   (ATC_RATE_FF_ENAB) converted to the body frame;
3. rate PID on the body-rate error in centidegrees/s (``rate_bf_to_motor_*``, AC_PID): P, I
   clamped to ±RATE_*_IMAX, D on the derivative low-pass filtered at RATE_*_FILT_HZ (first
   order, ``set_input_filter_d``); on yaw the error itself is filtered at RATE_YAW_FILT_HZ
   before P, I and D (``set_input_filter_all``), the Solo's only filter on the yaw input; the
   sum is clamped to ±5000 on roll and pitch (AC_ATTITUDE_RATE_RP_CONTROLLER_OUT_MAX) and ±4500
   on yaw (AC_ATTITUDE_RATE_YAW_CONTROLLER_OUT_MAX).

Loiter's form (``loiter_mode = 1``, ``angle_ef_roll_pitch_rate_ef_yaw``) skips step 1 for roll
and pitch and steers yaw by rate; steps 2 and 3 are the same. ``rate_mode = 1`` is step 3 alone
on targets already formed by steps 1-2 (the logged RATE RDes/PDes/YDes), so no precession is
added to them.

Scaling into torque. On the ``paper`` plant (documented choice, not ArduCopter's code): an output
of 4500 is full differential thrust, ±F_max/2 on each rotor of the axis, so the full-scale torque
is l F_max on roll and pitch (2.04 N m) and 2 c F_max on yaw (0.326 N m), with the model's l, c
and F_max; the roll and pitch clamp at 5000 is 10/9 of it. On the ``solo`` plant the output is
the firmware's own servo unit: the plant's mixer (``plant/motors.py``) turns it into PWM exactly
as AP_MotorsMatrix does.
Simplifications: outside Loiter mode the yaw reference is shaped like roll and pitch (ArduCopter
steers yaw by rate in most modes; ``loiter_mode = 1`` does), the integrator is not frozen at
motor limits (the kernel cannot see them), angle errors are Euler-angle differences converted to
the body frame (ArduCopter 3.3's method).
"""

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import params
from ..errors import InputError
from ..frames import euler_rates_to_body_rates, wrap_angle
from ..jit import njit
from .base import Controller, as_vector

Vec3 = tuple[float, float, float]
CDS_PER_RAD_S = 18000.0 / math.pi  # ArduCopter's rate unit, centidegrees per second
FULL_SCALE = 4500.0  # the output unit: 4500 is torque_full_scale_n_m
RP_OUT_MAX = 5000.0  # AC_ATTITUDE_RATE_RP_CONTROLLER_OUT_MAX
YAW_OUT_MAX = 4500.0  # AC_ATTITUDE_RATE_YAW_CONTROLLER_OUT_MAX
# update_rate_bf_targets' limits on ATC_ACCEL_*_MAX / 2, cdeg/s²: AC_ATTITUDE_ACCEL_RP_CONTROLLER_
# MIN/MAX on roll and pitch, AC_ATTITUDE_ACCEL_Y_CONTROLLER_MIN/MAX on yaw.
ANGLE_ACCEL_LIMITS_CDEG_S2 = ((36000.0, 72000.0), (36000.0, 72000.0), (18000.0, 36000.0))
YAW_OVERSHOOT_RAD = math.radians(10.0)  # AC_ATTITUDE_RATE_STAB_ACRO_OVERSHOOT_ANGLE_MAX, 1000 cd

_AXES = ("RLL", "PIT", "YAW")
_ACCEL = ("ATC_ACCEL_R_MAX", "ATC_ACCEL_P_MAX", "ATC_ACCEL_Y_MAX")
_STB = ("STB_RLL_P", "STB_PIT_P", "STB_YAW_P")


@dataclass(frozen=True)
class PIDGains:
    """ArduCopter's parameters in ArduCopter's units, per axis (roll, pitch, yaw)."""

    stb_p: Vec3  # 1/s, angle P
    accel_max_cdeg_s2: Vec3  # centidegrees/s², ATC_ACCEL_*_MAX
    smoothing_gain: float  # 1/s, 2 + RC_FEEL_RP / 10
    rate_p: Vec3  # output per cdeg/s
    rate_i: Vec3  # output per cdeg
    rate_d: Vec3  # output per cdeg/s²
    rate_imax: Vec3  # output units (4500 = full scale)
    rate_filt_hz: Vec3  # Hz
    feed_forward: float  # ATC_RATE_FF_ENAB, 1 or 0
    # 1: Loiter's form, angle_ef_roll_pitch_rate_ef_yaw: roll and pitch targets taken as they
    # come (no shaping, no feed-forward); yaw to the reference angle (error within ±10 deg)
    # with the reference's yaw *rate* (the pilot's stick, slewed by ATC_ACCEL_Y_MAX) as its
    # feed-forward. 0: the shaped form above.
    loiter_mode: float = 0.0
    # 1: the rate loop alone, as ACRO flies it and as a rate-loop replay of a log drives it: the
    # reference's rate columns are the body-rate targets (rad/s, FRD; references.BodyRateReference),
    # no angle loop. 0: the angle loop above sets them.
    rate_mode: float = 0.0
    torque_full_scale_n_m: Vec3 = (
        params.ARM_LENGTH_M * params.ROTOR_MAX_THRUST_N,
        params.ARM_LENGTH_M * params.ROTOR_MAX_THRUST_N,
        2.0 * params.YAW_COEFFICIENT_M * params.ROTOR_MAX_THRUST_N,
    )

    @classmethod
    def from_params(cls, p: dict[str, float], where: str = "flight log") -> "PIDGains":
        """The gains from ArduCopter PARM values (names as logged by the Solo's firmware)."""

        def get(name: str) -> float:
            try:
                return float(p[name])
            except KeyError:
                raise InputError(
                    f"{where}: PARM {name}: missing (needed by the pid controller)"
                ) from None

        def axes(fmt: str) -> Vec3:
            return tuple(get(fmt.format(a)) for a in _AXES)  # type: ignore[return-value]

        return cls(
            stb_p=tuple(get(n) for n in _STB),  # type: ignore[arg-type]
            accel_max_cdeg_s2=tuple(get(n) for n in _ACCEL),  # type: ignore[arg-type]
            smoothing_gain=2.0 + get("RC_FEEL_RP") / 10.0,
            rate_p=axes("RATE_{}_P"),
            rate_i=axes("RATE_{}_I"),
            rate_d=axes("RATE_{}_D"),
            rate_imax=axes("RATE_{}_IMAX"),
            rate_filt_hz=axes("RATE_{}_FILT_HZ"),
            feed_forward=get("ATC_RATE_FF_ENAB"),
        )

    def problems(self) -> list[tuple[str, str]]:
        out = []
        for name in ("stb_p", "accel_max_cdeg_s2", "rate_filt_hz", "torque_full_scale_n_m"):
            if min(getattr(self, name)) <= 0.0:
                out.append((name, f"must be > 0 on every axis, got {getattr(self, name)}"))
        for name in ("rate_p", "rate_i", "rate_d", "rate_imax"):
            if min(getattr(self, name)) < 0.0:
                out.append((name, f"must be >= 0 on every axis, got {getattr(self, name)}"))
        for name in ("loiter_mode", "rate_mode"):
            if getattr(self, name) not in (0.0, 1.0):
                out.append((name, f"must be 0 or 1, got {getattr(self, name):g}"))
        if self.smoothing_gain <= 0.0:
            out.append(("smoothing_gain", f"must be > 0, got {self.smoothing_gain}"))
        return out


def angle_accel_limits(accel_max_cdeg_s2: Vec3) -> Vec3:
    """The square-root angle controller's acceleration per axis (cdeg/s²), as
    ``update_rate_bf_targets`` forms it from ATC_ACCEL_*_MAX."""
    pairs = zip(accel_max_cdeg_s2, ANGLE_ACCEL_LIMITS_CDEG_S2, strict=True)
    return tuple(min(hi, max(lo, a / 2.0)) for a, (lo, hi) in pairs)  # type: ignore[return-value]


@njit(cache=True)
def sqrt_controller(to_target: float, k: float, accel: float) -> float:
    """``AC_AttitudeControl::sqrt_controller``: k x error within accel/k² of the target, the rate
    that stops at the target under constant deceleration ``accel`` beyond (units of ``to_target``
    times 1/s, ``accel`` in the same units per s²)."""
    linear = accel / (k * k)
    if to_target > linear:
        return math.sqrt(2.0 * accel * (to_target - 0.5 * linear))
    if to_target < -linear:
        return -math.sqrt(2.0 * accel * (-to_target - 0.5 * linear))
    return k * to_target


@njit(cache=True)
def pid_kernel(x, ref, prm, st, out):
    dt = prm[0]
    if st[15] == 0.0:
        for i in range(3):
            st[i] = x[i]  # ArduCopter's init_targets: start from the current attitude
    if prm[28] != 0.0:
        _rate_loop(x, ref[3], ref[4], ref[5], prm, st, out)
        return
    k = prm[7]
    loiter = prm[27] != 0.0
    err_ef = st[16:19]  # state, not a new array: the kernel allocates nothing per tick
    for i in range(3):
        accel = prm[4 + i]
        if loiter and i < 2:
            st[i], st[3 + i] = ref[i], 0.0
            err_ef[i] = ref[i] - x[i]
            continue
        if loiter:
            # angle_ef_roll_pitch_rate_ef_yaw: the yaw target is the reference (in a replay, the
            # logged DesYaw, which is the firmware's own integrated target), its error bounded
            # as update_ef_yaw_angle_and_error bounds it; the stick's rate, slewed by
            # ATC_ACCEL_Y_MAX, is the feed-forward.
            st[5] = min(st[5] + accel * dt, max(st[5] - accel * dt, ref[5]))
            st[2] = ref[2]
            err_ef[2] = min(YAW_OVERSHOOT_RAD, max(-YAW_OVERSHOOT_RAD, wrap_angle(ref[2] - x[2])))
            continue
        to_target = ref[i] - st[i]
        if i == 2:
            to_target = wrap_angle(to_target)
        rate = sqrt_controller(to_target, k, accel)
        st[3 + i] = min(st[3 + i] + accel * dt, max(st[3 + i] - accel * dt, rate))
        st[i] += st[3 + i] * dt
        e = st[i] - x[i]
        if i == 2:
            st[i] = wrap_angle(st[i])
            e = wrap_angle(e)
        err_ef[i] = e
    phi, theta = x[0], x[1]
    eb = euler_rates_to_body_rates(phi, theta, err_ef[0], err_ef[1], err_ef[2])
    fb = euler_rates_to_body_rates(phi, theta, st[3], st[4], st[5])
    # update_rate_bf_targets: the square-root angle controller, then the precession of the
    # desired attitude about the body's yaw axis (angle error x gyro yaw rate, rad x rad/s).
    p = sqrt_controller(eb[0], prm[1], prm[29]) + eb[1] * x[5]
    q = sqrt_controller(eb[1], prm[2], prm[30]) - eb[0] * x[5]
    r = sqrt_controller(eb[2], prm[3], prm[31])
    _rate_loop(x, p + prm[26] * fb[0], q + prm[26] * fb[1], r + prm[26] * fb[2], prm, st, out)


@njit(cache=True)
def _rate_loop(x, p_target, q_target, r_target, prm, st, out):
    """ArduCopter's rate_bf_to_motor_*: body-rate targets (rad/s) to the three outputs."""
    dt = prm[0]
    for i in range(3):
        target = p_target if i == 0 else q_target if i == 1 else r_target
        err = (target - x[3 + i]) * CDS_PER_RAD_S
        a = dt / (dt + 1.0 / (2.0 * math.pi * prm[20 + i]))
        if i < 2:
            # set_input_filter_d: the error as it is, its derivative low-passed.
            deriv = (err - st[12 + i]) / dt if st[15] != 0.0 else 0.0
            st[6 + i] += a * (deriv - st[6 + i])
            st[12 + i] = err
        else:
            # set_input_filter_all: the yaw error itself low-passed, D its filtered change.
            if st[15] == 0.0:
                st[12 + i] = err  # _reset_filter: the filter starts at the first error
            change = a * (err - st[12 + i])
            st[12 + i] += change
            st[6 + i] = change / dt
            err = st[12 + i]
        imax = prm[17 + i]
        st[9 + i] = min(imax, max(-imax, st[9 + i] + prm[11 + i] * err * dt))
        total = prm[8 + i] * err + st[9 + i] + prm[14 + i] * st[6 + i]
        limit = RP_OUT_MAX if i < 2 else YAW_OUT_MAX
        out[i] = min(limit, max(-limit, total)) / FULL_SCALE * prm[23 + i]
        out[3 + i] = np.nan
        out[6 + i] = np.nan
    st[15] = 1.0


class PID(Controller):
    """ArduCopter's attitude controller with the stock Solo tune from the real flight log."""

    name = "pid"
    Gains = PIDGains
    kernel = pid_kernel
    native_rate_hz = 400  # ArduCopter's main loop on the Solo's Pixhawk 2

    @classmethod
    def default_gains(cls) -> Any:
        from ..validation.flightlog import default_log_path, read_params

        path = default_log_path()
        return PIDGains.from_params(read_params(path), str(path))

    @classmethod
    def on_servo_scale(cls, gains: Any, rp_n_m: float, yaw_n_m: float) -> Any:
        # The output is ArduCopter's servo_out: ±4500 is 4500 of the mixer's units.
        return dataclasses.replace(
            gains, torque_full_scale_n_m=(FULL_SCALE * rp_n_m, FULL_SCALE * rp_n_m,
                                          FULL_SCALE * yaw_n_m)
        )  # fmt: skip

    def parameter_vector(self) -> np.ndarray:
        g = self.gains
        deg = math.pi / 18000.0
        return as_vector(
            self.control_period_s,
            g.stb_p,
            tuple(a * deg for a in g.accel_max_cdeg_s2),
            g.smoothing_gain,
            g.rate_p,
            g.rate_i,
            g.rate_d,
            g.rate_imax,
            g.rate_filt_hz,
            g.torque_full_scale_n_m,
            g.feed_forward,
            g.loiter_mode,
            g.rate_mode,
            tuple(a * deg for a in angle_accel_limits(g.accel_max_cdeg_s2)),
        )

    def initial_state(self) -> np.ndarray:
        # attitude target (3), feed-forward rate (3), filtered D (3), integrator (3),
        # previous rate error (3; on yaw the filtered error), started flag, this tick's
        # earth-frame angle error (3)
        return np.zeros(19)
