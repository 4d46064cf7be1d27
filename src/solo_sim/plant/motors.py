"""The motors: the firmware's X or + mixer and thrust curve to PWM, PWM to thrust, the lag.

From the firmware the log was flown with (3drobotics/ardupilot-solo, ArduCopter 3.3):

* ``AP_MotorsQuad``, FRAME = 1 (X): motor 1 front-right CCW, 2 rear-left CCW, 3 front-left CW,
  4 rear-right CW; roll factor cos(angle + 90°), pitch factor cos(angle), yaw factor +1 for CCW.
* ``AP_MotorsMatrix::output_armed_stabilizing``: roll and pitch (``servo_out`` ±4500, PWM
  ``servo_out · 0.1``) first, scaled by the battery compensation 1 / lift_max; yaw gets what is
  left, at least ``MOT_YAW_HEADROOM``; the throttle moves to make room; if roll, pitch and yaw
  still do not fit they are scaled down together. Then ``apply_thrust_curve_and_volt_scaling``,
  then the Solo's per-motor slew limit (end of ``output_armed_stabilizing``): above 1330 µs a
  motor's PWM may rise by at most 6 µs per 400 Hz update (2400 µs/s) over a tracker that follows
  it by at most as much either way, so rises are slewed and falls are not. No PARM sets it. The
  battery compensation uses the firmware's own resting-voltage estimate (``resting_voltage.py``).
  Not modelled: the throttle-mix slew (the best throttle is the requested one, so the
  throttle adjustment is zero). Motor recovery (``do_motor_recovery``, ``get_motor_recovery_pct``)
  is in the code but never started at the log's commit: its only caller,
  ``update_motor_fail_detector`` (ArduCopter/recovery.pde), is commented out in
  ``ArduCopter.pde``, so the recovery clamp is always the full range and is not modelled.
* Thrust model, the inverse of the thrust curve: x = (pwm - pwm_min) / ((pwm_max - pwm_min)
  s_max) · V / V_max and T = F_ref ((1 - e) x + e x²), so the firmware's linearisation is exact
  when the plant's exponent is the firmware's (the fit in ``calibration/thrust.py`` assumes so).

Per-axis lag and effectiveness (identified by ``calibration/rate_response.py``): the X frame's
collective, roll, pitch and yaw thrust patterns (±1 per motor) are orthogonal, so the commanded
thrusts are split into these four modes, each mode's target scaled by its factor (roll, pitch and
yaw: the identified ``thrust_slope_*``; collective: 1) and lagged with its own τ (yaw: the
collective's), and the four motors recomposed: exact, four scalar lags. With every mode alike
it is the per-motor lag, which runs instead (bit for bit what it was).

* ``AP_MotorsQuad``, FRAME = 0 (+; 4.x: FRAME_TYPE 0, ``AP_MotorsMatrix::setup_quad_matrix``,
  PLUS, the same four motors): motor 1 right CCW (90°), 2 left CCW (-90°), 3 front CW (0°), 4 back
  CW (180°), with the same factors: roll cos(angle + 90°) = (-1, 1, 0, 0), pitch cos(angle) =
  (0, 0, 1, -1), yaw (1, 1, -1, -1). Its thrust modes are those rows (orthogonal too, |row|² = 2
  for roll and pitch), so the per-axis lags carry over.

Torques are in the paper's FRD body axes: X: τ_roll = a (T2 + T3 - T1 - T4), τ_pitch = a (T1 + T3 -
T2 - T4), a = l / √2; +: τ_roll = l (T2 - T1), τ_pitch = l (T3 - T4); both τ_yaw = c (T1 + T2 - T3
- T4).
"""

import math

from ..jit import njit
from ..mixer import wrench_from_thrusts
from .battery import S_V
from .config import FirmwareMotors, PlantConfig
from .layout import P_DT_C, P_DT_P, PARAMS, STATE
from .resting_voltage import FIRMWARE_DT_S, learnt_voltage, resting_voltage

RING = 65  # latency ring buffer length, physics steps (latency <= 64 steps)

