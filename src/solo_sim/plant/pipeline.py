"""The plant's stages around the controller, composed over two flat vectors.

Per control tick: **sense** (IMU, ``imu.py``), **estimate** (attitude filter, ``estimator.py``),
then the controller, then **allocate** (Eq. 6, or the firmware's mixer to PWM in ``motors.py``).
Per physics step: **actuate** (latency, PWM to thrust at the battery's voltage, motor lag and
spin-up torque in ``motors.py``; drain and sag in ``battery.py``) and **air** (wind, rotor drag,
blade flapping, ``aero.py``). The one compiled loop (``sim/loop_template.py``) calls them;
``batch.py`` uses the same loop. On the ``paper`` plant every stage is the identity and
``actuate`` is not called, so the paper's runs are bit for bit what they were before the stages
existed.

``pp`` holds the parameters, ``ps`` the state, both laid out by the stages (``layout.py``). The
stages are switched by their ``on`` slots at run time, not at compile time: one compiled loop
per controller serves every plant, where compiled variants per plant would multiply the loops
to compile and cache.
"""

import numpy as np

from .. import params
from ..frames import (
    body_rates_to_euler_rates,
    mj_to_paper_vec,
    mj_world_to_paper_body,
    paper_body_to_mj_world,
)
from ..jit import njit
from . import aero, battery, estimator, imu, motors, resting_voltage
from .aero import (
    P_K_DRAG,
    P_K_FLAP,
    P_K_GUST_PQ,
    P_K_GUST_R,
    drag_force,
    flapping_moment,
    gust_moment,
    gust_span_m,
)
from .battery import P_BATTERY, battery_step
from .config import PlantConfig
from .estimator import P_ESTIMATOR, estimate
from .imu import P_IMU, sense
from .layout import P_ACTUATE, P_DT_C, P_DT_P, PARAMS, STATE
from .motors import P_FIRMWARE, P_OMEGA_HOVER, motors_step
from .wind import sample_wind


