"""Fit 8: the aiding sensors the estimator fuses, GNSS velocity and the compass heading.

Both are white-noise levels per sample, from the residual about a local quadratic over
``SMOOTH_SAMPLES`` samples (the vehicle's motion over 0.8 s of GNSS and 0.4 s of compass is
smooth; what is left is the sensor's). For white noise of σ the residual's variance is
σ² (1 - w₀), w₀ the fit's centre weight, which the estimates divide out. The compass heading is
the MAG field tilt-compensated with ATT's roll and pitch, against ATT's yaw (EKF output): the
constant difference is the declination the firmware adds (COMPASS_AUTODEC), reported, and its
slow part (heading-dependent deviation, the EKF's own smoothing) is not white and not modelled.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..validation import flightlog
from .entries import Calibration, Entry
from .noise import SMOOTH_SAMPLES, _smoother
from .stats import _bootstrap_std, _Design
from .windows import FIT_WINDOWS_S, Records, _segments

# The compass is used for the heading only up to this tilt: beyond it (the ACRO flip) the
# tilt compensation's errors, not the sensor's, dominate.
MAX_TILT_RAD = np.radians(30.0)


def _white_residual(x: np.ndarray) -> np.ndarray:
    """The residual about the local quadratic, scaled so its variance is white noise's σ²,
    on the samples' own times (NaN at the ends)."""
    w = _smoother()
    h = SMOOTH_SAMPLES // 2
    out = np.full(len(x), np.nan)
    if len(x) > 2 * h:
        out[h:-h] = (x[h:-h] - np.convolve(x, w[::-1], "valid")) / np.sqrt(1.0 - w[h])
    return out


def _gnss_rows(seg: Mapping) -> tuple[np.ndarray, np.ndarray]:
    """GPS boot times and the white residuals of its north and east velocity (N, 2), m/s."""
    g = seg["GPS"]
    crs = np.radians(g["GCrs"])
    v = np.stack([g["Spd"] * np.cos(crs), g["Spd"] * np.sin(crs)], axis=-1)
    return g["t_s"], np.stack([_white_residual(v[:, i]) for i in range(2)], axis=-1)


def magnetic_heading(seg: Mapping) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """MAG times, the tilt-compensated heading of the body-frame field (rad, from magnetic
    north) and a mask of the samples tilted less than :data:`MAX_TILT_RAD`."""
    m, a = seg["MAG"], seg["ATT"]
    t = m["t_s"]
    phi = np.radians(np.interp(t, a["t_s"], a["Roll"]))
    theta = np.radians(np.interp(t, a["t_s"], a["Pitch"]))
    mx, my, mz = m["MagX"], m["MagY"], m["MagZ"]
    # The field rotated into the level frame (FRD body to heading frame: Rx(φ) then Ry(θ)).
    hx = mx * np.cos(theta) + (my * np.sin(phi) + mz * np.cos(phi)) * np.sin(theta)
    hy = my * np.cos(phi) - mz * np.sin(phi)
    level = (np.abs(phi) < MAX_TILT_RAD) & (np.abs(theta) < MAX_TILT_RAD)
    return t, np.arctan2(-hy, hx), level


def _compass_rows(seg: Mapping) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """MAG times (level ones), heading - EKF yaw (rad, wrapped) and its white residual."""
    t, psi, level = magnetic_heading(seg)
    a = seg["ATT"]
    yaw = np.radians(np.interp(t, a["t_s"], flightlog.unwrap_deg(a["Yaw"])))
    d = np.unwrap(np.angle(np.exp(1j * (psi - yaw))))
    return t[level], d[level], _white_residual(d)[level]


def fit_navigation(records: Records) -> Calibration:
    """GNSS velocity and compass heading noise (white, per sample), their rates, and the
    compass's offset from the EKF's yaw, on both fit windows."""
    segs = _segments(records)
    gn = [_gnss_rows(s) for s in segs]
    cp = [_compass_rows(s) for s in segs]
    tg = np.concatenate([t for t, _ in gn])
    rg = np.concatenate([r for _, r in gn])
    tc = np.concatenate([t for t, _, _ in cp])
    dc = np.concatenate([d for _, d, _ in cp])
    rc = np.concatenate([r for _, _, r in cp])
    dg = _Design.of([(t, w) for w, (t, _) in enumerate(gn)])
    dcd = _Design.of([(t, w) for w, (t, _, _) in enumerate(cp)])
    okg, okc = np.isfinite(rg).all(axis=1), np.isfinite(rc)

    def gnss(w: np.ndarray | None) -> np.ndarray:
        ww = (np.ones(len(tg)) if w is None else w) * okg
        per_axis = np.sqrt(np.average(np.nan_to_num(rg) ** 2, axis=0, weights=ww))
        return np.array([np.sqrt(np.mean(per_axis**2)), *per_axis])

    def compass(w: np.ndarray | None) -> np.ndarray:
        ww = np.ones(len(tc)) if w is None else w
        sigma = np.sqrt(np.average(np.nan_to_num(rc) ** 2, weights=ww * okc))
        offset = np.angle(np.average(np.exp(1j * dc), weights=ww))
        slow = np.sqrt(np.average(np.angle(np.exp(1j * (dc - offset))) ** 2, weights=ww))
        return np.array([sigma, offset, slow])

    g, sg = gnss(None), _bootstrap_std(gnss, dg)
    c, sc = compass(None), _bootstrap_std(compass, dcd)
    rate_g = 1.0 / np.median(np.concatenate([np.diff(t) for t, _ in gn]))
    rate_c = 1.0 / np.median(np.concatenate([np.diff(s["MAG"]["t_s"]) for s in segs]))
    wins = FIT_WINDOWS_S
    resid = f"residual about a local {SMOOTH_SAMPLES}-sample quadratic, / √(1 - w₀)"
    qg = (
        f"north {g[1]:.3g}, east {g[2]:.3g} m/s; n {int(okg.sum())} at {rate_g:.2g} Hz; "
        "manoeuvres leave some motion in it: an upper bound"
    )
    qc = (
        f"n {int(okc.sum())} at {rate_c:.2g} Hz, tilt under 30 deg; the slow part of heading - "
        f"yaw (not modelled) has RMS {np.degrees(c[2]):.1f} deg"
    )
    e = {
        "gnss_velocity_noise_m_s": Entry(
            float(g[0]),
            "m/s",
            f"white σ per GPS sample of the horizontal velocity (Spd, GCrs to N, E), {resid}; "
            "RMS over N and E",
            qg,
            float(sg[0]),
            wins,
        ),
        "gnss_rate_hz": Entry(
            float(rate_g), "Hz", "1 / median interval of GPS records (T, boot ms)", qg, 0.0, wins
        ),
        "compass_heading_noise_rad": Entry(
            float(c[0]),
            "rad",
            "white σ per MAG sample of the tilt-compensated heading (MagX-Z, ATT roll and pitch) "
            f"less ATT yaw, {resid}",
            qc,
            float(sc[0]),
            wins,
        ),
        "compass_heading_offset_rad": Entry(
            float(c[1]),
            "rad",
            "circular mean of heading - ATT yaw: the declination the firmware adds "
            "(COMPASS_AUTODEC)",
            qc,
            float(sc[1]),
            wins,
        ),
        "compass_rate_hz": Entry(
            float(rate_c), "Hz", "1 / median interval of MAG records", qc, 0.0, wins
        ),
    }
    return Calibration(e, {"navigation": {"t_gnss": tg, "r_gnss": rg, "t_mag": tc, "d_mag": dc}})
