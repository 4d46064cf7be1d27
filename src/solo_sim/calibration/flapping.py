"""Fit 8: the blade-flapping (airspeed) moment, from the moment the motors hold against it.

The plant's model (``plant/aero.py`` ``flapping_moment``) is M = k_f s (-v_y, v_x, 0) in FRD,
v the body airspeed in the rotor plane (m/s) and s the mean rotor speed over hover. Flying with
the attitude held, Euler's equation averaged over a 1 s block is

    I Δω/Δt = τ_motors + M + c,

so the motors' roll and pitch torques (from RCOU through the thrust model, as the plant turns
PWM into torque) follow the airspeed: τ_roll = I Δω/Δt + k_f s v_y - c_roll and τ_pitch =
I Δω/Δt - k_f s v_x - c_pitch. One k_f is fitted for both axes by least squares on 1 s means,
with per-axis offsets c (centre-of-mass and thrust-axis offsets) and the per-axis I Δω/Δt term
as a nuisance (the block means are not exactly steady). k_f > 0 is the sign ``aero.py`` uses:
the advancing blade flaps up and tilts the discs away from the relative wind, nose up flying
forward.

Airspeed: the ground velocity EKF1 (VN, VE), minus the mean wind of the drag fit (fit 6),
rotated into the body with the attitude (ATT); the vertical velocity is left out, as the drag
fit leaves it out.

The entry is fitted on the Loiter window; the ACRO window (another flight mode, the rate loop
alone, its own data) is fitted the same way on its own as the second, independent estimate.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..params import GRAVITY_M_S2, MASS_KG
from .entries import Calibration, Entry
from .signals import RATE_IMU, _interp_pwm, _rotation, _volt
from .stats import BLOCK_S, _bootstrap_std, _Design, _r2, _wls
from .thrust import ThrustModel, body_torques
from .windows import ACRO_WINDOW_S, FIT_WINDOWS_S, LOITER_WINDOW_S, Records, Window, _segments


def _block_rows(
    seg: Mapping, window: Window, model: ThrustModel, f_ref: float, wind_ne: tuple[float, float],
    mass_kg: float, torque_scale: tuple[float, float],
) -> dict[str, np.ndarray]:  # fmt: skip
    """Per 1 s block: mean motor torque (n, 2), mean s v_body (n, 2), Δω/Δt (n, 2), block times.

    Blocks shorter than half a block (the window's ragged end) are dropped.
    """
    t = seg["RCOU"]["t_s"]
    thrust = f_ref * model.shape(_interp_pwm(seg, t), _volt(seg, t)[:, None])
    torque = body_torques(thrust)[:, :2] * np.asarray(torque_scale)
    s = np.mean(np.sqrt(np.clip(thrust, 0.0, None) / (mass_kg * GRAVITY_M_S2 / 4.0)), axis=-1)
    ekf = seg["EKF1"]
    vn = np.interp(t, ekf["t_s"], ekf["VN"]) - wind_ne[0]
    ve = np.interp(t, ekf["t_s"], ekf["VE"]) - wind_ne[1]
    # Body airspeed as aero.py takes it: the full attitude, not the yaw alone (tilts of 30 deg
    # change it by 13 %).
    vb = np.einsum("nji,nj->ni", _rotation(seg, t), np.stack([vn, ve, np.zeros_like(t)], -1))
    vx, vy = vb[:, 0], vb[:, 1]
    gyro = seg[RATE_IMU]
    block = np.floor((t - window[0]) / BLOCK_S).astype(int)
    n = np.maximum(np.bincount(block), 1)
    keep = n >= 0.5 * BLOCK_S / np.median(np.diff(t))
    ids = np.flatnonzero(keep)
    lo, hi = window[0] + ids * BLOCK_S, window[0] + (ids + 1) * BLOCK_S
    domega = np.stack(
        [np.interp(hi, gyro["t_s"], gyro[c]) - np.interp(lo, gyro["t_s"], gyro[c])
         for c in ("GyrX", "GyrY")], axis=-1,
    ) / BLOCK_S  # fmt: skip

    def mean(x: np.ndarray) -> np.ndarray:
        return (np.bincount(block, x) / n)[keep]

    return {
        "t": lo + 0.5 * BLOCK_S,
        "torque": np.stack([mean(torque[:, 0]), mean(torque[:, 1])], axis=-1),
        "sv": np.stack([mean(s * vx), mean(s * vy)], axis=-1),
        "domega": domega,
        "speed": np.hypot(vx, vy),
    }


def _design_matrix(rows: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Regressors (2n, 5: k_f, c_roll, c_pitch, I_roll, I_pitch) and torques (2n,), roll then
    pitch per block."""
    nb = len(rows["t"])
    x = np.zeros((nb, 2, 5))
    x[:, 0, 0], x[:, 1, 0] = rows["sv"][:, 1], -rows["sv"][:, 0]
    x[:, 0, 1], x[:, 1, 2] = -1.0, -1.0
    x[:, 0, 3], x[:, 1, 4] = rows["domega"][:, 0], rows["domega"][:, 1]
    return x.reshape(2 * nb, 5), rows["torque"].reshape(2 * nb)


def _fit_window(
    records: Records, window: Window, model: ThrustModel, f_ref: float,
    wind_ne: tuple[float, float], mass_kg: float, torque_scale: tuple[float, float],
) -> dict:  # fmt: skip
    (seg,) = _segments(records, (window,))
    rows = _block_rows(seg, window, model, f_ref, wind_ne, mass_kg, torque_scale)
    x, y = _design_matrix(rows)
    design = _Design.of([(np.repeat(rows["t"], 2), FIT_WINDOWS_S.index(window))])

    def estimate(w: np.ndarray | None) -> np.ndarray:
        return _wls(x, y, w)

    p = estimate(None)
    sd = _bootstrap_std(estimate, design)
    fit = x @ p
    yr, fr = y.reshape(-1, 2), fit.reshape(-1, 2)
    return {
        "p": p,
        "std": sd,
        "r2": _r2(y, fit),
        "r2_axes": (_r2(yr[:, 0], fr[:, 0]), _r2(yr[:, 1], fr[:, 1])),
        "rows": rows,
        "fit": fr,
        "n_blocks": len(rows["t"]),
        "speed_max": float(np.max(rows["speed"])),
    }


def fit_flapping(
    records: Records,
    model: ThrustModel,
    f_ref: float,
    wind_ne: tuple[float, float],
    mass_kg: float = MASS_KG,
    torque_scale: tuple[float, float] = (1.0, 1.0),
) -> Calibration:
    """k_f (N m per m/s) on the Loiter window; the ACRO window's own estimate as the check.

    ``f_ref`` is the thrust fit's scale (fit 1) and ``wind_ne`` the drag fit's mean wind (fit 6),
    (north, east) m/s. ``torque_scale`` (roll, pitch) is the plant's torque per unit of the
    thrust curve's differential torque (1: the curve's own): the moment is in the units of the
    torque model the plant flies.
    """
    args = (model, f_ref, wind_ne, mass_kg, torque_scale)
    loiter = _fit_window(records, LOITER_WINDOW_S, *args)
    acro = _fit_window(records, ACRO_WINDOW_S, *args)
    k, sd = float(loiter["p"][0]), float(loiter["std"][0])
    k2, sd2 = float(acro["p"][0]), float(acro["std"][0])
    gap = abs(k - k2) / np.hypot(sd, sd2)
    quality = (
        f"R² {loiter['r2']:.2f} on 1 s means (roll {loiter['r2_axes'][0]:.2f}, pitch "
        f"{loiter['r2_axes'][1]:.2f}), {loiter['n_blocks']} blocks, airspeed up to "
        f"{loiter['speed_max']:.1f} m/s; second method, the ACRO window alone: "
        f"{k2:.3f} ± {sd2:.3f} (R² {acro['r2']:.2f}, {acro['n_blocks']} blocks), "
        f"{gap:.1f} combined std from this one. Not separable from it: any other moment "
        "linear in the in-plane airspeed (fuselage, rotor-to-rotor inflow); in the units of "
        "the thrust model (scales with F_ref and the curve's slope)"
    )
    method = (
        "LS on 1 s means, roll and pitch rows, of τ_motors = I Δω/Δt ∓ k_f s v_b - c (per-axis "
        "c and I as nuisances); τ from RCOU through the thrust model, v_b = EKF1 (VN, VE) - mean "
        "wind (fit 6) rotated by ATT, s = mean √(T_i / T_hover)"
    )
    e = {
        "flapping_n_m_s_m": Entry(k, "N m s/m", method, quality, sd, (LOITER_WINDOW_S,)),
    }
    return Calibration(e, {"flapping": {"loiter": loiter, "acro": acro, "gap_std": gap}})