P_FIRMWARE = PARAMS.claim("motors.firmware")  # 1.0: the firmware's mixer and PWM; 0.0: Eq. 6
P_ARM = PARAMS.claim("motors.arm_m")
P_C = PARAMS.claim("motors.yaw_coefficient_m")
P_PWM_MIN = PARAMS.claim("motors.pwm_min_us")
P_PWM_MAX = PARAMS.claim("motors.pwm_max_us")
P_EXPO = PARAMS.claim("motors.thrust_expo")
P_SMAX = PARAMS.claim("motors.thrust_max_fraction")
P_VMAX = PARAMS.claim("motors.battery_v_max")
P_VMIN = PARAMS.claim("motors.battery_v_min")
P_FREF = PARAMS.claim("motors.ref_thrust_n")
P_YAW_HEADROOM = PARAMS.claim("motors.yaw_headroom_us")
P_LAG_ALPHA = PARAMS.claim("motors.lag_alpha")  # 1 - exp(-dt / τ) per physics step
P_LATENCY = PARAMS.claim("motors.latency_steps")
P_ROTOR_I = PARAMS.claim("motors.rotor_inertia_kg_m2")
P_OMEGA_HOVER = PARAMS.claim("motors.hover_rotor_speed_rad_s")
P_T_HOVER = PARAMS.claim("motors.hover_thrust_n")
P_VFILT_ALPHA = PARAMS.claim("motors.voltage_filter_alpha")
P_SLEW_STEP = PARAMS.claim("motors.slew_per_tick_us")
P_MODAL = PARAMS.claim("motors.modal")  # 1.0: the modes' lags or factors differ (X frame)
P_MODE_ALPHA = PARAMS.claim("motors.mode_lag_alpha", 4)  # collective, roll, pitch, yaw
P_MODE_GAIN = PARAMS.claim("motors.mode_gain", 4)
P_PLUS = PARAMS.claim("motors.plus")  # 1.0: ArduCopter's Quad + (FRAME_TYPE 0); 0.0: Quad X
# The frame's mixer factors per motor: roll (4), pitch (4), yaw (4).
P_MIX = PARAMS.claim("motors.mix_factors", 12)
# The thrust modes' rows (collective, roll, pitch, yaw; 4 x 4) and 1 / |row|² (4).
P_MODE_ROWS = PARAMS.claim("motors.mode_rows", 16)
P_MODE_INV_NORM = PARAMS.claim("motors.mode_inverse_norm", 4)
S_THRUST = STATE.claim("motors.thrust_n", 4)
S_OMEGA = STATE.claim("motors.rotor_speed_rad_s", 4)
S_PWM = STATE.claim("motors.pwm_us", 4)  # as commanded, before the latency
S_RING = STATE.claim("motors.latency_ring_us", 4 * RING)
S_RING_POS = STATE.claim("motors.latency_ring_position")
S_VFILT = STATE.claim("motors.filtered_voltage_ratio")  # the firmware's, V / V_max
S_SLEW = STATE.claim("motors.slew_tracker_us", 4)  # AP_MotorsMatrix::_max_motor_out
S_MODE = STATE.claim("motors.mode_thrust_n", 4)  # lagged collective, roll, pitch, yaw (N/motor)
S_TARGET = STATE.claim("motors.target_thrust_n", 4)  # this step's thrust before the lag

SQRT_HALF = math.sqrt(0.5)
# Per motor (1..4): roll, pitch, yaw factors of AP_MotorsQuad's X frame.
ROLL_FACTOR = (-SQRT_HALF, SQRT_HALF, SQRT_HALF, -SQRT_HALF)
PITCH_FACTOR = (SQRT_HALF, -SQRT_HALF, SQRT_HALF, -SQRT_HALF)
YAW_FACTOR = (1.0, 1.0, -1.0, -1.0)
# The modes' ±1 patterns per motor (rows: collective, roll, pitch, yaw), orthogonal, |row|² = 4.
MODE_SIGNS = ((1.0, 1.0, 1.0, 1.0), (-1.0, 1.0, 1.0, -1.0), (1.0, -1.0, 1.0, -1.0),
              (1.0, 1.0, -1.0, -1.0))  # fmt: skip
