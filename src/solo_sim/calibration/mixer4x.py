"""ArduCopter 4.x's quad mixer (X or +): the rate controller's outputs and throttle to four PWMs.

Re-implemented from ArduPilot 4.7 (V4.7.0-dev, the firmware of data/sitl-solo), not copied:

* ``AP_MotorsMatrix::output_armed_stabilizing`` (libraries/AP_Motors/AP_MotorsMatrix.cpp): the
  roll, pitch and yaw inputs (``_roll_in + _roll_in_ff``, ..., what RATE.ROut/POut/YOut log,
  AC_AttitudeControl_Logging.cpp ``Write_Rate``) and the throttle are each multiplied by the
  compensation gain; roll and pitch go in first, yaw gets what is left of the room between 0 and
  1 about the best throttle (at least ``MOT_YAW_HEADROOM`` / 1000), everything is scaled down if
  it spans more than 1 or would go below 0 at ``throttle_avg_max``, and the throttle moves as
  far as it can towards the requested one. The thrust-boost and lost-motor branches are left
  out: they need a motor failure, which a quad cannot fly through.
* ``AP_MotorsMatrix::normalise_rpy_factors``: the frame's factors cos(angle + 90°), cos(angle)
  and ±1 are scaled so that the largest is 0.5: on the X frame (45°, -135°, -45°, 135°) all are
  ±0.5 (plant/motors.py's 3.3 factors are ±√½ and ±1), on the + frame
  (``setup_quad_matrix``, PLUS: 90°, -90°, 0°, 180°) roll (-0.5, 0.5, 0, 0), pitch (0, 0, 0.5,
  -0.5); yaw ±0.5 on both. The motor order and signs are plant/motors.py's.
* ``Thrust_Linearization::get_compensation_gain`` (AP_Motors_Thrust_Linearization.cpp):
  1 / lift_max, and 1 / air density ratio when the ratio is within 0.3-1.5 (clamped to
  0.5-1.25); ``thrust_to_actuator`` and ``apply_thrust_curve_and_volt_scaling``: the inverse of
  the thrust curve at lift_max, divided by the filtered voltage ratio, then mapped onto
  ``MOT_SPIN_MIN``..``MOT_SPIN_MAX``.
* ``AP_MotorsMulticopter::output_to_pwm``: ``MOT_PWM_MIN + (MOT_PWM_MAX - MOT_PWM_MIN) x
  actuator``. The firmware truncates it to a whole µs (``rc_write`` takes an int16); that is
  left out: it makes the output piecewise constant in the fit's parameters, so their numerical
  derivatives meaningless, and it moves all four motors alike by 0-1 µs, which the roll, pitch
  and yaw patterns cancel on average. ``MOT_SLEW_UP_TIME`` and ``MOT_SLEW_DN_TIME`` 0 (the
  solo's) mean no actuator slew, so none is modelled.
* The air density ratio is the AHRS's ``1 / EAS2TAS²`` (AP_AHRS::get_air_density_ratio), from
  the barometer's altitude above sea level through the 1976 standard atmosphere
  (AP_Baro::get_air_density_for_alt_amsl, AP_Baro_atmosphere.cpp): in SITL the barometer is
  simulated from that same atmosphere at the vehicle's altitude, home at ``SIM_OPOS_ALT``
  (584 m), so the ratio is 0.94 and the differential thrust 1 / 0.94 of what 3.3's mixer makes.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import njit
from ..plant.motors import (
    PITCH_FACTOR,
    PLUS_PITCH_FACTOR,
    PLUS_ROLL_FACTOR,
    ROLL_FACTOR,
    YAW_FACTOR,
)


def normalise_rpy_factors(roll, pitch, yaw) -> np.ndarray:
    """``AP_MotorsMatrix::normalise_rpy_factors``: each axis's factors scaled so that the largest
    is 0.5; the roll, pitch and yaw factors of motors 1..4, 12 in a row."""
    return np.concatenate([0.5 * np.asarray(f) / np.max(np.abs(f)) for f in (roll, pitch, yaw)])


# Per frame (calibration/frame.py's names), 4.x's factors from 3.3's (the same angles and order).
FACTORS_4X = {
    "x": normalise_rpy_factors(ROLL_FACTOR, PITCH_FACTOR, YAW_FACTOR),
    "plus": normalise_rpy_factors(PLUS_ROLL_FACTOR, PLUS_PITCH_FACTOR, YAW_FACTOR),
}
YAW_HEADROOM_PER_US = 0.001  # output_armed_stabilizing: _yaw_headroom * 0.001

# The 1976 standard atmosphere's lowest layer (AP_Baro_atmosphere.cpp's table, from -5 km to
# 11 km geopotential) and constants.
EARTH_RADIUS_M = 6356.766e3
R_SPECIFIC_J_KG_K = 287.053072
GRAVITY_MSS = 9.80665
LAYER_BASE_M = -5000.0
LAYER_TOP_M = 11000.0
LAYER_TEMP_K = 320.650
LAYER_DENSITY_KG_M3 = 1.930467
LAYER_LAPSE_K_M = -6.5e-3
SSL_AIR_DENSITY_KG_M3 = 1.225


def air_density_ratio(alt_amsl_m: np.ndarray) -> np.ndarray:
    """Air density over sea level's at geometric altitudes ``alt_amsl_m`` (m above sea level),
    the 1976 standard atmosphere's gradient layer below 11 km (the only one a multicopter's
    barometer sees)."""
    h = np.asarray(alt_amsl_m, float)
    geo = EARTH_RADIUS_M * h / (EARTH_RADIUS_M + h)  # geometric to geopotential
    if np.any(geo >= LAYER_TOP_M) or np.any(geo < LAYER_BASE_M):
        raise ValueError("air_density_ratio: altitude outside the atmosphere's -5..11 km layer")
    temp_k = LAYER_TEMP_K + LAYER_LAPSE_K_M * (geo - LAYER_BASE_M)
    power = -(GRAVITY_MSS / (LAYER_LAPSE_K_M * R_SPECIFIC_J_KG_K) + 1.0)
    return LAYER_DENSITY_KG_M3 * (temp_k / LAYER_TEMP_K) ** power / SSL_AIR_DENSITY_KG_M3


def compensation_gain(lift_max: np.ndarray, density_ratio: np.ndarray) -> np.ndarray:
    """``Thrust_Linearization::get_compensation_gain``: 1 / lift_max / air density ratio."""
    rho = np.asarray(density_ratio, float)
    scale = np.where((rho > 0.3) & (rho < 1.5), 1.0 / np.clip(rho, 0.5, 1.25), 1.0)
    return np.where(lift_max > 0.0, scale / np.where(lift_max > 0.0, lift_max, 1.0), 1.0)


@njit(cache=True)
def thrust_to_actuator(thrust, lift_max, batt_ratio, expo, spin_min, spin_max) -> float:
    """``Thrust_Linearization::thrust_to_actuator``: a thrust demand (0-1 of full thrust at full
    battery) to the actuator (0-1 of the PWM range), ``batt_ratio`` the filtered V / V_max."""
    thrust = min(max(thrust, 0.0), 1.0)
    scale = 1.0 / batt_ratio if batt_ratio > 0.0 else 1.0
    e = min(max(expo, -1.0), 1.0)
    if e == 0.0:
        curve = lift_max * thrust * scale
    else:
        root = (1.0 - e) * (1.0 - e) + 4.0 * e * lift_max * thrust
        ratio = ((e - 1.0) + math.sqrt(max(root, 0.0))) / (2.0 * e)
        curve = min(max(ratio * scale, 0.0), 1.0)
    return spin_min + (spin_max - spin_min) * curve


@njit(cache=True)
def mix_4x(roll, pitch, yaw, throttle, throttle_avg_max, throttle_thrust_max, gain, lift_max,
           batt_ratio, expo, spin_min, spin_max, pwm_min, pwm_max, yaw_headroom_us, factors,
           pwm_out) -> float:  # fmt: skip
    """``output_armed_stabilizing``, ``thrust_to_actuator`` and ``output_to_pwm``: the rate
    controller's ``roll``, ``pitch``, ``yaw`` (±1, RATE's ROut/POut/YOut) and ``throttle``
    (0-1, RATE.AOut) to four PWMs (µs) in ``pwm_out``; ``throttle_avg_max`` and
    ``throttle_thrust_max`` as MOTB's ThrAvMx and ThLimit, ``gain`` the compensation gain,
    ``factors`` the frame's (:data:`FACTORS_4X`). Returns 1.0 where a limit acted (yaw cut,
    roll/pitch/yaw scaled, throttle moved), else 0.0.
    """
    limited = 0.0
    r, p, y = roll * gain, pitch * gain, yaw * gain
    thr = throttle * gain
    thr_max = throttle_thrust_max * gain
    if thr <= 0.0:
        thr = 0.0
        limited = 1.0
    if thr >= thr_max:
        thr = thr_max
        limited = 1.0
    avg_max = min(max(throttle_avg_max * gain, thr), thr_max)
    best = min(0.5, avg_max)
    rpy = np.empty(4)
    yaw_allowed = 1.0
    for k in range(4):
        rpy[k] = r * factors[k] + p * factors[4 + k]
        at_best = best + rpy[k]
        room = 1.0 - at_best if y * factors[8 + k] > 0.0 else at_best
        yaw_allowed = min(yaw_allowed, max(room, 0.0) / abs(factors[8 + k]))
    yaw_allowed = max(yaw_allowed, yaw_headroom_us * YAW_HEADROOM_PER_US)
    if abs(y) > yaw_allowed:
        y = math.copysign(yaw_allowed, y)
        limited = 1.0
    low, high = 1.0, -1.0
    for k in range(4):
        rpy[k] += y * factors[8 + k]
        low = min(low, rpy[k])
        high = max(high, rpy[k])
    scale = 1.0
    if high - low > 1.0:
        scale = 1.0 / (high - low)
    if avg_max + low < 0.0:
        scale = min(scale, -avg_max / low)
    high *= scale
    low *= scale
    best = -low
    adj = thr - best
    if scale < 1.0:
        adj = 0.0
        limited = 1.0
    elif adj < 0.0:
        adj = 0.0
        limited = 1.0
    elif adj > 1.0 - (best + high):
        adj = 1.0 - (best + high)
        limited = 1.0
    for k in range(4):
        act = thrust_to_actuator(best + adj + scale * rpy[k], lift_max, batt_ratio, expo,
                                 spin_min, spin_max)  # fmt: skip
        pwm_out[k] = pwm_min + (pwm_max - pwm_min) * act
    return limited
