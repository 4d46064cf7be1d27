"""The Solo's motors: the firmware's X mixer and thrust curve to PWM, PWM to thrust, the lag.

From the firmware the log was flown with (3drobotics/ardupilot-solo, ArduCopter 3.3):

* ``AP_MotorsQuad``, FRAME = 1 (X): motor 1 front-right CCW, 2 rear-left CCW, 3 front-left CW,
  4 rear-right CW; roll factor cos(angle + 90°), pitch factor cos(angle), yaw factor +1 for CCW.
* ``AP_MotorsMatrix::output_armed_stabilizing``: roll and pitch (``servo_out`` ±4500, PWM
  ``servo_out · 0.1``) first, scaled by the battery compensation 1 / lift_max; yaw gets what is
  left, at least ``MOT_YAW_HEADROOM``; the throttle moves to make room; if roll, pitch and yaw
  still do not fit they are scaled down together. Then ``apply_thrust_curve_and_volt_scaling``.
  Not modelled: the throttle-mix slew (the best throttle is the requested one, so the
  throttle adjustment is zero), the Solo's per-motor
  upward slew limit and motor recovery, which the firmware at the log's commit may not have had.
* Thrust model, the inverse of the thrust curve: x = (pwm - pwm_min) / ((pwm_max - pwm_min)
  s_max) · V / V_max and T = F_ref ((1 - e) x + e x²), so the firmware's linearisation is exact
  when the plant's exponent is the firmware's (the fit in ``calibration/thrust.py`` assumes so).

Torques are in the paper's FRD body axes: τ_roll = a (T2 + T3 - T1 - T4), τ_pitch = a (T1 + T3 -
T2 - T4), τ_yaw = c (T1 + T2 - T3 - T4), a = l / √2.
"""

import math

from ..jit import njit

SQRT_HALF = math.sqrt(0.5)
# Per motor (1..4): roll, pitch, yaw factors of AP_MotorsQuad's X frame.
ROLL_FACTOR = (-SQRT_HALF, SQRT_HALF, SQRT_HALF, -SQRT_HALF)
PITCH_FACTOR = (SQRT_HALF, -SQRT_HALF, SQRT_HALF, -SQRT_HALF)
YAW_FACTOR = (1.0, 1.0, -1.0, -1.0)
RP_SERVO_MAX = 5000.0  # AC_ATTITUDE_RATE_RP_CONTROLLER_OUT_MAX
YAW_SERVO_MAX = 4500.0
SERVO_TO_PWM = 0.1  # RC_CHANNEL_TYPE_ANGLE_RAW: pwm_out = servo_out * 0.1


@njit(cache=True)
def lift_max(v_ratio: float, expo: float) -> float:
    """The firmware's thrust at full output relative to full battery, V/V_max = ``v_ratio``."""
    return v_ratio * (1.0 - expo) + expo * v_ratio * v_ratio


@njit(cache=True)
def thrust_from_pwm(pwm, v_batt, pwm_min, pwm_max, expo, s_max, v_max, ref_thrust_n) -> float:
    """Thrust of one rotor (N) at ``pwm`` (µs) and battery voltage ``v_batt`` (V)."""
    s = (pwm - pwm_min) / ((pwm_max - pwm_min) * s_max)
    s = min(max(s, 0.0), 1.0 / s_max)
    x = s * v_batt / v_max
    return ref_thrust_n * ((1.0 - expo) * x + expo * x * x)


@njit(cache=True)
def _curve(pwm, pwm_min, pwm_max, expo, s_max, lift, v_ratio) -> float:
    """``apply_thrust_curve_and_volt_scaling``: linear-thrust PWM to the PWM that gives it."""
    ratio = (pwm - pwm_min) / (pwm_max - pwm_min)
    if expo > 0.0:
        root = (1.0 - expo) * (1.0 - expo) + 4.0 * expo * lift * ratio
        ratio = ((expo - 1.0) + math.sqrt(max(root, 0.0))) / (2.0 * expo * v_ratio)
    ratio *= s_max
    out = ratio * (pwm_max - pwm_min) + pwm_min
    return min(max(out, pwm_min), (pwm_max - pwm_min) * s_max + pwm_min)


@njit(cache=True)
def torque_per_servo(l_m, c_m, pwm_min, pwm_max, ref_thrust_n) -> tuple[float, float]:
    """N m per unit of ``servo_out`` on roll/pitch and on yaw (exact: the curve is linearised
    and the battery compensated by the firmware, so these hold at any throttle and voltage)."""
    per_pwm = ref_thrust_n / (pwm_max - pwm_min)  # N per µs of linear-thrust PWM, at lift_max 1
    rp = 4.0 * (l_m * SQRT_HALF) * SERVO_TO_PWM * SQRT_HALF * per_pwm
    yaw = 4.0 * c_m * SERVO_TO_PWM * per_pwm
    return rp, yaw