# The same for AP_MotorsQuad's + frame (module docstring): motor 1 right, 2 left, 3 front, 4 back.
PLUS_ROLL_FACTOR = (-1.0, 1.0, 0.0, 0.0)
PLUS_PITCH_FACTOR = (0.0, 0.0, 1.0, -1.0)
PLUS_MODE_SIGNS = ((1.0, 1.0, 1.0, 1.0), PLUS_ROLL_FACTOR, PLUS_PITCH_FACTOR, YAW_FACTOR)
RP_SERVO_MAX = 5000.0  # AC_ATTITUDE_RATE_RP_CONTROLLER_OUT_MAX
YAW_SERVO_MAX = 4500.0
SERVO_TO_PWM = 0.1  # RC_CHANNEL_TYPE_ANGLE_RAW: pwm_out = servo_out * 0.1
SLEW_PER_STEP_US = 6.0  # output_armed_stabilizing's slew_per_step, per 400 Hz update
SLEW_MINIMUM_US = 1330.0  # output_armed_stabilizing's slew_minimum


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
def slew_limit(pwm, tracker, step) -> tuple[float, float]:
    """The Solo's per-motor slew limit: (the PWM sent, µs; the new tracker, µs) for a motor asked
    for ``pwm`` with the tracker at ``tracker``, ``step`` µs per update."""
    floor = SLEW_MINIMUM_US - step
    tracker = max(tracker, floor)
    if pwm - tracker > step:
        tracker += step
    elif pwm - tracker < -step:
        tracker -= step
    else:
        tracker = pwm  # within a step: followed exactly, so an unlimited PWM is sent unchanged
    tracker = max(tracker, floor)
    return min(pwm, tracker), tracker


@njit(cache=True)
def torque_per_servo(l_m, c_m, pwm_min, pwm_max, ref_thrust_n) -> tuple[float, float]:
    """N m per unit of ``servo_out`` on roll/pitch and on yaw (exact: the curve is linearised
    and the battery compensated by the firmware, so these hold at any throttle and voltage).
    The same for X and + (Σ |factor| · lever = 4 · √½ · l √½ = 2 · 1 · l)."""
    per_pwm = ref_thrust_n / (pwm_max - pwm_min)  # N per µs of linear-thrust PWM, at lift_max 1
    rp = 4.0 * (l_m * SQRT_HALF) * SERVO_TO_PWM * SQRT_HALF * per_pwm
    yaw = 4.0 * c_m * SERVO_TO_PWM * per_pwm
    return rp, yaw


@njit(cache=True)
def firmware_mix(tau_r, tau_p, tau_y, thrust_n, v_ratio, l_m, c_m, pwm_min, pwm_max, expo,
                 s_max, ref_thrust_n, yaw_headroom, pwm_out) -> float:  # fmt: skip
    """Torques (N m, FRD) and total thrust (N) to four PWMs (µs) as the X frame's firmware forms
    them (``frame_mix`` with the X factors).

    ``v_ratio`` is the firmware's filtered battery voltage over V_max. Returns 1.0 when any limit
    acted (servo clamp, yaw limited, roll/pitch/yaw scaled, throttle clipped), else 0.0.
    """
    return frame_mix(tau_r, tau_p, tau_y, thrust_n, v_ratio, l_m, c_m, pwm_min, pwm_max, expo,
                     s_max, ref_thrust_n, yaw_headroom, ROLL_FACTOR, PITCH_FACTOR, YAW_FACTOR,
                     pwm_out)  # fmt: skip


