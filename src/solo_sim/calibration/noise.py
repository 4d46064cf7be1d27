"""Fit 5: sensor noise in flight, with the vehicle's motion removed.

The logged IMU values are the sensor's samples (``SENSOR_RATE_HZ``) through the firmware's
2-pole Butterworth, snapshotted at 50 Hz: white noise of one-sided density S reaches the log
with the spectrum S² G(f), G the filter's power response folded onto 0-25 Hz. Real motion sits
below the band the estimates use, so two estimates that each see only the top of the band are
given, per axis:

- spectral (the value): the mean of P(f) / G(f) over ``BAND_HZ``, P the 1 s periodograms;
- residual: the variance of the residual about a local quadratic fit (``SMOOTH_SAMPLES``),
  divided by ∫ G(f) |1 - A(f)|² df, A the fit's frequency response.

A moving-average trend (the previous method) leaves everything above about 2 Hz to the noise,
and there the hover's own corrections are: it counted them as noise.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..plant.imu import biquad_coefficients
from .entries import Calibration, Entry
from .signals import RATE_IMU
from .stats import _bootstrap_std, _Design
from .windows import CALM_WINDOW_S, LOITER_WINDOW_S, Records, _segments

LOG_RATE_HZ = 50.0  # IMU snapshots in the log
# Assumed: the Pixhawk's MPU-6000 is read at 1 kHz (AP_InertialSensor_MPU6000, the rate its
# LowPassFilter2p is set up for); the folding sum barely depends on it above 400 Hz.
SENSOR_RATE_HZ = 1000.0
# Above the calm hover's attitude motion (its gyro spectrum falls to a floor by 18 Hz), below
# the 25 Hz Nyquist frequency of the snapshots.
BAND_HZ = (18.0, 24.0)
SMOOTH_SAMPLES = 5  # local quadratic over 0.1 s: the residual keeps mostly f > 8 Hz
BLOCK_SAMPLES = 50  # 1 s periodograms, the bootstrap's blocks


def folded_response(f: np.ndarray, cutoff_hz: float, log_rate_hz: float = LOG_RATE_HZ,
                    sensor_rate_hz: float = SENSOR_RATE_HZ) -> np.ndarray:  # fmt: skip
    """G(f): the power response of the firmware's biquad at the sensor's rate, summed over
    every frequency that the snapshots at ``log_rate_hz`` fold onto ``f`` (0 <= f <= half)."""
    b0, b1, b2, a1, a2 = biquad_coefficients(cutoff_hz, sensor_rate_hz)
    half = sensor_rate_hz / 2.0
    k = np.arange(0, math.ceil(half / log_rate_hz) + 1)
    alias = np.concatenate([f[:, None] + k * log_rate_hz, k[1:] * log_rate_hz - f[:, None]], 1)
    z = np.exp(-2j * np.pi * alias / sensor_rate_hz)
    h = (b0 + b1 * z + b2 * z * z) / (1.0 + a1 * z + a2 * z * z)
    return np.sum(np.where(alias <= half, np.abs(h) ** 2, 0.0), axis=1)


def _smoother() -> np.ndarray:
    """The centre weights of a least-squares quadratic over ``SMOOTH_SAMPLES`` samples."""
    h = SMOOTH_SAMPLES // 2
    x = np.arange(-h, h + 1, dtype=float)
    v = np.stack([np.ones_like(x), x, x * x], axis=-1)
    return np.linalg.pinv(v)[0]


def _residual_gain(cutoff_hz: float) -> float:
    """∫ G(f) |1 - A(f)|² df over 0-25 Hz: the residual's variance per unit S²."""
    f = np.linspace(0.0, LOG_RATE_HZ / 2.0, 2001)
    w = _smoother()
    h = SMOOTH_SAMPLES // 2
    a = np.sum(w[:, None] * np.exp(-2j * np.pi * np.outer(np.arange(-h, h + 1), f)
                                   / LOG_RATE_HZ), axis=0)  # fmt: skip
    y = folded_response(f, cutoff_hz) * np.abs(1.0 - a) ** 2
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(f)))


def densities(x: np.ndarray, cutoff_hz: float) -> dict[str, Any]:
    """Per-axis density estimates of the 50 Hz samples ``x`` (N, axes) of one stretch.

    Returns ``spectral`` and ``residual`` (units/√Hz, per axis), the per-block ingredients
    ``p_block`` (blocks, axes) and ``r2_block`` (blocks, axes) for a bootstrap, ``smooth``
    (the fitted motion, N - 4 samples, centred) and ``dof`` (the spectral estimate's χ² degrees
    of freedom per axis).
    """
    n_blk = len(x) // BLOCK_SAMPLES
    if n_blk < 1:
        raise ValueError(f"need at least {BLOCK_SAMPLES} samples, got {len(x)}")
    f = np.fft.rfftfreq(BLOCK_SAMPLES, 1.0 / LOG_RATE_HZ)
    band = (f >= BAND_HZ[0]) & (f <= BAND_HZ[1])
    g = folded_response(f[band], cutoff_hz)
    win = np.hanning(BLOCK_SAMPLES)
    blocks = x[: n_blk * BLOCK_SAMPLES].reshape(n_blk, BLOCK_SAMPLES, -1)
    blocks = blocks - blocks.mean(axis=1, keepdims=True)
    spec = np.fft.rfft(blocks * win[None, :, None], axis=1)
    p = 2.0 * np.abs(spec) ** 2 / (LOG_RATE_HZ * np.sum(win**2))
    p_block = np.mean(p[:, band, :] / g[None, :, None], axis=1)
    w = _smoother()
    smooth = np.stack([np.convolve(x[:, i], w[::-1], "valid") for i in range(x.shape[1])], -1)
    h = SMOOTH_SAMPLES // 2
    r = np.full(x.shape, np.nan)  # on the samples' own times, so the blocks line up
    r[h:-h] = x[h:-h] - smooth
    r2_block = np.nanmean(r[: n_blk * BLOCK_SAMPLES].reshape(blocks.shape) ** 2, axis=1)
    gain = _residual_gain(cutoff_hz)
    return {
        "spectral": np.sqrt(p_block.mean(axis=0)),
        "residual": np.sqrt(r2_block.mean(axis=0) / gain),
        "p_block": p_block,
        "r2_block": r2_block / gain,
        "smooth": smooth,
        "dof": 2.0 * n_blk * int(band.sum()),
    }


