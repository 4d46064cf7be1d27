"""The plant's stages around the controller, as compiled functions over two flat vectors.

Per control tick: **sense** (IMU), **estimate** (attitude filter), then the controller, then
**allocate** (Eq. 6 or the firmware's mixer to PWM). Per physics step: **actuate** (latency,
PWM to thrust at the battery's voltage, motor lag, spin-up torque, battery) and **air** (wind,
rotor drag, blade flapping). ``sim.py`` calls them from its one compiled loop; ``batch.py`` uses
the same loop. On the ``paper`` plant every stage is the identity and ``actuate`` is not called,
so the paper's runs are bit for bit what they were before the stages existed.

``pp`` holds the parameters (fixed for a run), ``ps`` the state (changed in place); both are
float64 vectors laid out by the names below, so a stage reads ``pp[P_LAG_ALPHA]``, never a
bare number.
"""

import math

import numpy as np

from .. import params
from ..frames import (
    body_rates_to_euler_rates,
    mj_to_paper_vec,
    mj_world_to_paper_body,
    ned_to_body,
    paper_body_to_mj_world,
)
from ..jit import njit
from .aero import drag_force, flapping_moment
from .config import PlantConfig
from .estimator import complementary_step
from .imu import biquad_coefficients, biquad_prime, biquad_step, noise_std_per_sample
from .motors import firmware_mix, lag_step, thrust_from_pwm
from .wind import sample_wind

RING = 65  # latency ring buffer length, physics steps (latency <= 64 steps)

_P_NAMES = (
    "firmware", "imu", "estimator", "actuate", "battery",
    "arm_m", "yaw_coefficient_m", "pwm_min", "pwm_max", "expo", "s_max", "v_max", "v_min",
    "ref_thrust", "yaw_headroom", "lag_alpha", "latency_steps", "rotor_inertia",
    "omega_hover", "thrust_hover", "v0", "r_int", "k_dis", "i_idle", "k_current",
    "dt_control", "dt_physics", "kp", "ki", "k_drag", "k_flap", "vfilt_alpha",
    "gyro_k0", "gyro_k1", "gyro_k2", "gyro_k3", "gyro_k4",
    "accel_k0", "accel_k1", "accel_k2", "accel_k3", "accel_k4",
)  # fmt: skip
P = {n: i for i, n in enumerate(_P_NAMES)}
(P_FIRMWARE, P_IMU, P_ESTIMATOR, P_ACTUATE, P_BATTERY, P_ARM, P_C, P_PWM_MIN, P_PWM_MAX,
 P_EXPO, P_SMAX, P_VMAX, P_VMIN, P_FREF, P_YAW_HEADROOM, P_LAG_ALPHA, P_LATENCY, P_ROTOR_I,
 P_OMEGA_HOVER, P_T_HOVER, P_V0, P_R, P_KDIS, P_I_IDLE, P_K_CURRENT, P_DT_C, P_DT_P, P_KP, P_KI,
 P_K_DRAG, P_K_FLAP, P_VFILT_ALPHA) = (P[n] for n in _P_NAMES[:32])  # fmt: skip
P_GYRO_K = P["gyro_k0"]
P_ACCEL_K = P["accel_k0"]
N_P = len(_P_NAMES)