@njit(cache=True)
def frame_mix(tau_r, tau_p, tau_y, thrust_n, v_ratio, l_m, c_m, pwm_min, pwm_max, expo, s_max,
              ref_thrust_n, yaw_headroom, roll_f, pitch_f, yaw_f, pwm_out) -> float:  # fmt: skip
    """``firmware_mix`` for any quad frame: ``roll_f``, ``pitch_f``, ``yaw_f`` are the frame's
    factors per motor (``AP_MotorsMatrix::add_motor``)."""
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

    rpy0 = (u_r * roll_f[0] + u_p * pitch_f[0]) * SERVO_TO_PWM * gain
    rpy1 = (u_r * roll_f[1] + u_p * pitch_f[1]) * SERVO_TO_PWM * gain
    rpy2 = (u_r * roll_f[2] + u_p * pitch_f[2]) * SERVO_TO_PWM * gain
    rpy3 = (u_r * roll_f[3] + u_p * pitch_f[3]) * SERVO_TO_PWM * gain
    low = min(min(rpy0, rpy1), min(rpy2, rpy3))
    high = max(max(rpy0, rpy1), max(rpy2, rpy3))
    yaw_allowed = min(pwm_max - thr, thr - pwm_min) - 0.5 * (high - low)
    yaw_allowed = max(yaw_allowed, yaw_headroom)
    yaw = u_y * SERVO_TO_PWM * gain
    if abs(yaw) > yaw_allowed:
        yaw = math.copysign(yaw_allowed, yaw)
        limited = 1.0
    rpy0 += yaw * yaw_f[0]
    rpy1 += yaw * yaw_f[1]
    rpy2 += yaw * yaw_f[2]
    rpy3 += yaw * yaw_f[3]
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
def wrench_from_plus_thrusts(t1, t2, t3, t4, l_m, c_m) -> tuple[float, float, float, float]:
    """(τ_roll, τ_pitch, τ_yaw) in N m (FRD) and the total thrust (N) of ArduCopter's Quad +
    four rotor thrusts, in its motor order (1 right, 2 left, 3 front, 4 back)."""
    return l_m * (t2 - t1), l_m * (t3 - t4), c_m * (t1 + t2 - t3 - t4), t1 + t2 + t3 + t4


# A rotor layout (``vehicle.ROTOR_LAYOUTS``) as a number compiled code can branch on.
LAYOUT_CODES = {"plus": 0.0, "x": 1.0, "arducopter_plus": 2.0}


@njit(cache=True)
def wrench_of_layout(t1, t2, t3, t4, l_m, c_m, code) -> tuple[float, float, float, float]:
    """(τ_roll, τ_pitch, τ_yaw) in N m (FRD) and the total thrust (N) of four rotor thrusts in
    the order of the layout whose ``LAYOUT_CODES`` value is ``code``."""
    if code == 1.0:
        return wrench_from_x_thrusts(t1, t2, t3, t4, l_m, c_m)
    if code == 2.0:
        return wrench_from_plus_thrusts(t1, t2, t3, t4, l_m, c_m)
    return wrench_from_thrusts(t1, t2, t3, t4, l_m, c_m)


@njit(cache=True)
def lag_step(thrust_n: float, target_n: float, alpha: float) -> float:
    """First-order lag, exact over one step: ``alpha`` = 1 - exp(-dt / τ) (1 for no lag)."""
    return thrust_n + alpha * (target_n - thrust_n)


