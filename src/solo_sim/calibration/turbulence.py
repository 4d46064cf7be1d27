"""Fit 9: the turbulence intensity W20, from the moment the firmware had to hold against the air.

Euler's equation gives the external moment the motors met, d = I ω̇ - τ_lag - M_flap - c: the
gyro's angular acceleration times the inertia, less the motors' torque (RCOU through the
thrust model, through the motor lag), less the quasi-static airspeed moment of fit 8 and its
offsets. Its roll and pitch power in BAND_HZ, per 4 s segment (Hann, half overlapping), is
compared with what Dryden turbulence of W20 = 1 m/s puts there through the plant's two paths
(``plant/aero.py``): the airspeed moment of the gusts, k_f s (u, v) (Φ_u and Φ_v averaged, the
heading to the wind varying), and the differential inflow of the air's rotation, 2 k_w s l²
(p_g, q_g) (Φ_p and Φ_q averaged), at each segment's mean airspeed (Taylor's V) and the plant's
altitude. Everything scales as W20², so each segment gives W20 = √(P_measured / P_dryden(1)).

What shares the band and cannot be separated from gusts: the rotors' own unsteady aerodynamics
and wake recirculation, ESC and motor thrust jitter, model errors of the inertia, lag and
thrust curve, and the pilot's manoeuvres where they are not explained by I ω̇ (the quasi-static
flapping fit leaves its residual here). Each segment's W20 is therefore an upper bound; the
entry is the median over the Loiter window's segments (robust to the manoeuvring ones), with a
bootstrap over segments for its std, and the segments at least half inside the calm hover
(``CALM_WINDOW_S``) are the second estimate.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..params import ARM_LENGTH_M, GRAVITY_M_S2, MASS_KG
from ..plant.aero import gust_span_m
from ..plant.wind import WindConfig, dryden_psd, dryden_rotation_psd
from .entries import Calibration, Entry
from .signals import RATE_IMU, _interp_pwm, _rotation, _volt
from .stats import BOOTSTRAP_N, SEED
from .thrust import ThrustModel, body_torques
from .windows import CALM_WINDOW_S, LOITER_WINDOW_S, Records, _segments

SEGMENT_S = 4.0
BAND_HZ = (0.5, 4.5)


def _moment_residual(
    seg: Mapping, model: ThrustModel, f_ref: float, wind_ne: tuple[float, float],
    k_flap: float, inertia_kg_m2: tuple[float, float], tau_m_s: tuple[float, float],
    mass_kg: float, torque_scale: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """RCOU times, d (n, 2) N m, s (n,), body airspeed (n,) m/s on one segment of records."""
    t = seg["RCOU"]["t_s"]
    dt = float(np.median(np.diff(t)))
    thrust = f_ref * model.shape(_interp_pwm(seg, t), _volt(seg, t)[:, None])
    torque = body_torques(thrust)[:, :2] * np.asarray(torque_scale)
    a = np.exp(-dt / np.asarray(tau_m_s))  # per axis: first-order lag, one sample late
    lagged = np.empty_like(torque)
    lagged[0] = torque[0]
    for k in range(1, len(t)):
        lagged[k] = a * lagged[k - 1] + (1.0 - a) * torque[k - 1]
    s = np.mean(np.sqrt(np.clip(thrust, 0.0, None) / (mass_kg * GRAVITY_M_S2 / 4.0)), axis=-1)
    ekf = seg["EKF1"]
    vn = np.interp(t, ekf["t_s"], ekf["VN"]) - wind_ne[0]
    ve = np.interp(t, ekf["t_s"], ekf["VE"]) - wind_ne[1]
    v = np.stack([vn, ve, np.zeros_like(t)], -1)
    vb = np.einsum("nji,nj->ni", _rotation(seg, t), v)
    gyro = seg[RATE_IMU]
    omega = np.stack([np.interp(t, gyro["t_s"], gyro[c]) for c in ("GyrX", "GyrY")], -1)
    wdot = np.gradient(omega, t, axis=0)
    flap = np.stack([-k_flap * s * vb[:, 1], k_flap * s * vb[:, 0]], -1)
    d = np.asarray(inertia_kg_m2) * wdot - lagged - flap
    return t, d - d.mean(axis=0), s, np.hypot(vb[:, 0], vb[:, 1])


def _band_powers(t: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per half-overlapping segment: start times, roll + pitch power in BAND_HZ (N m)², and the
    band's frequencies (rad/s) with the Hann window's bin weights, for the prediction."""
    dt = float(np.median(np.diff(t)))
    n = round(SEGMENT_S / dt)
    win = np.hanning(n)
    f = np.fft.rfftfreq(n, dt)
    band = (f >= BAND_HZ[0]) & (f <= BAND_HZ[1])
    starts, powers = [], []
    for i in range(0, len(t) - n + 1, n // 2):
        x = d[i : i + n] - d[i : i + n].mean(axis=0)
        spec = 2.0 * dt * np.abs(np.fft.rfft(win[:, None] * x, axis=0)) ** 2 / np.sum(win**2)
        powers.append(float(np.sum(spec[band]) * (f[1] - f[0])))  # one-sided, per Hz
        starts.append(i)
    return np.array(starts, dtype=int), np.array(powers), 2.0 * np.pi * f[band]


def _dryden_band_power(
    omega: np.ndarray, airspeed_m_s: float, s: float, k_flap: float, k_inflow: float,
    arm_m: float, span_m: float,
) -> float:  # fmt: skip
    """Roll + pitch band power (N m)² of the gust moments at W20 = 1 m/s (one-sided, rad/s)."""
    cfg = WindConfig(turbulence_w20_m_s=1.0, airspeed_m_s=airspeed_m_s)
    lin, rot = dryden_psd(cfg, omega), dryden_rotation_psd(cfg, span_m, omega)
    k_pq = 2.0 * k_inflow * arm_m**2
    per_axis = (k_flap * s) ** 2 * 0.5 * (lin[:, 0] + lin[:, 1])
    per_axis += (k_pq * s) ** 2 * 0.5 * (rot[:, 0] + rot[:, 1])
    return float(2.0 * np.sum(per_axis) * (omega[1] - omega[0]))


def fit_turbulence(
    records: Records,
    model: ThrustModel,
    f_ref: float,
    wind_ne: tuple[float, float],
    k_flap: float,
    inertia_kg_m2: tuple[float, float],
    tau_m_s: tuple[float, float],
    mass_kg: float = MASS_KG,
    arm_m: float = ARM_LENGTH_M,
    torque_scale: tuple[float, float] = (1.0, 1.0),
) -> Calibration:
    """W20 (m/s) on the Loiter window's 4 s segments; the calm hover alone as the check.

    ``k_flap`` is fit 8's airspeed moment (N m s/m), ``inertia_kg_m2`` the roll and pitch
    inertias and ``tau_m_s`` the roll and pitch lags (s); k_w is the plant's
    ``rotor_thrust_per_inflow_n_s_m`` (SOLO_ASSUMED, derived). ``torque_scale`` as in
    :func:`.flapping.fit_flapping`.
    """
    from ..plant.config import SOLO_ASSUMED

    k_inflow = SOLO_ASSUMED["rotor_thrust_per_inflow_n_s_m"][0]
    span = gust_span_m("x", arm_m)
    (seg,) = _segments(records, (LOITER_WINDOW_S,))
    t, d, s, speed = _moment_residual(seg, model, f_ref, wind_ne, k_flap, inertia_kg_m2,
                                      tau_m_s, mass_kg, torque_scale)  # fmt: skip
    starts, powers, omega = _band_powers(t, d)
    n = round(SEGMENT_S / float(np.median(np.diff(t))))
    pred = np.array([
        _dryden_band_power(omega, float(np.mean(speed[i : i + n])), float(np.mean(s[i : i + n])),
                           k_flap, k_inflow, arm_m, span)
        for i in starts
    ])  # fmt: skip
    w20 = np.sqrt(powers / pred)
    est = float(np.median(w20))
    rng = np.random.default_rng(SEED)
    reps = [np.median(rng.choice(w20, size=w20.size)) for _ in range(BOOTSTRAP_N)]
    sd = float(np.std(reps, ddof=1))
    t0 = t[starts]
    calm = (t0 >= CALM_WINDOW_S[0] - SEGMENT_S / 2) & (t0 + SEGMENT_S <= CALM_WINDOW_S[1] + 2.0)
    calm_w20 = float(np.median(w20[calm])) if np.any(calm) else float("nan")
    quality = (
        f"{w20.size} segments of {SEGMENT_S:g} s, per-segment W20 {w20.min():.1f} to "
        f"{w20.max():.1f} m/s (quartiles {np.percentile(w20, 25):.1f}, "
        f"{np.percentile(w20, 75):.1f}); second method, the segments at least half inside the "
        f"calm hover {CALM_WINDOW_S[0]:g}-{CALM_WINDOW_S[1]:g} s: {calm_w20:.1f} m/s. An upper "
        f"bound: the residual moment in {BAND_HZ[0]:g}-{BAND_HZ[1]:g} Hz also holds the rotors' "
        "unsteady aerodynamics and wake, ESC and motor jitter and the model's errors, which "
        "the log cannot tell from gusts; Taylor's hypothesis at hover airspeeds is weak"
    )
    method = (
        "median over 4 s segments of √(P_d / P_Dryden(W20 = 1)): P_d the roll + pitch power in "
        f"{BAND_HZ[0]:g}-{BAND_HZ[1]:g} Hz of d = I ω̇ - lag(τ_motors) - M_flap (Euler's "
        "equation, IMU3 gyro, RCOU through the thrust model and the motor lag, fit 8's k_f), "
        "P_Dryden the same band of k_f s (u, v) and 2 k_w s l² (p_g, q_g) at the segment's "
        "airspeed; std: bootstrap over segments"
    )
    e = {
        "turbulence_w20_m_s": Entry(est, "m/s", method, quality, sd, (LOITER_WINDOW_S,)),
    }
    detail = {"t": t0, "w20": w20, "power": powers, "pred": pred, "calm_w20": calm_w20,
              "band_hz": BAND_HZ, "segment_s": SEGMENT_S}  # fmt: skip
    return Calibration(e, {"turbulence": detail})
