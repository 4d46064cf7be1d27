"""Fit 5: sensor noise in flight."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .entries import Calibration, Entry
from .signals import RATE_IMU
from .stats import _bootstrap_std, _Design
from .windows import CALM_WINDOW_S, LOITER_WINDOW_S, Records, _segments

BUTTERWORTH_2_ENBW = 1.1107  # equivalent noise bandwidth of a 2-pole Butterworth, x cutoff
TREND_SAMPLES = 21  # centered moving average, 0.42 s at 50 Hz: the trend removed before noise


def _fmt(x: float) -> str:
    return f"{x:.3g}"


def fit_noise(records: Records, gyro_filter_hz: float, accel_filter_hz: float) -> Calibration:
    """White-noise densities from the calm hover: σ of the residual about a 0.42 s trend.

    S = σ² / (1.1107 f_c), one-sided, so √S is in units/√Hz; σ² is scaled by N/(N-1) because
    subtracting an N-sample centered mean takes 1/N of white noise's variance with it.
    """
    (seg,) = _segments(records, (LOITER_WINDOW_S,))
    lo, hi = CALM_WINDOW_S
    imu = seg[RATE_IMU]
    keep = (imu["t_s"] >= lo) & (imu["t_s"] <= hi)
    t = imu["t_s"][keep]
    k = TREND_SAMPLES
    kernel = np.ones(k) / k
    half = k // 2
    tc = t[half:-half]
    design = _Design.of([(tc, 0)])
    att = seg["ATT"]
    ka = (att["t_s"] >= lo) & (att["t_s"] <= hi)
    calm = (
        f"ATT roll {np.ptp(att['Roll'][ka]):.1f} deg and pitch {np.ptp(att['Pitch'][ka]):.1f} "
        "deg peak to peak"
    )
    e: dict[str, Entry] = {}
    detail: dict[str, Any] = {"t": t, "tc": tc, "calm": calm}
    for kind, cols, fc, unit, name in (
        ("gyro", ("GyrX", "GyrY", "GyrZ"), gyro_filter_hz, "rad/s/sqrt(Hz)", "rad_s_rthz"),
        ("accel", ("AccX", "AccY", "AccZ"), accel_filter_hz, "m/s^2/sqrt(Hz)", "m_s2_rthz"),
    ):
        raw = np.stack([imu[c][keep] for c in cols], axis=-1)
        trend = np.stack([np.convolve(raw[:, i], kernel, "valid") for i in range(3)], -1)
        resid = raw[half:-half] - trend
        enbw = BUTTERWORTH_2_ENBW * fc

        def estimate(w: np.ndarray | None, resid=resid, enbw=enbw) -> np.ndarray:
            ww = np.ones(len(resid)) if w is None else w
            var = np.average(resid**2, axis=0, weights=ww) * k / (k - 1)
            dens = np.sqrt(var / enbw)
            return np.append(dens, dens.mean())

        dens = estimate(None)
        # With only 4 blocks the bootstrap can understate the error; never report less than
        # the white-noise value, σ(√S) = √S / √(2 n) per axis (/√3 more for the axis mean).
        white = dens / np.sqrt(2.0 * len(resid)) * np.array([1.0, 1.0, 1.0, 1.0 / math.sqrt(3.0)])
        sd = np.maximum(_bootstrap_std(estimate, design), white)
        sigma = np.sqrt(np.mean(resid**2, axis=0) * k / (k - 1))
        method = (
            f"IMU3 {kind} in the calm hover {lo:g}-{hi:g} s: σ of the residual about a centered "
            f"{k}-sample (0.42 s) moving average, √(σ² / (1.1107 x {fc:g} Hz)); mean over axes; "
            "std: block bootstrap or the white-noise error, the larger"
        )
        quality = (
            f"σ {', '.join(_fmt(s) for s in sigma)} (x, y, z); {calm}; vibration plus sensor "
            f"noise in flight; {design.n_blocks} blocks"
        )
        e[f"{kind}_noise_density_{name}"] = Entry(
            float(dens[3]), unit, method, quality, float(sd[3]), (CALM_WINDOW_S,)
        )
        for i, ax in enumerate("xyz"):
            e[f"{kind}_noise_density_{ax}_{name}"] = Entry(
                float(dens[i]),
                unit,
                f"as {kind}_noise_density_{name}, {ax} axis only",
                f"σ {_fmt(sigma[i])}",
                float(sd[i]),
                (CALM_WINDOW_S,),
            )
        detail[kind] = {"raw": raw, "trend": trend, "resid": resid, "sigma": sigma}
    return Calibration(e, {"noise": detail})
