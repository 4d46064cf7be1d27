"""The attitude estimator: what every controller on the ``solo`` plant sees instead of the truth.

A complementary filter in Mahony's proportional-integral form, written in Euler angles: the
gyro (less its estimated bias) is integrated through the inverse of Eq. 1, and the angles are
pulled towards a measurement with gain k_p (1/s) while the bias integrates the same error with
gain k_i (1/s²). A constant gyro bias is therefore removed without a steady-state angle error.

It sees only sensors. Roll and pitch are measured from the simulated accelerometer's gravity
direction, less the vehicle's own acceleration as a GNSS receiver gives it, as EKF1 fuses GNSS
velocity (AP_NavEKF): velocity (NED, with white noise) sampled every ``1 / gnss_rate_hz``,
available ``gnss_delay_s`` later, differenced into an acceleration held until the next sample
arrives, and rotated with the *estimated* attitude. Yaw is measured by a compass: the true yaw
plus white noise, sampled every ``1 / compass_rate_hz`` and held (its declination is the
firmware's to remove and is not modelled). An accelerometer offset (``accel_bias_m_s2``, in
``imu.py``) therefore tilts the estimate by about b / g, as it tilts EKF1's, which estimates
the accelerometers' z offsets only.

What the controller sees is the estimate less the board trim (``ahrs_trim_rad``, PARM
AHRS_TRIM_X/Y/Z): ArduCopter 3.3's NavEKF::getEulerAngles returns the filter's Euler angles minus
``_ahrs->get_trim()`` (libraries/AP_NavEKF/AP_NavEKF.cpp at the log's commit ae3192b8), and those
angles are what AP_AHRS_NavEKF hands the attitude controller and what ATT logs. Holding them
level holds the vehicle at the trim's roll and pitch.
"""

import math

import numpy as np

from ..frames import body_rates_to_euler_rates, euler_rates_to_body_rates, ned_to_body, wrap_angle
from ..jit import njit
from .config import PlantConfig
from .layout import P_DT_C, PARAMS, STATE

P_ESTIMATOR = PARAMS.claim("estimator.on")
P_KP = PARAMS.claim("estimator.kp_1_s")
P_KI = PARAMS.claim("estimator.ki_1_s2")
P_GNSS_TICKS = PARAMS.claim("estimator.gnss_period_ticks")  # control ticks between samples
P_GNSS_DELAY_TICKS = PARAMS.claim("estimator.gnss_delay_ticks")
P_COMPASS_TICKS = PARAMS.claim("estimator.compass_period_ticks")
P_TRIM = PARAMS.claim("estimator.ahrs_trim_rad", 3)
S_EST = STATE.claim("estimator.attitude_rad", 3)
S_BIAS_EST = STATE.claim("estimator.gyro_bias_rad_s", 3)
S_EST_STARTED = STATE.claim("estimator.started")
S_TICK = STATE.claim("estimator.tick")
# The last GNSS_RING velocity samples (NED, m/s), by sample number modulo the ring: enough for
# a delay of up to GNSS_RING - 2 sample periods (``config.check_plant_rates``).
GNSS_RING = 8
S_GNSS_V = STATE.claim("estimator.gnss_velocity_m_s", 3 * GNSS_RING)
S_GNSS_ACC = STATE.claim("estimator.gnss_accel_m_s2", 3)  # NED, held between arrivals
S_GNSS_USED = STATE.claim("estimator.gnss_sample_used")  # number of the newest one differenced
S_HEADING = STATE.claim("estimator.compass_heading_rad")
# Per-tick noise columns after the IMU's six: GNSS velocity (N, E, D) then the compass.
NOISE_COLUMNS = 4


def ticks(period_s: float, control_rate_hz: int) -> int:
    """A period as a whole number of control ticks, at least one."""
    return max(1, round(period_s * control_rate_hz))


def pack(cfg: PlantConfig, control_rate_hz: int, pp, ps) -> None:
    pp[P_ESTIMATOR] = 1.0 if cfg.estimator == "complementary" else 0.0
    pp[P_KP], pp[P_KI] = cfg.estimator_kp_1_s, cfg.estimator_ki_1_s2
    pp[P_GNSS_TICKS] = ticks(1.0 / cfg.gnss_rate_hz, control_rate_hz)
    pp[P_GNSS_DELAY_TICKS] = round(cfg.gnss_delay_s * control_rate_hz)
    pp[P_COMPASS_TICKS] = ticks(1.0 / cfg.compass_rate_hz, control_rate_hz)
    pp[P_TRIM : P_TRIM + 3] = cfg.ahrs_trim_rad
    ps[S_GNSS_USED] = -1.0


def draw(cfg: PlantConfig, n_ticks: int, rng) -> np.ndarray:
    """The aiding sensors' noise per tick (n, 4: GNSS velocity m/s N, E, D, compass rad), read
    on their sample ticks only; zeros without a draw when the estimator is off."""
    if cfg.estimator != "complementary":
        return np.zeros((n_ticks, NOISE_COLUMNS))
    sv, sh = cfg.gnss_velocity_noise_m_s, cfg.compass_heading_noise_rad
    return rng.standard_normal((n_ticks, NOISE_COLUMNS)) * np.array([sv, sv, sv, sh])