def plant_vectors(
    cfg: PlantConfig,
    arm_m: float,
    yaw_coefficient_m: float,
    mass_kg: float,
    control_rate_hz: int,
    physics_rate_hz: int,
    n_ticks: int,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(pp, ps, noise, wind)`` for one run: parameters, initial state, the IMU's noise per tick
    (n, 10: gyro, accel, then the estimator's GNSS velocity and compass, already scaled) and
    the wind per tick (n, 6: the air's velocity, m/s, and rotation, rad/s, both in NED).

    Random numbers are drawn from ``rng`` in a fixed order (gyro bias, IMU noise, aiding noise,
    wind) and only for the stages that are on, so the paper plant draws none.
    """
    pp, ps = PARAMS.zeros(), STATE.zeros()
    pp[P_DT_C], pp[P_DT_P] = 1.0 / control_rate_hz, 1.0 / physics_rate_hz
    pp[P_ACTUATE] = 1.0 if (cfg.allocation == "firmware" or cfg.has_air) else 0.0
    thrust_hover_n = mass_kg * params.GRAVITY_M_S2 / 4.0
    battery.pack(cfg, thrust_hover_n, pp, ps)
    resting_voltage.pack(cfg, thrust_hover_n, pp, ps)
    motors.pack(cfg, arm_m, yaw_coefficient_m, thrust_hover_n, physics_rate_hz, pp, ps)
    imu.pack(cfg, control_rate_hz, pp)
    estimator.pack(cfg, control_rate_hz, pp, ps)
    aero.pack(cfg, arm_m, pp)
    noise = imu.draw(cfg, control_rate_hz, n_ticks, rng, ps)
    if cfg.imu:  # the aiding sensors' columns, after the IMU's
        noise = np.hstack([noise, estimator.draw(cfg, n_ticks, rng)])
    wind = sample_wind(cfg.wind, pp[P_DT_C], n_ticks, rng, gust_span_m(cfg.frame, arm_m))
    return pp, ps, noise, wind


@njit(cache=True)
def sense_estimate(qpos, qvel, qacc, pp, ps, noise, x, xc, imu_out):
    """Fill ``imu_out`` (gyro rad/s, specific force m/s², FRD, as the controller receives them)
    and ``xc`` (the state the controller sees) from the true state ``x`` (φ, θ, ψ, p, q, r, φ̇,
    θ̇, ψ̇)."""
    # Specific force: the acceleration less gravity ((0, 0, -g) in MuJoCo's world), in FRD.
    fx, fy, fz = mj_world_to_paper_body(qpos[3], qpos[4], qpos[5], qpos[6], qacc[0], qacc[1],
                                        qacc[2] + params.GRAVITY_M_S2)  # fmt: skip
    if pp[P_IMU] == 0.0:
        imu_out[0], imu_out[1], imu_out[2] = x[3], x[4], x[5]
        imu_out[3], imu_out[4], imu_out[5] = fx, fy, fz
        for k in range(9):
            xc[k] = x[k]
        return
    sense(pp, ps, noise, x[3], x[4], x[5], fx, fy, fz, imu_out)
    if pp[P_ESTIMATOR] == 0.0:
        for k in range(3):
            xc[k] = x[k]
            xc[3 + k] = imu_out[k]
    else:
        vn, ve, vd = mj_to_paper_vec(qvel[0], qvel[1], qvel[2])  # world z-up -> NED
        estimate(pp, ps, x, imu_out, noise, vn, ve, vd, xc)
    dphi, dtheta, dpsi = body_rates_to_euler_rates(xc[0], xc[1], xc[3], xc[4], xc[5])
    xc[6], xc[7], xc[8] = dphi, dtheta, dpsi


@njit(cache=True)
def actuate(qpos, qvel, pp, ps, wind, dist, ctrl, qfrc):
    """One physics step of the plant: thrust into ``ctrl`` (N per rotor; MuJoCo adds c T about
    each rotor's axis), drag, flapping, the air's rotation, spin-up torque and ``dist`` into
    ``qfrc``."""
    if pp[P_FIRMWARE] != 0.0:
        yaw_spin, speed_sum, total_32 = motors_step(pp, ps, ctrl)
        if pp[P_BATTERY] != 0.0:
            battery_step(pp, ps, total_32)
    else:
        yaw_spin, speed_sum = 0.0, 4.0 * pp[P_OMEGA_HOVER]
    s = 0.25 * speed_sum / pp[P_OMEGA_HOVER]
    qw, qx, qy, qz = qpos[3], qpos[4], qpos[5], qpos[6]
    wx, wy, wz = mj_to_paper_vec(wind[0], wind[1], wind[2])  # NED -> MuJoCo world
    vx, vy, _ = mj_world_to_paper_body(qw, qx, qy, qz, qvel[0] - wx, qvel[1] - wy, qvel[2] - wz)
    fx, fy, fz = drag_force(pp[P_K_DRAG], s, vx, vy)
    mx, my, mz = flapping_moment(pp[P_K_FLAP], s, vx, vy)
    gn, ge, gd = mj_to_paper_vec(wind[3], wind[4], wind[5])
    gp, gq, gr = mj_world_to_paper_body(qw, qx, qy, qz, gn, ge, gd)
    gx, gy, gz = gust_moment(pp[P_K_GUST_PQ], pp[P_K_GUST_R], s, gp, gq, gr)
    mx, my, mz = mx + gx, my + gy, mz + gz
    qfrc[0], qfrc[1], qfrc[2] = paper_body_to_mj_world(qw, qx, qy, qz, fx, fy, fz)
    # The free joint's rotational forces are in the body frame (FLU): FRD -> FLU only.
    qfrc[3], qfrc[4], qfrc[5] = mj_to_paper_vec(dist[0] + mx, dist[1] + my, dist[2] + mz + yaw_spin)