# State: rotor thrusts (4), rotor speeds (4), commanded PWM (4), latency ring (RING x 4), ring
# position, battery (V, I, mAh used, filtered V/V_max), filter delays (gyro 6, accel 6),
# estimate (3), estimated bias (3), true gyro bias (3), started flag.
S_THRUST, S_OMEGA, S_PWM = 0, 4, 8
S_RING = 12
S_RING_POS = S_RING + 4 * RING
S_V, S_I, S_MAH, S_VFILT = S_RING_POS + 1, S_RING_POS + 2, S_RING_POS + 3, S_RING_POS + 4
S_GYRO_Z = S_VFILT + 1
S_ACCEL_Z = S_GYRO_Z + 6
S_EST = S_ACCEL_Z + 6
S_BIAS_EST = S_EST + 3
S_BIAS = S_BIAS_EST + 3
S_STARTED = S_BIAS + 3
N_S = S_STARTED + 1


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
    (n, 6: gyro then accel, already scaled) and the wind per tick (n, 3 NED, m/s).

    Random numbers are drawn from ``rng`` in a fixed order (gyro bias, IMU noise, wind) and only
    for the stages that are on, so the paper plant draws none.
    """
    pp = np.zeros(N_P)
    ps = np.zeros(N_S)
    m = cfg.motors
    dt_c, dt_p = 1.0 / control_rate_hz, 1.0 / physics_rate_hz
    pp[P_FIRMWARE] = 1.0 if cfg.allocation == "firmware" else 0.0
    pp[P_IMU] = 1.0 if cfg.imu else 0.0
    pp[P_ESTIMATOR] = 1.0 if cfg.estimator == "complementary" else 0.0
    pp[P_ACTUATE] = 1.0 if (pp[P_FIRMWARE] or cfg.has_air) else 0.0
    pp[P_BATTERY] = 1.0 if cfg.battery is not None else 0.0
    pp[P_ARM], pp[P_C] = arm_m, yaw_coefficient_m
    pp[P_PWM_MIN], pp[P_PWM_MAX], pp[P_EXPO] = m.pwm_min_us, m.pwm_max_us, m.thrust_expo
    pp[P_SMAX], pp[P_VMAX], pp[P_VMIN] = m.thrust_max_fraction, m.battery_v_max, m.battery_v_min
    pp[P_FREF], pp[P_YAW_HEADROOM] = m.ref_thrust_n, m.yaw_headroom_us
    tau = cfg.motor_time_constant_s
    pp[P_LAG_ALPHA] = 1.0 if tau == 0.0 else 1.0 - math.exp(-dt_p / tau)
    pp[P_LATENCY] = round(cfg.latency_s * physics_rate_hz)
    pp[P_ROTOR_I], pp[P_OMEGA_HOVER] = cfg.rotor_inertia_kg_m2, cfg.hover_rotor_speed_rad_s
    t_hover = mass_kg * params.GRAVITY_M_S2 / 4.0
    pp[P_T_HOVER] = t_hover
    b = cfg.battery
    if b is not None:
        pp[P_V0], pp[P_R], pp[P_KDIS] = (
            b.open_circuit_v,
            b.internal_resistance_ohm,
            b.discharge_v_per_mah,
        )
        pp[P_I_IDLE], pp[P_K_CURRENT] = b.current_idle_a, b.current_coefficient_a_per_n1p5
    pp[P_DT_C], pp[P_DT_P] = dt_c, dt_p
    pp[P_KP], pp[P_KI] = cfg.estimator_kp_1_s, cfg.estimator_ki_1_s2
    pp[P_K_DRAG], pp[P_K_FLAP] = cfg.rotor_drag_n_s_m, cfg.flapping_n_m_s_m
    # The firmware filters the battery voltage at 0.5 Hz (update_lift_max_from_batt_voltage).
    pp[P_VFILT_ALPHA] = dt_c / (dt_c + 1.0 / (2.0 * math.pi * 0.5))
    pp[P_GYRO_K : P_GYRO_K + 5] = biquad_coefficients(cfg.gyro_lowpass_hz, control_rate_hz)
    pp[P_ACCEL_K : P_ACCEL_K + 5] = biquad_coefficients(cfg.accel_lowpass_hz, control_rate_hz)

    # Initial state: hovering rotors, full-scale filters settled on the hover reading.
    ps[S_THRUST : S_THRUST + 4] = t_hover
    ps[S_OMEGA : S_OMEGA + 4] = cfg.hover_rotor_speed_rad_s
    if b is not None:
        ps[S_MAH] = b.used_mah
        current = b.current_idle_a + 4.0 * b.current_coefficient_a_per_n1p5 * t_hover**1.5
        ps[S_I] = current
        ps[S_V] = (
            b.open_circuit_v
            - b.discharge_v_per_mah * b.used_mah
            - b.internal_resistance_ohm * current
        )
    else:
        ps[S_V] = m.battery_v_max
    ps[S_VFILT] = _v_ratio(ps[S_V] + pp[P_R] * ps[S_I], m.battery_v_min, m.battery_v_max)
    hover_pwm = _pwm_for_thrust(t_hover, ps[S_V], m)
    ps[S_PWM : S_PWM + 4] = hover_pwm
    ps[S_RING : S_RING + 4 * RING] = hover_pwm

    noise = np.zeros((n_ticks if cfg.imu else 0, 6))
    if cfg.imu:
        ps[S_BIAS : S_BIAS + 3] = rng.standard_normal(3) * cfg.gyro_bias_std_rad_s
        sg = noise_std_per_sample(cfg.gyro_noise_density_rad_s_rthz, control_rate_hz)
        sa = noise_std_per_sample(cfg.accel_noise_density_m_s2_rthz, control_rate_hz)
        noise = rng.standard_normal((n_ticks, 6)) * np.array([sg, sg, sg, sa, sa, sa])
    wind = sample_wind(cfg.wind, dt_c, n_ticks, rng)
    return pp, ps, noise, wind


def _v_ratio(v: float, v_min: float, v_max: float) -> float:
    return min(max(v, v_min), v_max) / v_max


def _pwm_for_thrust(thrust_n: float, v: float, m) -> float:
    """The PWM (µs) at which one rotor gives ``thrust_n`` at ``v`` volts (inverse thrust model)."""
    e = m.thrust_expo
    f = thrust_n / m.ref_thrust_n
    x = f if e == 0.0 else ((e - 1.0) + math.sqrt((1.0 - e) ** 2 + 4.0 * e * f)) / (2.0 * e)
    s = x * m.battery_v_max / v
    return m.pwm_min_us + s * (m.pwm_max_us - m.pwm_min_us) * m.thrust_max_fraction


@njit(cache=True)
def sense_estimate(qpos, qacc, pp, ps, noise, x, xc, imu):
    """Fill ``imu`` (gyro rad/s, specific force m/s², FRD, as the controller receives them) and
    ``xc`` (the state the controller sees) from the true state ``x`` (φ, θ, ψ, p, q, r, φ̇, θ̇, ψ̇)."""
    # Specific force: the acceleration less gravity ((0, 0, -g) in MuJoCo's world), in FRD.
    fx, fy, fz = mj_world_to_paper_body(qpos[3], qpos[4], qpos[5], qpos[6], qacc[0], qacc[1],
                                        qacc[2] + params.GRAVITY_M_S2)  # fmt: skip
    if pp[P_IMU] == 0.0:
        imu[0], imu[1], imu[2], imu[3], imu[4], imu[5] = x[3], x[4], x[5], fx, fy, fz
        for k in range(9):
            xc[k] = x[k]
        return
    raw = (x[3] + ps[S_BIAS] + noise[0], x[4] + ps[S_BIAS + 1] + noise[1],
           x[5] + ps[S_BIAS + 2] + noise[2],
           fx + noise[3], fy + noise[4], fz + noise[5])  # fmt: skip
    kg = pp[P_GYRO_K : P_GYRO_K + 5]
    ka = pp[P_ACCEL_K : P_ACCEL_K + 5]
    if ps[S_STARTED] == 0.0:
        for k in range(3):
            biquad_prime(raw[k], kg, ps, S_GYRO_Z + 2 * k)
            biquad_prime(raw[3 + k], ka, ps, S_ACCEL_Z + 2 * k)
            ps[S_EST + k] = x[k]
    for k in range(3):
        imu[k] = biquad_step(raw[k], kg, ps, S_GYRO_Z + 2 * k)
        imu[3 + k] = biquad_step(raw[3 + k], ka, ps, S_ACCEL_Z + 2 * k)
    ps[S_STARTED] = 1.0
    if pp[P_ESTIMATOR] == 0.0:
        for k in range(3):
            xc[k] = x[k]
    else:
        est = ps[S_EST : S_EST + 3]
        # GNSS-aided gravity: the vehicle's own acceleration, rotated with the estimate.
        an, ae, ad = mj_to_paper_vec(qacc[0], qacc[1], qacc[2])
        bx, by, bz = ned_to_body(est[0], est[1], est[2], an, ae, ad)
        complementary_step(est, ps[S_BIAS_EST : S_BIAS_EST + 3], imu[0], imu[1], imu[2],
                           imu[3] - bx, imu[4] - by, imu[5] - bz, x[2], pp[P_KP], pp[P_KI],
                           pp[P_DT_C])  # fmt: skip
        for k in range(3):
            xc[k] = est[k]
    for k in range(3):
        xc[3 + k] = imu[k] - (ps[S_BIAS_EST + k] if pp[P_ESTIMATOR] != 0.0 else 0.0)
    dphi, dtheta, dpsi = body_rates_to_euler_rates(xc[0], xc[1], xc[3], xc[4], xc[5])
    xc[6], xc[7], xc[8] = dphi, dtheta, dpsi


@njit(cache=True)
def allocate_firmware(tau_r, tau_p, tau_y, thrust, pp, ps, pwm) -> float:
    """The firmware's mixer and thrust curve: torques and thrust to PWM (``pwm``, µs); returns 1
    where a limit acted. Also updates the firmware's filtered battery voltage."""
    v_meas = ps[S_V] + pp[P_R] * ps[S_I]  # the firmware's resting-voltage estimate
    v_ratio = min(max(v_meas, pp[P_VMIN]), pp[P_VMAX]) / pp[P_VMAX]
    ps[S_VFILT] += pp[P_VFILT_ALPHA] * (v_ratio - ps[S_VFILT])
    limited = firmware_mix(tau_r, tau_p, tau_y, thrust, ps[S_VFILT], pp[P_ARM], pp[P_C],
                           pp[P_PWM_MIN], pp[P_PWM_MAX], pp[P_EXPO], pp[P_SMAX], pp[P_FREF],
                           pp[P_YAW_HEADROOM], pwm)  # fmt: skip
    for k in range(4):
        ps[S_PWM + k] = pwm[k]
    return limited


