"""Fit 6: rotor drag, mean wind, accelerometer bias."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..params import MASS_KG
from ..validation import flightlog
from .entries import Calibration, Entry
from .signals import EKF_IMUS, IMUS, _accel, _rotation
from .stats import _block_r2, _bootstrap_std, _Design, _r2, _rms, _wls
from .windows import LOG171_WINDOWS, Records, Windows, _segments


def _drag_rows(
    seg: Mapping, imus: tuple[str, ...] = IMUS
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """IMU times, regressors (2N, 5) and specific force (2N,) of the mean of ``imus``: rows x
    then y per sample."""
    t, acc = _accel(seg, imus)
    rot = _rotation(seg, t)
    nt = seg["NTUN"]
    v = np.stack(
        [
            np.interp(t, nt["t_s"], nt["VelX"]) / 100.0,
            np.interp(t, nt["t_s"], nt["VelY"]) / 100.0,
            np.zeros_like(t),
        ],
        axis=-1,
    )
    rt = np.transpose(rot, (0, 2, 1))  # NED to body
    vb = np.einsum("nij,nj->ni", rt, v)
    n = len(t)
    x = np.zeros((n, 2, 5))
    for r in range(2):
        x[:, r, 0] = -vb[:, r]
        x[:, r, 1] = rt[:, r, 0]
        x[:, r, 2] = rt[:, r, 1]
        x[:, r, 3 + r] = 1.0
    return t, x.reshape(2 * n, 5), acc[:, :2].reshape(2 * n)


def fit_drag(
    records: Records, mass_kg: float = MASS_KG, windows: Windows = LOG171_WINDOWS
) -> Calibration:
    """f_b,xy = -κ (Rᵀ v_g)_xy + (Rᵀ β)_xy + bias_xy on the Loiter window, linear LS."""
    (seg,) = _segments(records, (windows.loiter,), windows)
    t, x, y = _drag_rows(seg)
    design = _Design.of([(t, 0)])

    def estimate(w: np.ndarray | None) -> np.ndarray:
        p = _wls(x, y, None if w is None else np.repeat(w, 2))
        kappa = p[0]
        return np.array([kappa * mass_kg, p[1] / kappa, p[2] / kappa, p[3], p[4], kappa])

    est = estimate(None)
    sd = _bootstrap_std(estimate, design)
    p = _wls(x, y)
    fit = x @ p
    resid = y - fit
    r2 = _r2(y, fit)
    rms = _rms(resid)
    rms_xy = np.sqrt(np.mean(resid.reshape(-1, 2) ** 2, axis=0))
    r2_1s = _block_r2(_Design(np.repeat(design.block, 2), design.stratum), y, fit)
    nt = seg["NTUN"]
    speed = np.hypot(nt["VelX"], nt["VelY"]) / 100.0
    yaw = flightlog.unwrap_deg(seg["ATT"]["Yaw"])
    cond = np.linalg.cond(x / np.linalg.norm(x, axis=0))
    win = (windows.loiter,)
    quality = (
        f"R² {r2:.2f} (x and y rows; {r2_1s:.2f} on 1 s means), RMS {rms:.2f} m/s², "
        f"ground speed up to {speed.max():.1f} m/s, yaw span {np.ptp(yaw):.0f} deg, "
        f"condition number {cond:.1f}"
    )
    method_common = "LS of body f_xy (mean of 3 IMUs) = -κ (Rᵀv_g)_xy + (Rᵀβ)_xy + b_xy"
    e = {
        "rotor_drag_n_s_m": Entry(
            float(est[0]),
            "N s/m",
            f"κ m, {method_common}; v_g = NTUN (VelX, VelY, 0), vertical ignored; m = {mass_kg}",
            quality,
            float(sd[0]),
            win,
        ),
        "wind_mean_n_m_s": Entry(
            float(est[1]), "m/s", f"β_N / κ, {method_common}", quality, float(sd[1]), win
        ),
        "wind_mean_e_m_s": Entry(
            float(est[2]), "m/s", f"β_E / κ, {method_common}", quality, float(sd[2]), win
        ),
        "accel_bias_x_m_s2": Entry(
            float(est[3]),
            "m/s^2",
            f"b_x, {method_common}: accelerometer bias plus thrust misalignment",
            quality,
            float(sd[3]),
            win,
        ),
        "accel_bias_y_m_s2": Entry(
            float(est[4]),
            "m/s^2",
            f"b_y, {method_common}: accelerometer bias plus thrust misalignment",
            quality,
            float(sd[4]),
            win,
        ),
        "wind_residual_accel_m_s2": Entry(
            rms,
            "m/s^2",
            "RMS residual of the drag fit (x and y rows): a crude upper bound on gust forcing",
            f"x {rms_xy[0]:.2f}, y {rms_xy[1]:.2f} m/s²; gusts and vibration cannot be told apart",
            float(_bootstrap_std(lambda w: np.array([_w_rms(resid, np.repeat(w, 2))]), design)[0]),
            win,
        ),
    }
    # The accelerometers the EKF blends, alone: their offset tilts its attitude by b / g.
    te, xe, ye = _drag_rows(seg, EKF_IMUS)
    de = _Design.of([(te, 0)])

    def ekf_bias(w: np.ndarray | None) -> np.ndarray:
        return _wls(xe, ye, None if w is None else np.repeat(w, 2))[3:5]

    be, sbe = ekf_bias(None), _bootstrap_std(ekf_bias, de)
    # A thrust-axis tilt instead: a force ∝ thrust (-f_z) in place of the constant.
    _, acc_e = _accel(seg, EKF_IMUS)
    xt = xe.copy().reshape(-1, 2, 5)
    xt[:, 0, 3] = xt[:, 1, 4] = -acc_e[:, 2]
    xt = xt.reshape(-1, 5)
    r2_const, r2_tilt = _r2(ye, xe @ _wls(xe, ye)), _r2(ye, xt @ _wls(xt, ye))
    _, acc_3 = _accel(seg, ("IMU3",))
    spread = "the IMUs' offsets compared in no calm hover (this log has none)"
    if windows.calm is not None:
        lo, hi = windows.calm
        calm = (te >= lo) & (te <= hi)
        spread = (
            f"in the calm hover {lo:g}-{hi:g} s the EKF's IMUs read "
            f"y {np.mean(acc_e[calm, 1]):.2f}, IMU3 {np.mean(acc_3[calm, 1]):.2f} m/s²"
        )
    qe = (
        f"R² {r2_const:.4f} with a constant offset, {r2_tilt:.4f} with a thrust-axis tilt "
        f"(a force ∝ -f_z) in its place: the data cannot tell them apart; {spread}: the IMUs "
        "disagree, which a tilt of the thrust (common to all three) cannot do"
    )
    me = (
        f"b_xy of {method_common}, with the mean of {' and '.join(EKF_IMUS)} only (the "
        "accelerometers EKF1 blends, AP_NavEKF::UpdateStrapdownEquationsNED; it estimates "
        "their z biases only)"
    )
    for i, ax in enumerate("xy"):
        e[f"ekf_accel_bias_{ax}_m_s2"] = Entry(float(be[i]), "m/s^2", me, qe, float(sbe[i]), win)
    detail = {
        "t": t,
        "y": y.reshape(-1, 2),
        "fit": fit.reshape(-1, 2),
        "r2": r2,
        "p": p,
        "yaw_span": float(np.ptp(yaw)),
    }
    return Calibration(e, {"drag": detail})


def _w_rms(r: np.ndarray, w: np.ndarray) -> float:
    return float(np.sqrt(np.average(r**2, weights=w)))