@njit(cache=True)
def firmware_mix(tau_r, tau_p, tau_y, thrust_n, v_ratio, l_m, c_m, pwm_min, pwm_max, expo,
                 s_max, ref_thrust_n, yaw_headroom, pwm_out) -> float:  # fmt: skip
    """Torques (N m, FRD) and total thrust (N) to four PWMs (µs) as the firmware forms them.

    ``v_ratio`` is the firmware's filtered battery voltage over V_max. Returns 1.0 when any limit
    acted (servo clamp, yaw limited, roll/pitch/yaw scaled, throttle clipped), else 0.0.
    """
    k_rp, k_yaw = torque_per_servo(l_m, c_m, pwm_min, pwm_max, ref_thrust_n)
    limited = 0.0
    u_r, u_p, u_y = tau_r / k_rp, tau_p / k_rp, tau_y / k_yaw
    if abs(u_r) > RP_SERVO_MAX or abs(u_p) > RP_SERVO_MAX or abs(u_y) > YAW_SERVO_MAX:
        limited = 1.0
    u_r = min(max(u_r, -RP_SERVO_MAX), RP_SERVO_MAX)
    u_p = min(max(u_p, -RP_SERVO_MAX), RP_SERVO_MAX)
    u_y = min(max(u_y, -YAW_SERVO_MAX), YAW_SERVO_MAX)
    lift = lift_max(v_ratio, expo)
    gain = 1.0 / lift
    span = pwm_max - pwm_min
    t = thrust_n / (4.0 * ref_thrust_n * lift)
    if t < 0.0 or t > 1.0:
        limited = 1.0
    thr = pwm_min + min(max(t, 0.0), 1.0) * span

    rpy0 = (u_r * ROLL_FACTOR[0] + u_p * PITCH_FACTOR[0]) * SERVO_TO_PWM * gain
    rpy1 = (u_r * ROLL_FACTOR[1] + u_p * PITCH_FACTOR[1]) * SERVO_TO_PWM * gain
    rpy2 = (u_r * ROLL_FACTOR[2] + u_p * PITCH_FACTOR[2]) * SERVO_TO_PWM * gain
    rpy3 = (u_r * ROLL_FACTOR[3] + u_p * PITCH_FACTOR[3]) * SERVO_TO_PWM * gain
    low = min(min(rpy0, rpy1), min(rpy2, rpy3))
    high = max(max(rpy0, rpy1), max(rpy2, rpy3))
    yaw_allowed = min(pwm_max - thr, thr - pwm_min) - 0.5 * (high - low)
    yaw_allowed = max(yaw_allowed, yaw_headroom)
    yaw = u_y * SERVO_TO_PWM * gain
    if abs(yaw) > yaw_allowed:
        yaw = math.copysign(yaw_allowed, yaw)
        limited = 1.0
    rpy0 += yaw * YAW_FACTOR[0]
    rpy1 += yaw * YAW_FACTOR[1]
    rpy2 += yaw * YAW_FACTOR[2]
    rpy3 += yaw * YAW_FACTOR[3]
    low = min(min(rpy0, rpy1), min(rpy2, rpy3))
    high = max(max(rpy0, rpy1), max(rpy2, rpy3))
    # The firmware's best throttle is the pilot's here (no throttle-mix slew), so its throttle
    # adjustment is zero and what does not fit is scaled down together.
    scale = 1.0
    if thr + low < pwm_min and low < 0.0:
        scale = (pwm_min - thr) / low
    elif thr + high > pwm_max and high > 0.0:
        scale = (pwm_max - thr) / high
    if scale != 1.0:
        limited = 1.0
    base = thr
    pwm_out[0] = _curve(base + scale * rpy0, pwm_min, pwm_max, expo, s_max, lift, v_ratio)
    pwm_out[1] = _curve(base + scale * rpy1, pwm_min, pwm_max, expo, s_max, lift, v_ratio)
    pwm_out[2] = _curve(base + scale * rpy2, pwm_min, pwm_max, expo, s_max, lift, v_ratio)
    pwm_out[3] = _curve(base + scale * rpy3, pwm_min, pwm_max, expo, s_max, lift, v_ratio)
    return limited


@njit(cache=True)
def wrench_from_x_thrusts(t1, t2, t3, t4, l_m, c_m) -> tuple[float, float, float, float]:
    """(τ_roll, τ_pitch, τ_yaw) in N m (FRD) and the total thrust (N) of the X frame's four
    rotor thrusts, in ArduCopter's motor order."""
    a = l_m * SQRT_HALF
    return (
        a * (t2 + t3 - t1 - t4),
        a * (t1 + t3 - t2 - t4),
        c_m * (t1 + t2 - t3 - t4),
        t1 + t2 + t3 + t4,
    )


@njit(cache=True)
def lag_step(thrust_n: float, target_n: float, alpha: float) -> float:
    """First-order lag, exact over one step: ``alpha`` = 1 - exp(-dt / τ) (1 for no lag)."""
    return thrust_n + alpha * (target_n - thrust_n)
