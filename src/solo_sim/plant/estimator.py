"""The attitude estimator: what every controller on the ``solo`` plant sees instead of the truth.

A complementary filter in Mahony's proportional-integral form, written in Euler angles: the
gyro (less its estimated bias) is integrated through the inverse of Eq. 1, and the angles are
pulled towards a measurement with gain k_p (1/s) while the bias integrates the same error with
gain k_i (1/s²). Roll and pitch are measured from the accelerometer's gravity direction, with the
vehicle's own acceleration removed first (what EKF2 does with GNSS velocity; here that
acceleration is the true one, rotated with the *estimated* attitude); yaw from a heading
measurement standing in for the compass (the true yaw: assumed, the log's compass is not
modelled). A constant gyro bias is therefore removed without a steady-state angle error.
"""

import math

from ..frames import body_rates_to_euler_rates, euler_rates_to_body_rates, ned_to_body, wrap_angle
from ..jit import njit
from .config import PlantConfig
from .layout import P_DT_C, PARAMS, STATE

P_ESTIMATOR = PARAMS.claim("estimator.on")
P_KP = PARAMS.claim("estimator.kp_1_s")
P_KI = PARAMS.claim("estimator.ki_1_s2")
S_EST = STATE.claim("estimator.attitude_rad", 3)
S_BIAS_EST = STATE.claim("estimator.gyro_bias_rad_s", 3)
S_EST_STARTED = STATE.claim("estimator.started")


def pack(cfg: PlantConfig, pp) -> None:
    pp[P_ESTIMATOR] = 1.0 if cfg.estimator == "complementary" else 0.0
    pp[P_KP], pp[P_KI] = cfg.estimator_kp_1_s, cfg.estimator_ki_1_s2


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
def estimate(pp, ps, x, imu, an, ae, ad, xc) -> None:
    """The attitude the controller sees into ``xc[0:3]`` and its body rates, the gyro less the
    estimated bias, into ``xc[3:6]``; (an, ae, ad): the vehicle's acceleration (m/s², NED),
    ``x``: the true state (its yaw stands in for the compass). Starts at the true attitude."""
    est = ps[S_EST : S_EST + 3]
    if ps[S_EST_STARTED] == 0.0:
        for k in range(3):
            est[k] = x[k]
        ps[S_EST_STARTED] = 1.0
    # GNSS-aided gravity: the vehicle's own acceleration, rotated with the estimate.
    bx, by, bz = ned_to_body(est[0], est[1], est[2], an, ae, ad)
    complementary_step(est, ps[S_BIAS_EST : S_BIAS_EST + 3], imu[0], imu[1], imu[2],
                       imu[3] - bx, imu[4] - by, imu[5] - bz, x[2], pp[P_KP], pp[P_KI],
                       pp[P_DT_C])  # fmt: skip
    for k in range(3):
        xc[k] = est[k]
        xc[3 + k] = imu[k] - ps[S_BIAS_EST + k]