@njit(cache=True)
def actuate(qpos, qvel, pp, ps, wind, dist, ctrl, qfrc):
    """One physics step of the plant: thrust into ``ctrl`` (N per rotor; MuJoCo adds c T about
    each rotor's axis), drag, flapping, spin-up torque and ``dist`` into ``qfrc``."""
    yaw_spin = 0.0
    speed_sum = 0.0
    if pp[P_FIRMWARE] != 0.0:
        pos = int(ps[S_RING_POS])
        for k in range(4):
            ps[S_RING + 4 * pos + k] = ps[S_PWM + k]
        back = (pos - int(pp[P_LATENCY])) % RING
        ps[S_RING_POS] = (pos + 1) % RING
        v = ps[S_V]
        total_32 = 0.0
        for k in range(4):
            pwm = ps[S_RING + 4 * back + k]
            target = thrust_from_pwm(pwm, v, pp[P_PWM_MIN], pp[P_PWM_MAX], pp[P_EXPO],
                                     pp[P_SMAX], pp[P_VMAX], pp[P_FREF])  # fmt: skip
            t = lag_step(ps[S_THRUST + k], target, pp[P_LAG_ALPHA])
            ps[S_THRUST + k] = t
            ctrl[k] = t
            omega = pp[P_OMEGA_HOVER] * math.sqrt(max(t, 0.0) / pp[P_T_HOVER])
            # Reaction of the motor accelerating its rotor: CCW rotors (1, 2) yaw the body
            # clockwise from above (+ψ about z-down), CW rotors (3, 4) the other way.
            sign = 1.0 if k < 2 else -1.0
            yaw_spin += sign * pp[P_ROTOR_I] * (omega - ps[S_OMEGA + k]) / pp[P_DT_P]
            ps[S_OMEGA + k] = omega
            speed_sum += omega
            total_32 += t * math.sqrt(t) if t > 0.0 else 0.0
        if pp[P_BATTERY] != 0.0:
            current = pp[P_I_IDLE] + pp[P_K_CURRENT] * total_32
            ps[S_I] = current
            ps[S_MAH] += current * pp[P_DT_P] / 3.6
            ps[S_V] = pp[P_V0] - pp[P_KDIS] * ps[S_MAH] - pp[P_R] * current
    else:
        speed_sum = 4.0 * pp[P_OMEGA_HOVER]
    s = 0.25 * speed_sum / pp[P_OMEGA_HOVER]
    qw, qx, qy, qz = qpos[3], qpos[4], qpos[5], qpos[6]
    wx, wy, wz = mj_to_paper_vec(wind[0], wind[1], wind[2])  # NED -> MuJoCo world
    vx, vy, _ = mj_world_to_paper_body(qw, qx, qy, qz, qvel[0] - wx, qvel[1] - wy, qvel[2] - wz)
    fx, fy, fz = drag_force(pp[P_K_DRAG], s, vx, vy)
    mx, my, mz = flapping_moment(pp[P_K_FLAP], s, vx, vy)
    qfrc[0], qfrc[1], qfrc[2] = paper_body_to_mj_world(qw, qx, qy, qz, fx, fy, fz)
    # The free joint's rotational forces are in the body frame (FLU): FRD -> FLU only.
    qfrc[3], qfrc[4], qfrc[5] = mj_to_paper_vec(dist[0] + mx, dist[1] + my, dist[2] + mz + yaw_spin)
