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

from ..frames import body_rates_to_euler_rates, euler_rates_to_body_rates, wrap_angle
from ..jit import njit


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