def pack(cfg: PlantConfig, arm_m: float, yaw_coefficient_m: float, thrust_hover_n: float,
         physics_rate_hz: int, pp, ps) -> None:  # fmt: skip
    """The motors' and mixer's parameters, and hovering rotors at t = 0 (after the battery's
    ``pack``: the hover PWM depends on its voltage)."""
    m = cfg.motors
    dt_c, dt_p = pp[P_DT_C], pp[P_DT_P]
    pp[P_FIRMWARE] = 1.0 if cfg.allocation == "firmware" else 0.0
    pp[P_ARM], pp[P_C] = arm_m, yaw_coefficient_m
    pp[P_PWM_MIN], pp[P_PWM_MAX], pp[P_EXPO] = m.pwm_min_us, m.pwm_max_us, m.thrust_expo
    pp[P_SMAX], pp[P_VMAX], pp[P_VMIN] = m.thrust_max_fraction, m.battery_v_max, m.battery_v_min
    pp[P_FREF], pp[P_YAW_HEADROOM] = m.ref_thrust_n, m.yaw_headroom_us
    tau = cfg.motor_time_constant_s
    pp[P_LAG_ALPHA] = _alpha(tau, dt_p)
    taus = (tau, *cfg.axis_time_constants_s, tau)
    gains = (1.0, cfg.thrust_slope_roll, cfg.thrust_slope_pitch, cfg.thrust_slope_yaw)
    for j in range(4):
        pp[P_MODE_ALPHA + j] = _alpha(taus[j], dt_p)
        pp[P_MODE_GAIN + j] = gains[j]
    pp[P_MODAL] = 0.0 if len(set(taus)) == 1 and gains == (1.0,) * 4 else 1.0
    plus = cfg.frame == "plus"
    pp[P_PLUS] = 1.0 if plus else 0.0
    factors = (PLUS_ROLL_FACTOR, PLUS_PITCH_FACTOR) if plus else (ROLL_FACTOR, PITCH_FACTOR)
    pp[P_MIX : P_MIX + 12] = (*factors[0], *factors[1], *YAW_FACTOR)
    rows = PLUS_MODE_SIGNS if plus else MODE_SIGNS
    pp[P_MODE_ROWS : P_MODE_ROWS + 16] = [v for row in rows for v in row]
    pp[P_MODE_INV_NORM : P_MODE_INV_NORM + 4] = [1.0 / sum(v * v for v in row) for row in rows]
    pp[P_LATENCY] = round(cfg.latency_s * physics_rate_hz)
    pp[P_ROTOR_I], pp[P_OMEGA_HOVER] = cfg.rotor_inertia_kg_m2, cfg.hover_rotor_speed_rad_s
    pp[P_T_HOVER] = thrust_hover_n
    # The firmware filters the battery voltage at 0.5 Hz (update_lift_max_from_batt_voltage).
    pp[P_VFILT_ALPHA] = dt_c / (dt_c + 1.0 / (2.0 * math.pi * 0.5))
    pp[P_SLEW_STEP] = SLEW_PER_STEP_US * dt_c / FIRMWARE_DT_S
    ps[S_THRUST : S_THRUST + 4] = thrust_hover_n
    ps[S_MODE : S_MODE + 4] = (thrust_hover_n, 0.0, 0.0, 0.0)
    ps[S_OMEGA : S_OMEGA + 4] = cfg.hover_rotor_speed_rad_s
    ps[S_VFILT] = _v_ratio(learnt_voltage(ps), m.battery_v_min, m.battery_v_max)
    hover_pwm = _pwm_for_thrust(thrust_hover_n, ps[S_V], m)
    ps[S_PWM : S_PWM + 4] = hover_pwm
    ps[S_SLEW : S_SLEW + 4] = hover_pwm
    ps[S_RING : S_RING + 4 * RING] = hover_pwm


def _alpha(tau_s: float, dt_s: float) -> float:
    return 1.0 if tau_s == 0.0 else 1.0 - math.exp(-dt_s / tau_s)


def _v_ratio(v: float, v_min: float, v_max: float) -> float:
    return min(max(v, v_min), v_max) / v_max


def _pwm_for_thrust(thrust_n: float, v: float, m: FirmwareMotors) -> float:
    """The PWM (µs) at which one rotor gives ``thrust_n`` at ``v`` volts (inverse thrust model)."""
    e = m.thrust_expo
    f = thrust_n / m.ref_thrust_n
    x = f if e == 0.0 else ((e - 1.0) + math.sqrt((1.0 - e) ** 2 + 4.0 * e * f)) / (2.0 * e)
    s = x * m.battery_v_max / v
    return m.pwm_min_us + s * (m.pwm_max_us - m.pwm_min_us) * m.thrust_max_fraction


