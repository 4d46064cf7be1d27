"""The thrust model, the Quad-X body torques, and fit 1: the thrust scale.

:class:`ThrustModel` is the inverse of the firmware's thrust curve and voltage scaling, with its
numbers from the log's PARM records; :func:`fit_thrust` fits its scale F_ref.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..params import ARM_LENGTH_M, GRAVITY_M_S2, MASS_KG, YAW_COEFFICIENT_M
from .entries import Calibration, Entry
from .signals import IMUS, RATE_IMU, _accel, _interp, _interp_pwm, _rotation, _volt
from .stats import _block_r2, _bootstrap_std, _Design, _r2, _rms
from .windows import LOG171_WINDOWS, Records, Windows, _segments

ARM_HALF_M = ARM_LENGTH_M / math.sqrt(2.0)  # a = l/√2, the X frame's rotor offset per axis


@dataclass(frozen=True)
class ThrustModel:
    """T = F_ref ((1 - e) x + e x²), x = clip(r, 0, 1/s_max) V / V_max, from the PARMs."""

    pwm_min_us: float
    pwm_max_us: float
    expo: float
    s_max: float
    v_max: float

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> ThrustModel:
        rc_min, rc_max = params["RC3_MIN"], params["RC3_MAX"]
        return cls(
            pwm_min_us=rc_min + params["THR_MIN"] * (rc_max - rc_min) / 1000.0,
            pwm_max_us=rc_max,
            expo=params["MOT_THST_EXPO"],
            s_max=params["MOT_THST_MAX"],
            v_max=params["MOT_THST_BAT_MAX"],
        )

    @property
    def pwm_top_us(self) -> float:
        """The firmware's top PWM: full thrust (throttle ratio 1) after MOT_THST_MAX."""
        return self.pwm_min_us + self.s_max * (self.pwm_max_us - self.pwm_min_us)

    def shape(self, pwm: np.ndarray, volt: np.ndarray) -> np.ndarray:
        """T / F_ref for PWM (µs) at battery voltage ``volt`` (V), broadcast."""
        r = (np.asarray(pwm, float) - self.pwm_min_us) / (
            (self.pwm_max_us - self.pwm_min_us) * self.s_max
        )
        x = np.clip(r, 0.0, 1.0 / self.s_max) * np.asarray(volt, float) / self.v_max
        return (1.0 - self.expo) * x + self.expo * x * x

    def pwm_for(self, thrust_n: np.ndarray, volt: np.ndarray, f_ref: float) -> np.ndarray:
        """The PWM giving ``thrust_n`` (the model's inverse; for synthetic data and checks)."""
        e = self.expo
        y = np.asarray(thrust_n, float) / f_ref
        x = ((e - 1.0) + np.sqrt((1.0 - e) ** 2 + 4.0 * e * y)) / (2.0 * e)
        r = x * self.v_max / np.asarray(volt, float)
        return self.pwm_min_us + r * (self.pwm_max_us - self.pwm_min_us) * self.s_max