def fit_noise(records: Records, gyro_filter_hz: float, accel_filter_hz: float) -> Calibration:
    """White-noise densities (one-sided, units/√Hz) of the IMU3 gyro and accelerometer in the
    calm hover, spectral and residual estimates (module docstring); the value is spectral."""
    (seg,) = _segments(records, (LOITER_WINDOW_S,))
    lo, hi = CALM_WINDOW_S
    imu = seg[RATE_IMU]
    keep = (imu["t_s"] >= lo) & (imu["t_s"] <= hi)
    t = imu["t_s"][keep]
    h = SMOOTH_SAMPLES // 2
    n_blk = len(t) // BLOCK_SAMPLES
    # One bootstrap row per 1 s block: each block's periodogram and residual variance.
    design = _Design.of([(t[: n_blk * BLOCK_SAMPLES : BLOCK_SAMPLES], 0)])
    att = seg["ATT"]
    ka = (att["t_s"] >= lo) & (att["t_s"] <= hi)
    calm = (
        f"ATT roll {np.ptp(att['Roll'][ka]):.1f} deg and pitch {np.ptp(att['Pitch'][ka]):.1f} "
        "deg peak to peak"
    )
    e: dict[str, Entry] = {}
    detail: dict[str, Any] = {"t": t, "tc": t[h:-h], "calm": calm}
    for kind, cols, fc, unit, name in (
        ("gyro", ("GyrX", "GyrY", "GyrZ"), gyro_filter_hz, "rad/s/sqrt(Hz)", "rad_s_rthz"),
        ("accel", ("AccX", "AccY", "AccZ"), accel_filter_hz, "m/s^2/sqrt(Hz)", "m_s2_rthz"),
    ):
        raw = np.stack([imu[c][keep] for c in cols], axis=-1)
        d = densities(raw, fc)

        def estimate(w: np.ndarray | None, d=d) -> np.ndarray:
            ww = np.ones(len(d["p_block"])) if w is None else w
            s = np.sqrt(np.average(d["p_block"], axis=0, weights=ww))
            r = np.sqrt(np.average(d["r2_block"], axis=0, weights=ww))
            return np.concatenate([s, [s.mean()], r, [r.mean()]])

        est = estimate(None)
        # With few blocks the bootstrap can understate the error; never report less than the
        # χ² value, σ(√S) = √S / √(2 dof) per axis (/√3 more for the axis mean).
        chi2 = est[:4] / np.sqrt(2.0 * d["dof"]) * np.array([1.0, 1.0, 1.0, 1.0 / math.sqrt(3.0)])
        sd_all = _bootstrap_std(estimate, design)
        sd = np.maximum(sd_all[:4], chi2)
        spectral, residual = est[:4], est[4:]
        method = (
            f"IMU3 {kind} in the calm hover {lo:g}-{hi:g} s: mean of P(f) / G(f) over "
            f"{BAND_HZ[0]:g}-{BAND_HZ[1]:g} Hz (1 s Hann periodograms; G the {fc:g} Hz "
            f"Butterworth at {SENSOR_RATE_HZ:g} Hz folded onto the 50 Hz snapshots), above the "
            "vehicle's motion; mean over axes; std: block bootstrap or the χ² error, the larger"
        )
        quality = (
            f"spectral {', '.join(_fmt(s) for s in spectral[:3])} (x, y, z); residual about "
            f"a {SMOOTH_SAMPLES}-sample quadratic {', '.join(_fmt(s) for s in residual[:3])}; "
            f"{calm}; {design.n_blocks} blocks"
        )
        e[f"{kind}_noise_density_{name}"] = Entry(
            float(spectral[3]), unit, method, quality, float(sd[3]), (CALM_WINDOW_S,)
        )
        for i, ax in enumerate("xyz"):
            e[f"{kind}_noise_density_{ax}_{name}"] = Entry(
                float(spectral[i]),
                unit,
                f"as {kind}_noise_density_{name}, {ax} axis only",
                f"residual method {_fmt(residual[i])} ± {_fmt(sd_all[4 + i])}",
                float(sd[i]),
                (CALM_WINDOW_S,),
            )
        sigma = np.std(raw[h:-h] - d["smooth"], axis=0)
        detail[kind] = {
            "raw": raw,
            "trend": d["smooth"],
            "resid": raw[h:-h] - d["smooth"],
            "sigma": sigma,
            "spectral": spectral,
            "residual": residual,
        }
    return Calibration(e, {"noise": detail})


def _fmt(x: float) -> str:
    return f"{x:.3g}"