@njit(cache=True)
def allocate_firmware(tau_r, tau_p, tau_y, thrust, pp, ps, pwm) -> float:
    """The firmware's mixer, thrust curve and slew limit: torques and thrust to PWM (``pwm``, µs);
    returns 1 where a limit acted (the slew limit included). Also updates the firmware's battery
    resistance estimate and filtered battery voltage, in AP_Motors::output's order."""
    v_meas = resting_voltage(pp, ps, thrust)
    v_ratio = min(max(v_meas, pp[P_VMIN]), pp[P_VMAX]) / pp[P_VMAX]
    ps[S_VFILT] += pp[P_VFILT_ALPHA] * (v_ratio - ps[S_VFILT])
    limited = frame_mix(tau_r, tau_p, tau_y, thrust, ps[S_VFILT], pp[P_ARM], pp[P_C],
                        pp[P_PWM_MIN], pp[P_PWM_MAX], pp[P_EXPO], pp[P_SMAX], pp[P_FREF],
                        pp[P_YAW_HEADROOM], pp[P_MIX : P_MIX + 4], pp[P_MIX + 4 : P_MIX + 8],
                        pp[P_MIX + 8 : P_MIX + 12], pwm)  # fmt: skip
    for k in range(4):
        sent, ps[S_SLEW + k] = slew_limit(pwm[k], ps[S_SLEW + k], pp[P_SLEW_STEP])
        if sent < pwm[k]:
            limited = 1.0
        pwm[k] = sent
        ps[S_PWM + k] = sent
    return limited


@njit(cache=True)
def _modal_lag(pp, ps) -> None:
    """S_TARGET's four thrusts to S_THRUST through the modes' factors and lags (see above)."""
    for j in range(4):
        m = 0.0
        for k in range(4):
            m += pp[P_MODE_ROWS + 4 * j + k] * ps[S_TARGET + k]
        target = pp[P_MODE_INV_NORM + j] * m * pp[P_MODE_GAIN + j]
        ps[S_MODE + j] = lag_step(ps[S_MODE + j], target, pp[P_MODE_ALPHA + j])
    for k in range(4):
        t = 0.0
        for j in range(4):
            t += pp[P_MODE_ROWS + 4 * j + k] * ps[S_MODE + j]
        ps[S_THRUST + k] = t


@njit(cache=True)
def motors_step(pp, ps, ctrl) -> tuple[float, float, float]:
    """One physics step of the motors: the PWM of ``latency`` steps ago to thrust at the
    battery's voltage, through the lag, into ``ctrl`` (N per rotor). Returns the spin-up
    reaction torque about the paper's z (N m), the sum of the rotor speeds (rad/s) and
    Σ T^1.5 (N^1.5, for the battery)."""
    pos = int(ps[S_RING_POS])
    for k in range(4):
        ps[S_RING + 4 * pos + k] = ps[S_PWM + k]
    back = (pos - int(pp[P_LATENCY])) % RING
    ps[S_RING_POS] = (pos + 1) % RING
    v = ps[S_V]
    for k in range(4):
        pwm = ps[S_RING + 4 * back + k]
        ps[S_TARGET + k] = thrust_from_pwm(pwm, v, pp[P_PWM_MIN], pp[P_PWM_MAX], pp[P_EXPO],
                                           pp[P_SMAX], pp[P_VMAX], pp[P_FREF])  # fmt: skip
    if pp[P_MODAL] != 0.0:
        _modal_lag(pp, ps)
    else:
        for k in range(4):
            ps[S_THRUST + k] = lag_step(ps[S_THRUST + k], ps[S_TARGET + k], pp[P_LAG_ALPHA])
    yaw_spin = 0.0
    speed_sum = 0.0
    total_32 = 0.0
    for k in range(4):
        t = ps[S_THRUST + k]
        ctrl[k] = t
        omega = pp[P_OMEGA_HOVER] * math.sqrt(max(t, 0.0) / pp[P_T_HOVER])
        # Reaction of the motor accelerating its rotor: CCW rotors (1, 2) yaw the body
        # clockwise from above (+ψ about z-down), CW rotors (3, 4) the other way.
        sign = 1.0 if k < 2 else -1.0
        yaw_spin += sign * pp[P_ROTOR_I] * (omega - ps[S_OMEGA + k]) / pp[P_DT_P]
        ps[S_OMEGA + k] = omega
        speed_sum += omega
        total_32 += t * math.sqrt(t) if t > 0.0 else 0.0
    return yaw_spin, speed_sum, total_32