def body_torques(thrust_n: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) torques (N m, FRD) from rotor thrusts (..., 4) of the Quad-X."""
    t1, t2, t3, t4 = np.moveaxis(np.asarray(thrust_n, float), -1, 0)
    return np.stack(
        (
            ARM_HALF_M * (t2 + t3 - t1 - t4),
            ARM_HALF_M * (t1 + t3 - t2 - t4),
            YAW_COEFFICIENT_M * (t1 + t2 - t3 - t4),
        ),
        axis=-1,
    )


def fit_thrust(
    records: Records,
    model: ThrustModel,
    mass_kg: float = MASS_KG,
    windows: Windows = LOG171_WINDOWS,
) -> Calibration:
    """F_ref from m (-f_z) = F_ref Σ_i g(x_i) on the Loiter window.

    f is the mean of the three IMUs' accelerometers with its z axis referenced to gravity on the
    same window: airborne for 64 s with no net vertical acceleration, the mean NED specific force
    must be -g, and the raw accelerometers read a few per cent low (see the report).
    """
    (seg,) = _segments(records, (windows.loiter,), windows)
    t, acc = _accel(seg)
    rot = _rotation(seg, t)
    f_down = np.einsum("nj,nj->n", rot[:, 2, :], acc)  # NED z of the specific force
    shape = model.shape(_interp_pwm(seg, t), _volt(seg, t)[:, None]).sum(axis=-1)
    design = _Design.of([(t, 0)])

    def estimate(w: np.ndarray | None) -> np.ndarray:
        ww = np.ones_like(t) if w is None else w
        scale = GRAVITY_M_S2 / (-np.average(f_down, weights=ww))
        y = mass_kg * (-acc[:, 2]) * scale
        f_ref = np.sum(ww * shape * y) / np.sum(ww * shape * shape)
        f_raw = np.sum(ww * shape * mass_kg * -acc[:, 2]) / np.sum(ww * shape * shape)
        return np.array([f_ref, scale, f_raw])

    f_ref, scale, f_raw = estimate(None)
    f_ref_sd, scale_sd, _ = _bootstrap_std(estimate, design)
    y = mass_kg * (-acc[:, 2]) * scale
    resid = y - f_ref * shape
    r2, rms = _r2(y, f_ref * shape), _rms(resid)
    # 1 s means: the thrust model against the accelerometer without the vibration.
    r2_1s = _block_r2(design, y, f_ref * shape)
    # An affine fit's slope: how much of the model's thrust swing the accelerometer sees.
    affine_slope = float(np.polyfit(shape, y, 1)[0])

    pwm = _interp_pwm(seg, t)
    volt = _volt(seg, t)
    hover_pwm = float(np.median(pwm))
    order = np.argsort(pwm.ravel(), kind="stable")
    pwm_reps = np.array([_weighted_median(pwm, np.repeat(w, 4), order) for w in design.weights()])
    mean_v = float(np.mean(volt))
    top = float(model.shape(model.pwm_top_us, mean_v))
    win = (windows.loiter,)
    quality = (
        f"R² {r2:.2f} on 50 Hz samples ({r2_1s:.2f} on 1 s means), RMS residual {rms:.2f} N, "
        f"n {len(t)}, {design.n_blocks} blocks; measured thrust swings are "
        f"{affine_slope / f_ref:.2f} x the model's (affine slope {affine_slope:.2f} N): the "
        "mean level is identified, the curve's shape (MOT_THST_EXPO) is not"
    )
    e = {
        "rotor_ref_thrust_n": Entry(
            f_ref,
            "N",
            "LS of m(-f_z) = F_ref Σ g(x_i), f = mean of IMU, IMU2, IMU3 accel (z scaled to "
            "gravity on the window), RCOU and CURR.Volt interpolated to IMU times",
            quality,
            f_ref_sd,
            win,
        ),
        "accel_z_gravity_scale": Entry(
            scale,
            "1",
            "g / mean(-f_down): the mean NED specific force on the airborne Loiter window must "
            "be -g; applied to f_z before the F_ref fit",
            f"raw F_ref would be {f_raw:.3f} N; raw accelerometers read {100 * (1 - 1 / scale):.1f}"
            " % low",
            scale_sd,
            win,
        ),
        "hover_thrust_per_rotor_n": Entry(
            mass_kg * GRAVITY_M_S2 / 4.0,
            "N",
            f"derived: m g / 4 with the input mass m = {mass_kg} kg (not a fit)",
            "exact given m; the log fixes F_ref / m only",
            0.0,
        ),
        "hover_pwm_us": Entry(
            hover_pwm,
            "us",
            "median RCOU Ch1..Ch4 over the Loiter window (all four motors)",
            f"per motor medians {', '.join(f'{v:.0f}' for v in np.median(pwm, axis=0))} us",
            float(np.std(pwm_reps, ddof=1)),
            win,
        ),
        "max_thrust_per_rotor_n": Entry(
            f_ref * top,
            "N",
            f"F_ref g(x) at the firmware's top PWM {model.pwm_top_us:.0f} us (MOT_THST_MAX) and "
            f"the window's mean voltage {mean_v:.2f} V",
            f"scales with F_ref; {f_ref * top * 4 / (mass_kg * GRAVITY_M_S2):.2f} x hover thrust",
            f_ref_sd * top,
            win,
        ),
    }
    detail = {
        "t": t,
        "y": y,
        "fit": f_ref * shape,
        "f_raw": f_raw,
        "mean_volt": mean_v,
        "r2_1s": r2_1s,
        "affine_slope": affine_slope,
        "r2": r2,
        "rms": rms,
        "imu_scales": _imu_gravity_scales(seg, rot),
    }
    return Calibration(e, {"thrust": detail})


def _imu_gravity_scales(seg: Mapping, rot: np.ndarray) -> dict[str, float]:
    t = seg[RATE_IMU]["t_s"]
    out = {}
    for k in IMUS:
        acc = np.stack([_interp(seg, k, c, t) for c in ("AccX", "AccY", "AccZ")], axis=-1)
        out[k] = float(GRAVITY_M_S2 / -np.mean(np.einsum("nj,nj->n", rot[:, 2, :], acc)))
    return out


def _weighted_median(x: np.ndarray, w: np.ndarray, order: np.ndarray) -> float:
    x = np.asarray(x).ravel()
    cw = np.cumsum(w.ravel()[order])
    return float(x[order][np.searchsorted(cw, 0.5 * cw[-1])])