@njit(cache=True)
def gravity_tilt(fx: float, fy: float, fz: float) -> tuple[float, float]:
    """Roll and pitch (rad) of the body whose accelerometer reads gravity as (fx, fy, fz) FRD."""
    return math.atan2(-fy, -fz), math.atan2(fx, math.sqrt(fy * fy + fz * fz))


@njit(cache=True)
def complementary_step(est, bias, gx, gy, gz, fx, fy, fz, yaw_meas, kp, ki, dt) -> None:
    """Advance the estimate ``est`` (φ, θ, ψ rad) and ``bias`` (rad/s, FRD) by ``dt`` in place.

    (gx, gy, gz): the gyro (rad/s, FRD); (fx, fy, fz): the specific force with the vehicle's
    acceleration removed (m/s², FRD).
    """
    phi, theta, psi = est[0], est[1], est[2]
    phi_m, theta_m = gravity_tilt(fx, fy, fz)
    e0 = wrap_angle(phi_m - phi)
    e1 = theta_m - theta
    e2 = wrap_angle(yaw_meas - psi)
    eb = euler_rates_to_body_rates(phi, theta, e0, e1, e2)
    for k in range(3):
        bias[k] -= ki * eb[k] * dt
    dphi, dtheta, dpsi = body_rates_to_euler_rates(
        phi, theta, gx - bias[0], gy - bias[1], gz - bias[2]
    )
    est[0] = wrap_angle(phi + (dphi + kp * e0) * dt)
    est[1] = theta + (dtheta + kp * e1) * dt
    est[2] = wrap_angle(psi + (dpsi + kp * e2) * dt)


@njit(cache=True)
def aiding(pp, ps, noise, vn, ve, vd, yaw) -> None:
    """Sample the GNSS velocity (true NED velocity ``vn, ve, vd`` plus noise) and the compass
    (true ``yaw`` plus noise) on their ticks; difference the newest arrived GNSS pair."""
    j = int(ps[S_TICK])
    ng = int(pp[P_GNSS_TICKS])
    if j % ng == 0:
        slot = S_GNSS_V + 3 * ((j // ng) % GNSS_RING)
        ps[slot], ps[slot + 1], ps[slot + 2] = vn + noise[6], ve + noise[7], vd + noise[8]
    arrived = j - int(pp[P_GNSS_DELAY_TICKS])
    newest = arrived // ng if arrived >= 0 else -1
    if newest >= 1 and newest > ps[S_GNSS_USED]:
        a = S_GNSS_V + 3 * (newest % GNSS_RING)
        b = S_GNSS_V + 3 * ((newest - 1) % GNSS_RING)
        rate = 1.0 / (ng * pp[P_DT_C])
        for k in range(3):
            ps[S_GNSS_ACC + k] = (ps[a + k] - ps[b + k]) * rate
        ps[S_GNSS_USED] = newest
    if j % int(pp[P_COMPASS_TICKS]) == 0:
        ps[S_HEADING] = wrap_angle(yaw + noise[9])
    ps[S_TICK] = j + 1


@njit(cache=True)
def estimate(pp, ps, x, imu, noise, vn, ve, vd, xc) -> None:
    """The attitude the controller sees into ``xc[0:3]`` and its body rates, the gyro less the
    estimated bias, into ``xc[3:6]``, from the IMU sample ``imu`` and the aiding sensors;
    (vn, ve, vd): the true velocity (m/s, NED) the GNSS samples, ``x`` the true state (its yaw
    is what the compass measures). Starts at the true attitude."""
    est = ps[S_EST : S_EST + 3]
    if ps[S_EST_STARTED] == 0.0:
        for k in range(3):
            est[k] = x[k]
        ps[S_HEADING] = x[2]
        ps[S_EST_STARTED] = 1.0
    aiding(pp, ps, noise, vn, ve, vd, x[2])
    # GNSS-aided gravity: the vehicle's own acceleration, rotated with the estimate.
    bx, by, bz = ned_to_body(est[0], est[1], est[2], ps[S_GNSS_ACC], ps[S_GNSS_ACC + 1],
                             ps[S_GNSS_ACC + 2])  # fmt: skip
    complementary_step(est, ps[S_BIAS_EST : S_BIAS_EST + 3], imu[0], imu[1], imu[2],
                       imu[3] - bx, imu[4] - by, imu[5] - bz, ps[S_HEADING], pp[P_KP],
                       pp[P_KI], pp[P_DT_C])  # fmt: skip
    xc[0] = wrap_angle(est[0] - pp[P_TRIM])
    xc[1] = est[1] - pp[P_TRIM + 1]
    xc[2] = wrap_angle(est[2] - pp[P_TRIM + 2])
    for k in range(3):
        xc[3 + k] = imu[k] - ps[S_BIAS_EST + k]
