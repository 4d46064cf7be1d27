"""Identify the real Solo's plant numbers from its DataFlash log (``solo-sim calibrate``).

:func:`calibrate` reads ``data/solo-flight/log171.bin``, fits the thrust curve's scale, the
actuation lag and effectiveness, the sensor noise, the rotor drag and wind, and the battery, and
writes ``calibration.toml`` (the numbers) and ``calibration.md`` (each fit explained, with a figure
per fit in ``figures/``). ``models/solo_calibration.toml`` is a copy of that TOML file;
:func:`load_calibration` reads it back.

Identification and validation are kept apart structurally: every fit gets its samples from
:func:`fit_samples`, which returns only the samples of one of :data:`FIT_WINDOWS_S` and never one
inside :data:`VALIDATION_WINDOW_S`; nothing else in this module hands a fit any data. The
validation window is used afterwards, by :func:`validate`, to check the fitted models on data they
have not seen; those checks go to the report, never into an entry.

Every fitting function takes ``records`` in the structure :func:`solo_sim.flightlog.read_records`
returns (``{type: {column: array, "t_s": array}}``), so synthetic records test them too. Standard
errors come from a block bootstrap over 1 s blocks (stratified by fit window, fixed seed), which
respects the strong correlation of neighbouring 50 Hz samples.
"""

from __future__ import annotations

import json
import math
import os
import secrets
import time
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import flightlog
from .errors import InputError
from .params import ARM_LENGTH_M, GRAVITY_M_S2, INERTIA_KG_M2, MASS_KG, YAW_COEFFICIENT_M

PathLike = str | os.PathLike[str]
Records = Mapping[str, Mapping[str, np.ndarray]]
Window = tuple[float, float]

# Log seconds (TimeMS / 1000). Loiter, airborne; then ACRO up to just before the ground strike
# at 239.09 s. The Loiter part between them is kept for validation.
FIT_WINDOWS_S: tuple[Window, ...] = ((86.0, 150.0), (217.2, 239.0))
VALIDATION_WINDOW_S: Window = (150.0, 217.2)
LOITER_WINDOW_S, ACRO_WINDOW_S = FIT_WINDOWS_S
# A calm hover inside the Loiter fit window (roll and pitch within about 1 deg, checked from ATT).
CALM_WINDOW_S: Window = (133.0, 137.0)

RECORD_TYPES = ("IMU", "IMU2", "IMU3", "RCOU", "CURR", "ATT", "NTUN")
IMUS = ("IMU", "IMU2", "IMU3")
RATE_IMU = "IMU3"  # the IMU whose gyro the 400 Hz rate loop uses

LOOP_S = 1.0 / 400.0  # ArduCopter 3.3's fast loop on a Pixhawk: one loop of delay
BUTTERWORTH_2_ENBW = 1.1107  # equivalent noise bandwidth of a 2-pole Butterworth, x cutoff
BLOCK_S = 1.0
BOOTSTRAP_N = 400
SEED = 171
TAU_GRID_S = np.round(np.arange(0.0, 0.2 + 1e-9, 0.002), 6)
R2_TOLERANCE = 0.002  # τ_total whose combined R² is within this of the best: the "flat" range
HIGHPASS_SAMPLES = 11  # centered moving average, 0.22 s: removed before the actuation fit
TREND_SAMPLES = 21  # centered moving average, 0.42 s at 50 Hz: the trend removed before noise
ARM_HALF_M = ARM_LENGTH_M / math.sqrt(2.0)  # a = l/√2, the X frame's rotor offset per axis
AXES = ("roll", "pitch", "yaw")
TABLE1_INERTIA = dict(zip(AXES, INERTIA_KG_M2, strict=True))

# The entries the simulator reads: load_calibration requires every one of them.
REQUIRED_ENTRIES = (
    "rotor_ref_thrust_n",
    "hover_thrust_per_rotor_n",
    "hover_pwm_us",
    "max_thrust_per_rotor_n",
    "pwm_min_us",
    "pwm_max_us",
    "thrust_expo",
    "thrust_max_fraction",
    "battery_v_max",
    "battery_v_min",
    "hover_throttle",
    "motor_time_constant_s",
    "delay_total_s",
    "effectiveness_roll_rad_s2_per_n_m",
    "effectiveness_pitch_rad_s2_per_n_m",
    "effectiveness_yaw_rad_s2_per_n_m",
    "inertia_xx_kg_m2",
    "inertia_yy_kg_m2",
    "inertia_zz_kg_m2",
    "gyro_noise_density_rad_s_rthz",
    "accel_noise_density_m_s2_rthz",
    "rotor_drag_n_s_m",
    "wind_mean_n_m_s",
    "wind_mean_e_m_s",
    "accel_bias_x_m_s2",
    "accel_bias_y_m_s2",
    "wind_residual_accel_m_s2",
    "battery_open_circuit_v",
    "battery_internal_resistance_ohm",
    "battery_discharge_v_per_mah",
    "battery_current_idle_a",
    "battery_current_coefficient_a_per_n1p5",
)

GENERATOR = "solo-sim calibrate"


@dataclass(frozen=True)
class Entry:
    """One number of calibration.toml. ``std`` is its standard error (None: a PARM value)."""

    value: float
    unit: str
    method: str
    quality: str
    std: float | None = None
    windows_s: tuple[Window, ...] = ()

    def __post_init__(self) -> None:  # plain floats, whatever numpy scalar was passed
        object.__setattr__(self, "value", float(self.value))
        if self.std is not None:
            object.__setattr__(self, "std", float(self.std))


@dataclass
class Calibration:
    """All entries, plus what the report and its figures need (arrays; not compared)."""

    entries: dict[str, Entry]
    detail: dict[str, Any] = field(default_factory=dict)


# --------------------------------------------------------------------------------------------
# The one door to the data


def fit_samples(records: Records, window: Window) -> dict[str, dict[str, np.ndarray]]:
    """The samples of every timed record type inside one fit window, and nothing else.

    ``window`` must be one of :data:`FIT_WINDOWS_S`; a sample inside the (closed) validation
    window is dropped even if the window overlaps it. Every fit in this module takes its data
    from here, so no validation-window sample can reach a fit.
    """
    if window not in FIT_WINDOWS_S:
        raise ValueError(f"{window} is not a fit window ({FIT_WINDOWS_S})")
    return _select(records, window, exclude=VALIDATION_WINDOW_S)


def validation_samples(records: Records) -> dict[str, dict[str, np.ndarray]]:
    """The samples inside :data:`VALIDATION_WINDOW_S`: for :func:`validate` only."""
    return _select(records, VALIDATION_WINDOW_S, exclude=None)


def _select(records: Records, window: Window, exclude: Window | None) -> dict[str, dict]:
    lo, hi = window
    out: dict[str, dict[str, np.ndarray]] = {}
    for rtype, cols in records.items():
        if "t_s" not in cols:
            continue
        t = np.asarray(cols["t_s"], dtype=float)
        keep = (t >= lo) & (t <= hi)
        if exclude is not None:
            keep &= ~((t >= exclude[0]) & (t <= exclude[1]))
        out[rtype] = {c: np.asarray(v, dtype=float)[keep] for c, v in cols.items()}
    return out


def _segments(records: Records, windows: tuple[Window, ...] = FIT_WINDOWS_S) -> list[dict]:
    return [fit_samples(records, w) for w in windows]


# --------------------------------------------------------------------------------------------
# The thrust model (the inverse of the firmware's thrust curve and voltage scaling)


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


# --------------------------------------------------------------------------------------------
# Shared numerical pieces


def _pwm(seg: Mapping[str, Mapping[str, np.ndarray]]) -> np.ndarray:
    rc = seg["RCOU"]
    return np.stack([rc[f"Ch{i}"] for i in range(1, 5)], axis=-1)


def _interp(seg: Mapping, rtype: str, col: str, t: np.ndarray) -> np.ndarray:
    """``rtype.col`` at times ``t``, linearly, from the samples of this segment only."""
    src = seg[rtype]
    if len(src["t_s"]) == 0:
        raise InputError(f"no {rtype} records in a fit window")
    return np.interp(t, src["t_s"], src[col])


def _volt(seg: Mapping, t: np.ndarray) -> np.ndarray:
    return _interp(seg, "CURR", "Volt", t) / 100.0


def _accel(seg: Mapping) -> tuple[np.ndarray, np.ndarray]:
    """IMU times and the specific force (N, 3), FRD, the mean of the three IMUs."""
    t = seg[RATE_IMU]["t_s"]
    acc = np.mean(
        [
            np.stack([_interp(seg, k, c, t) for c in ("AccX", "AccY", "AccZ")], axis=-1)
            for k in IMUS
        ],
        axis=0,
    )
    return t, acc


def _rotation(seg: Mapping, t: np.ndarray) -> np.ndarray:
    """Body (FRD) to NED rotation matrices (N, 3, 3) from ATT (ZYX Euler), at times ``t``."""
    att = seg["ATT"]
    roll = np.radians(np.interp(t, att["t_s"], att["Roll"]))
    pitch = np.radians(np.interp(t, att["t_s"], att["Pitch"]))
    yaw = np.radians(np.interp(t, att["t_s"], flightlog.unwrap_deg(att["Yaw"])))
    cr, sr, cp, sp, cy, sy = (
        np.cos(roll),
        np.sin(roll),
        np.cos(pitch),
        np.sin(pitch),
        np.cos(yaw),
        np.sin(yaw),
    )
    r = np.empty((len(t), 3, 3))
    r[:, 0, 0], r[:, 0, 1], r[:, 0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    r[:, 1, 0], r[:, 1, 1], r[:, 1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    r[:, 2, 0], r[:, 2, 1], r[:, 2, 2] = -sp, cp * sr, cp * cr
    return r


def _blocks(t: np.ndarray, window: Window) -> np.ndarray:
    return np.floor((t - window[0]) / BLOCK_S).astype(int)


@dataclass(frozen=True)
class _Design:
    """Rows of a fit, each tagged with its bootstrap block (1 s, numbered across windows)."""

    block: np.ndarray  # (N,) block number per row
    stratum: np.ndarray  # (n_blocks,) fit window of each block

    @classmethod
    def of(cls, parts: list[tuple[np.ndarray, int]]) -> _Design:
        """``parts``: (row times, window index) per segment, in row order."""
        blocks, strata, offset = [], [], 0
        for t, w in parts:
            b = _blocks(t, FIT_WINDOWS_S[w])
            uniq, inv = np.unique(b, return_inverse=True)
            blocks.append(inv + offset)
            strata.append(np.full(len(uniq), w))
            offset += len(uniq)
        return cls(np.concatenate(blocks), np.concatenate(strata))

    @property
    def n_blocks(self) -> int:
        return len(self.stratum)

    def counts(self, n: int = BOOTSTRAP_N, seed: int = SEED) -> np.ndarray:
        """(n, n_blocks) block multiplicities, resampled within each fit window."""
        rng = np.random.default_rng(seed)
        out = np.zeros((n, self.n_blocks))
        for w in np.unique(self.stratum):
            idx = np.flatnonzero(self.stratum == w)
            draws = rng.integers(0, len(idx), size=(n, len(idx)))
            for k in range(n):
                np.add.at(out[k], idx[draws[k]], 1.0)
        return out

    def weights(self, n: int = BOOTSTRAP_N, seed: int = SEED) -> np.ndarray:
        """(n, N) row weights: each row weighs as often as its block was drawn."""
        return self.counts(n, seed)[:, self.block]


def _bootstrap_std(estimate: Callable[[np.ndarray], np.ndarray], design: _Design) -> np.ndarray:
    reps = np.array([estimate(w) for w in design.weights()])
    return reps.std(axis=0, ddof=1)


def _wls(x: np.ndarray, y: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
    if w is None:
        return np.linalg.lstsq(x, y, rcond=None)[0]
    s = np.sqrt(w)
    return np.linalg.lstsq(x * s[:, None], y * s, rcond=None)[0]


def _r2(y: np.ndarray, fit: np.ndarray) -> float:
    return float(1.0 - np.sum((y - fit) ** 2) / np.sum((y - np.mean(y)) ** 2))


def _rms(r: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(r))))


def _lag(u: np.ndarray, t: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """First-order lags of ``u`` (N, k) for each time constant: (len(taus), N, k).

    Exact for a piecewise-constant input: y += (1 - exp(-dt/τ)) (u - y), y(0) = u(0); τ = 0 is u.
    """
    taus = np.asarray(taus, float)
    dt = np.diff(t)
    safe = np.where(taus > 0, taus, 1.0)
    alpha = np.where(taus[:, None] > 0, -np.expm1(-dt[None, :] / safe[:, None]), 1.0)
    y = np.empty((len(taus), *u.shape))
    y[:, 0] = u[0]
    for n in range(1, len(t)):
        y[:, n] = y[:, n - 1] + alpha[:, n - 1, None] * (u[n] - y[:, n - 1])
    return y


def _fmt(x: float) -> str:
    return f"{x:.3g}"


# --------------------------------------------------------------------------------------------
# 1. Thrust scale


def fit_thrust(records: Records, model: ThrustModel, mass_kg: float = MASS_KG) -> Calibration:
    """F_ref from m (-f_z) = F_ref Σ_i g(x_i) on the Loiter window.

    f is the mean of the three IMUs' accelerometers with its z axis referenced to gravity on the
    same window: airborne for 64 s with no net vertical acceleration, the mean NED specific force
    must be -g, and the raw accelerometers read a few per cent low (see the report).
    """
    (seg,) = _segments(records, (LOITER_WINDOW_S,))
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
    win = (LOITER_WINDOW_S,)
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


def _interp_pwm(seg: Mapping, t: np.ndarray) -> np.ndarray:
    rc = seg["RCOU"]
    return np.stack([np.interp(t, rc["t_s"], rc[f"Ch{i}"]) for i in range(1, 5)], axis=-1)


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


def _block_r2(design: _Design, y: np.ndarray, fit: np.ndarray) -> float:
    n = np.bincount(design.block)
    ym = np.bincount(design.block, y) / n
    fm = np.bincount(design.block, fit) / n
    return _r2(ym, fm)


# --------------------------------------------------------------------------------------------
# 3-4. Actuation lag and effectiveness


def _expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponentials of a stack (..., n, n): scaling and squaring with a Taylor series."""
    norm = np.max(np.sum(np.abs(a), axis=-1))
    s = max(0, int(np.ceil(np.log2(norm / 0.25))) if norm > 0 else 0)
    x = a / 2.0**s
    eye = np.broadcast_to(np.eye(a.shape[-1]), a.shape)
    out, term = eye.copy(), eye.copy()
    for k in range(1, 13):
        term = term @ x / k
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


def _transitions(taus: np.ndarray, fc_hz: float, durations: np.ndarray) -> np.ndarray:
    """(n_tau, n_dt, 6, 6) exact transitions of [y, w1, w2, J, u, s] for a ramp input.

    y' = (u - y)/τ (the motor lag; y = u for τ = 0), w = 2-pole Butterworth of y at ``fc_hz``
    (w1 its output), J' = w1 (the running integral), u' = s, s' = 0 (piecewise-linear input).
    """
    wc = 2.0 * math.pi * fc_hz
    m = np.zeros((len(taus), 6, 6))
    for i, tau in enumerate(taus):
        if tau > 0:
            m[i, 0, 0], m[i, 0, 4] = -1.0 / tau, 1.0 / tau
        else:
            m[i, 0, 5] = 1.0
    m[:, 1, 2] = 1.0
    m[:, 2, 0], m[:, 2, 1], m[:, 2, 2] = wc * wc, -wc * wc, -math.sqrt(2.0) * wc
    m[:, 3, 1] = 1.0
    m[:, 4, 5] = 1.0
    return _expm(m[:, None] * durations[None, :, None, None])


def _lagged_rate_regressor(
    t_rc: np.ndarray, torque: np.ndarray, t_g: np.ndarray, taus: np.ndarray, fc_hz: float
) -> np.ndarray:
    """What the gyro's central difference would show for ω̇ = lag_τ(torque): (n_tau, N-2, 3).

    The torque (at RCOU times, delayed one loop, linear between samples) goes through the motor
    lag and the gyro's low-pass, exactly (matrix exponentials); the regressor at gyro sample k
    is the mean of the result over [t_{k-1}, t_{k+1}], as (ω_{k+1} - ω_{k-1}) / (t_{k+1} -
    t_{k-1}) is the mean of ω̇ over that interval.
    """
    tr = t_rc + LOOP_S
    grid = np.union1d(tr, t_g)
    u = np.stack([np.interp(grid, tr, torque[:, a]) for a in range(3)], axis=-1)
    dt = np.round(np.diff(grid), 7)
    slope = np.diff(u, axis=0) / dt[:, None]
    durations, which = np.unique(dt, return_inverse=True)
    phi = _transitions(taus, fc_hz, durations)
    x = np.zeros((len(taus), 6, 3))
    x[:, 0] = x[:, 1] = u[0]
    at_gyro = np.zeros(len(grid), dtype=bool)
    at_gyro[np.searchsorted(grid, t_g)] = True
    j = np.empty((len(t_g), len(taus), 3))
    k = 0
    if at_gyro[0]:
        j[0] = 0.0
        k = 1
    for i in range(len(grid) - 1):
        x[:, 4], x[:, 5] = u[i], slope[i]
        x = phi[:, which[i]] @ x
        if at_gyro[i + 1]:
            j[k] = x[:, 3]
            k += 1
    span = (t_g[2:] - t_g[:-2])[None, :, None]
    return np.moveaxis(j[2:] - j[:-2], 0, 1) / span


def _highpass(x: np.ndarray, axis: int) -> np.ndarray:
    """``x`` less its centered moving average over HIGHPASS_SAMPLES (ends dropped)."""
    k = HIGHPASS_SAMPLES
    c = np.cumsum(np.moveaxis(x, axis, 0), axis=0)
    c = np.concatenate([np.zeros((1, *c.shape[1:])), c])
    mean = (c[k:] - c[:-k]) / k
    mid = np.moveaxis(x, axis, 0)[k // 2 : k // 2 + len(mean)]
    return np.moveaxis(mid - mean, 0, axis)


def fit_actuation(
    records: Records, model: ThrustModel, f_ref: float, gyro_filter_hz: float
) -> Calibration:
    """ω̇ = b lag_τ(τ_axis) + d per axis; the motor lag τ by grid search on roll+pitch R².

    τ_axis comes from RCOU through the thrust model and F_ref; the regressor models the known
    parts of the path exactly (one loop of delay, the gyro's Butterworth at INS_GYRO_FILTER, the
    central difference), so τ is the motor's own lag. Both sides are high-passed alike (less a
    centered 0.22 s mean), which takes out d and the slowly varying aerodynamic moments of
    forward flight (blade flapping) that the model lacks; a linear filter on both sides leaves b
    unchanged.
    """
    rows_y, rows_u, rows_lumped, parts, raw_y, raw_u, raw_parts = [], [], [], [], [], [], []
    for w, seg in enumerate(_segments(records)):
        g = seg[RATE_IMU]
        t = g["t_s"]
        if len(t) < HIGHPASS_SAMPLES + 2:
            continue
        omega = np.stack([g["GyrX"], g["GyrY"], g["GyrZ"]], axis=-1)
        wdot = (omega[2:] - omega[:-2]) / (t[2:] - t[:-2])[:, None]
        t_mid = 0.5 * (t[2:] + t[:-2])
        tr = seg["RCOU"]["t_s"]
        torque = body_torques(f_ref * model.shape(_pwm(seg), _volt(seg, tr)[:, None]))
        u = _lagged_rate_regressor(tr, torque, t, TAU_GRID_S, gyro_filter_hz)
        # The brief's lumped model for comparison: one first-order lag, sampled at t_mid.
        lag = _lag(torque, tr, TAU_GRID_S)
        lumped = np.stack(
            [
                np.stack([np.interp(t_mid, tr, lag[j, :, a]) for a in range(3)], -1)
                for j in range(len(TAU_GRID_S))
            ]
        )
        raw_y.append(wdot)
        raw_u.append(u)
        raw_parts.append((t_mid, w))
        rows_y.append(_highpass(wdot, 0))
        rows_u.append(_highpass(u, 1))
        rows_lumped.append(_highpass(lumped, 1))
        half = HIGHPASS_SAMPLES // 2
        parts.append((t_mid[half : half + len(rows_y[-1])], w))
    y = np.concatenate(rows_y)  # (N, 3)
    u = np.concatenate(rows_u, axis=1)  # (n_tau, N, 3)
    lumped = np.concatenate(rows_lumped, axis=1)
    design = _Design.of(parts)

    # Per-block sums make every bootstrap replicate (and the full fit) a matrix product.
    ind = _indicator(design)  # (n_blocks, N)
    sums = _block_sums(ind, y, u)

    def solve(c: np.ndarray, s: tuple = sums) -> dict[str, np.ndarray]:
        """c: (n_blocks,) block weights -> per-τ, per-axis slope, intercept, SSR, SST."""
        s0, sy, syy, su, suu, suy = s
        n = c @ s0
        sy_, syy_ = c @ sy, c @ syy  # (3,)
        su_, suu_, suy_ = (np.einsum("b,jba->ja", c, v) for v in (su, suu, suy))
        sxx = suu_ - su_**2 / n
        sxy = suy_ - su_ * sy_ / n
        sst = syy_ - sy_**2 / n
        b = sxy / sxx
        return {
            "b": b,
            "d": (sy_ - b * su_) / n,
            "ssr": sst - b * sxy,
            "sst": np.broadcast_to(sst, b.shape),
        }

    def combined_r2(s: dict[str, np.ndarray]) -> np.ndarray:
        return 1.0 - (s["ssr"][:, 0] + s["ssr"][:, 1]) / (s["sst"][:, 0] + s["sst"][:, 1])

    full = solve(np.ones(design.n_blocks))
    r2_curve = combined_r2(full)
    # The same fit without the high-pass, for the report: what the slow moments do to it.
    raw_design = _Design.of(raw_parts)
    raw_sums = _block_sums(
        _indicator(raw_design), np.concatenate(raw_y), np.concatenate(raw_u, axis=1)
    )
    raw = solve(np.ones(raw_design.n_blocks), raw_sums)
    raw_curve = combined_r2(raw)
    raw_best = int(np.argmax(raw_curve))
    lumped_curve = combined_r2(solve(np.ones(design.n_blocks), _block_sums(ind, y, lumped)))
    j = int(np.argmax(r2_curve))
    tau_m = float(TAU_GRID_S[j])
    flat = TAU_GRID_S[r2_curve >= r2_curve[j] - R2_TOLERANCE]
    filter_delay = math.sqrt(2.0) / (2.0 * math.pi * gyro_filter_hz)
    known = filter_delay + LOOP_S

    reps_tau, reps_b = [], []
    for c in design.counts():
        s = solve(c)
        k = int(np.argmax(combined_r2(s)))
        reps_tau.append(TAU_GRID_S[k])
        reps_b.append(s["b"][k])
    reps_tau = np.array(reps_tau)
    reps_b = np.array(reps_b)  # (n, 3)
    # The grid's own resolution (a uniform error of one step) is added: replicates that all pick
    # the same grid point do not make τ exact.
    step = float(TAU_GRID_S[1] - TAU_GRID_S[0])
    tau_sd = float(math.hypot(np.std(reps_tau, ddof=1), step / math.sqrt(12.0)))

    b = full["b"][j]
    d = full["d"][j]
    r2_axis = 1.0 - full["ssr"][j] / full["sst"][j]
    rms_axis = np.sqrt(full["ssr"][j] / len(y))
    b_sd = reps_b.std(axis=0, ddof=1)
    inv_sd = (1.0 / reps_b).std(axis=0, ddof=1)
    wins = FIT_WINDOWS_S
    flat_txt = f"R² within {R2_TOLERANCE} of the best for τ {flat[0]:.3f}-{flat[-1]:.3f} s"
    e: dict[str, Entry] = {
        "motor_time_constant_s": Entry(
            tau_m,
            "s",
            "τ of ω̇ = b lag_τ(τ_axis) + d maximizing the combined roll+pitch R² on a 2 ms grid "
            "0-0.2 s; IMU3 gyro central differences; RCOU through the thrust model; the gyro "
            f"filter ({gyro_filter_hz:g} Hz Butterworth) and one {LOOP_S} s loop modelled exactly; "
            "both sides high-passed (less a centered 0.22 s mean)",
            f"combined R² {r2_curve[j]:.3f} ({lumped_curve.max():.3f} for a lumped lag); "
            f"{flat_txt}; 50 Hz samples, n {len(y)}, {design.n_blocks} blocks",
            tau_sd,
            wins,
        ),
        "delay_total_s": Entry(
            tau_m + known,
            "s",
            f"motor_time_constant_s + gyro filter group delay {filter_delay:.4f} s + one "
            f"{LOOP_S} s loop: the low-frequency equivalent delay from RCOU to the logged gyro",
            f"{flat_txt}; 20 ms sampling cannot resolve a lag of a few ms",
            tau_sd,
            wins,
        ),
    }
    names = ("xx", "yy", "zz")
    for a, axis in enumerate(AXES):
        e[f"effectiveness_{axis}_rad_s2_per_n_m"] = Entry(
            float(b[a]),
            "rad/s^2/(N m)",
            f"slope b of ω̇_{axis} = b lag(τ_{axis}) + d at τ = {tau_m:.3f} s, high-passed as "
            "motor_time_constant_s (torque from RCOU through the thrust model and F_ref)",
            f"R² {r2_axis[a]:.2f}, RMS residual {rms_axis[a]:.2f} rad/s², "
            f"n {len(y)}, {design.n_blocks} blocks"
            + ("; omits the rotors' reaction to their own acceleration" if axis == "yaw" else ""),
            float(b_sd[a]),
            wins,
        )
        ratio = (1.0 / b[a]) / TABLE1_INERTIA[axis]
        e[f"inertia_{names[a]}_kg_m2"] = Entry(
            float(1.0 / b[a]),
            "kg m^2",
            f"1 / effectiveness_{axis}: the inertia implied by the thrust model (F_ref, "
            f"a = l/√2, c = {YAW_COEFFICIENT_M} m), not measured directly",
            f"{ratio:.2f} x Table 1 ({TABLE1_INERTIA[axis]:g} kg m²)",
            float(inv_sd[a]),
            wins,
        )
    detail = {
        "taus": TAU_GRID_S,
        "r2_curve": r2_curve,
        "lumped_curve": lumped_curve,
        "unfiltered_r2": float(raw_curve[raw_best]),
        "unfiltered_inertia_ratio": (1.0 / raw["b"][raw_best])
        / np.array([TABLE1_INERTIA[a] for a in AXES]),
        "r2_axis_curve": 1.0 - full["ssr"] / full["sst"],
        "best": j,
        "flat": (float(flat[0]), float(flat[-1])),
        "known_delay": known,
        "t": np.concatenate([p[0] for p in parts]),
        "wdot": y,
        "u": u[j],
        "b": b,
        "d": d,
        "r2_axis": r2_axis,
        "reps_tau": reps_tau,
    }
    return Calibration(e, {"actuation": detail})


def _block_sums(ind: np.ndarray, y: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per-block Σ1, Σy, Σy², Σu, Σu², Σuy; u (n_tau, N, 3) -> (n_tau, n_blocks, 3)."""

    def per_tau(v: np.ndarray) -> np.ndarray:
        flat = np.moveaxis(v, 1, 0).reshape(v.shape[1], -1)  # one matrix product for all τ
        return np.moveaxis((ind @ flat).reshape(ind.shape[0], *v.shape[::2]), 0, 1)

    return (
        ind.sum(axis=1),
        ind @ y,
        ind @ (y * y),
        per_tau(u),
        per_tau(u * u),
        per_tau(u * y[None]),
    )


def _indicator(design: _Design) -> np.ndarray:
    m = np.zeros((design.n_blocks, len(design.block)))
    m[design.block, np.arange(len(design.block))] = 1.0
    return m


# --------------------------------------------------------------------------------------------
# 5. Sensor noise in flight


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


# --------------------------------------------------------------------------------------------
# 6. Rotor drag, mean wind, accelerometer bias


def _drag_rows(seg: Mapping) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """IMU times, regressors (2N, 5) and specific force (2N,): rows x then y per sample."""
    t, acc = _accel(seg)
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


def fit_drag(records: Records, mass_kg: float = MASS_KG) -> Calibration:
    """f_b,xy = -κ (Rᵀ v_g)_xy + (Rᵀ β)_xy + bias_xy on the Loiter window, linear LS."""
    (seg,) = _segments(records, (LOITER_WINDOW_S,))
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
    win = (LOITER_WINDOW_S,)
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


# --------------------------------------------------------------------------------------------
# 7. Battery


def _battery_rows(seg: Mapping, model: ThrustModel, f_ref: float) -> tuple:
    c = seg["CURR"]
    t = c["t_s"]
    volt, curr, used = c["Volt"] / 100.0, c["Curr"] / 100.0, c["CurrTot"]
    thrust = f_ref * model.shape(_interp_pwm(seg, t), volt[:, None])
    return t, volt, curr, used, np.sum(np.clip(thrust, 0.0, None) ** 1.5, axis=-1)


def fit_battery(records: Records, model: ThrustModel, f_ref: float) -> Calibration:
    """V = V0 - R I - k CurrTot and I = I0 + k_I Σ T_i^1.5 on both fit windows (CURR, 10 Hz)."""
    rows = [(w, _battery_rows(seg, model, f_ref)) for w, seg in enumerate(_segments(records))]
    t, volt, curr, used, t15 = (np.concatenate([r[i] for _, r in rows]) for i in range(5))
    design = _Design.of([(r[0], w) for w, r in rows])
    xv = np.stack([np.ones_like(t), -curr, -used], axis=-1)
    xi = np.stack([np.ones_like(t), t15], axis=-1)

    def estimate(w: np.ndarray | None) -> np.ndarray:
        return np.concatenate([_wls(xv, volt, w), _wls(xi, curr, w)])

    est = estimate(None)
    sd = _bootstrap_std(estimate, design)
    fv, fi = xv @ est[:3], xi @ est[3:]
    qv = (
        f"R² {_r2(volt, fv):.3f}, RMS {_rms(volt - fv) * 1000:.0f} mV, n {len(t)} (CURR 10 Hz), "
        f"{design.n_blocks} blocks; R is an effective (sag) resistance"
    )
    qi = f"R² {_r2(curr, fi):.3f}, RMS {_rms(curr - fi):.2f} A, n {len(t)}"
    mv = "LS of V = V0 - R I - k CurrTot (CURR.Volt, Curr, CurrTot)"
    mi = "LS of I = I0 + k_I Σ T_i^1.5 (CURR.Curr; T_i from RCOU through the thrust model)"
    wins = FIT_WINDOWS_S
    e = {
        "battery_open_circuit_v": Entry(float(est[0]), "V", f"V0, {mv}", qv, float(sd[0]), wins),
        "battery_internal_resistance_ohm": Entry(
            float(est[1]), "ohm", f"R, {mv}", qv, float(sd[1]), wins
        ),
        "battery_discharge_v_per_mah": Entry(
            float(est[2]), "V/mAh", f"k, {mv}", qv, float(sd[2]), wins
        ),
        "battery_current_idle_a": Entry(float(est[3]), "A", f"I0, {mi}", qi, float(sd[3]), wins),
        "battery_current_coefficient_a_per_n1p5": Entry(
            float(est[4]),
            "A/N^1.5",
            f"k_I, {mi} (momentum theory: P ∝ T^1.5)",
            qi,
            float(sd[4]),
            wins,
        ),
    }
    detail = {"t": t, "volt": volt, "curr": curr, "fit_v": fv, "fit_i": fi}
    return Calibration(e, {"battery": detail})


# --------------------------------------------------------------------------------------------
# 2. PARM entries, and everything together


_PARM_ENTRIES = (
    # name, unit, parameter(s), how
    ("pwm_max_us", "us", "RC3_MAX", "RC3_MAX"),
    ("thrust_expo", "1", "MOT_THST_EXPO", "MOT_THST_EXPO"),
    ("thrust_max_fraction", "1", "MOT_THST_MAX", "MOT_THST_MAX"),
    ("battery_v_max", "V", "MOT_THST_BAT_MAX", "MOT_THST_BAT_MAX"),
    ("battery_v_min", "V", "MOT_THST_BAT_MIN", "MOT_THST_BAT_MIN"),
)


def param_entries(params: Mapping[str, float], path: PathLike = "log") -> dict[str, Entry]:
    """The thrust-curve and battery parameters, straight from the log's PARM records."""
    need = (
        "RC3_MIN",
        "RC3_MAX",
        "THR_MIN",
        "THR_MID",
        "MOT_THST_EXPO",
        "MOT_THST_MAX",
        "MOT_THST_BAT_MAX",
        "MOT_THST_BAT_MIN",
        "INS_GYRO_FILTER",
        "INS_ACCEL_FILTER",
    )
    missing = [p for p in need if p not in params]
    if missing:
        raise InputError(f"{path}: no PARM record for {', '.join(missing)}")
    model = ThrustModel.from_params(params)
    q = "logged parameter"
    e = {
        "pwm_min_us": Entry(
            model.pwm_min_us,
            "us",
            "PARM RC3_MIN + THR_MIN (RC3_MAX - RC3_MIN) / 1000",
            f"{q}s RC3_MIN {params['RC3_MIN']:g}, THR_MIN {params['THR_MIN']:g}",
        )
    }
    for name, unit, parm, _ in _PARM_ENTRIES:
        e[name] = Entry(params[parm], unit, f"PARM {parm}", q)
    e["hover_throttle"] = Entry(params["THR_MID"] / 1000.0, "1", "PARM THR_MID / 1000", q)
    return dict(sorted(e.items(), key=lambda kv: _order(kv[0])))


def _order(name: str) -> int:
    return REQUIRED_ENTRIES.index(name) if name in REQUIRED_ENTRIES else len(REQUIRED_ENTRIES)


def fit_all(
    records: Records, params: Mapping[str, float], mass_kg: float = MASS_KG, path: PathLike = "log"
) -> Calibration:
    """Every fit on ``records`` (structured as :func:`flightlog.read_records` returns)."""
    e = param_entries(params, path)
    model = ThrustModel.from_params(params)
    for rtype in RECORD_TYPES:
        for w in FIT_WINDOWS_S:
            if rtype == "NTUN" and w == ACRO_WINDOW_S:
                continue  # NTUN is logged in Loiter only; the drag fit uses Loiter only
            cols = records.get(rtype, {})
            t = np.asarray(cols.get("t_s", []))
            if not np.any((t >= w[0]) & (t <= w[1])):
                raise InputError(f"{path}: no {rtype} records in the fit window {w[0]}-{w[1]} s")
    thrust = fit_thrust(records, model, mass_kg)
    f_ref = thrust.entries["rotor_ref_thrust_n"].value
    parts = [
        thrust,
        fit_actuation(records, model, f_ref, params["INS_GYRO_FILTER"]),
        fit_noise(records, params["INS_GYRO_FILTER"], params["INS_ACCEL_FILTER"]),
        fit_drag(records, mass_kg),
        fit_battery(records, model, f_ref),
    ]
    detail: dict[str, Any] = {
        "model": model,
        "mass_kg": mass_kg,
        "gyro_filter_hz": params["INS_GYRO_FILTER"],
    }
    for p in parts:
        e.update(p.entries)
        detail.update(p.detail)
    entries = dict(sorted(e.items(), key=lambda kv: _order(kv[0])))
    return Calibration(entries, detail)


# --------------------------------------------------------------------------------------------
# Validation: the fitted models on 150-217.2 s, for the report only


def validate(records: Records, cal: Calibration) -> dict[str, dict[str, float]]:
    """R² and RMS of the fitted models on the validation window (data no fit has seen)."""
    seg = validation_samples(records)
    e = {k: v.value for k, v in cal.entries.items()}
    model: ThrustModel = cal.detail["model"]
    m = cal.detail["mass_kg"]
    out: dict[str, dict[str, float]] = {}
    t, acc = _accel(seg)
    shape = model.shape(_interp_pwm(seg, t), _volt(seg, t)[:, None]).sum(axis=-1)
    y = m * -acc[:, 2] * e["accel_z_gravity_scale"]
    fit = e["rotor_ref_thrust_n"] * shape
    out["thrust"] = {"r2": _r2(y, fit), "rms": _rms(y - fit), "bias": float(np.mean(y - fit))}
    cal.detail.setdefault("validation", {})["thrust"] = {"t": t, "y": y, "fit": fit}

    g = seg[RATE_IMU]
    tg = g["t_s"]
    omega = np.stack([g["GyrX"], g["GyrY"], g["GyrZ"]], axis=-1)
    wdot = _highpass((omega[2:] - omega[:-2]) / (tg[2:] - tg[:-2])[:, None], 0)
    tr = seg["RCOU"]["t_s"]
    torque = body_torques(e["rotor_ref_thrust_n"] * model.shape(_pwm(seg), _volt(seg, tr)[:, None]))
    tau_m = np.array([e["motor_time_constant_s"]])
    u = _highpass(_lagged_rate_regressor(tr, torque, tg, tau_m, cal.detail["gyro_filter_hz"]), 1)
    for a, axis in enumerate(AXES):
        pred = e[f"effectiveness_{axis}_rad_s2_per_n_m"] * u[0, :, a]
        out[f"angular_accel_{axis}"] = {"r2": _r2(wdot[:, a], pred), "rms": _rms(wdot[:, a] - pred)}

    td, xd, yd = _drag_rows(seg)
    p = cal.detail["drag"]["p"]
    fd = xd @ p
    out["drag"] = {"r2": _r2(yd, fd), "rms": _rms(yd - fd)}
    cal.detail["validation"]["drag"] = {"t": td, "y": yd.reshape(-1, 2), "fit": fd.reshape(-1, 2)}

    tb, volt, curr, used, t15 = _battery_rows(seg, model, e["rotor_ref_thrust_n"])
    fv = (
        e["battery_open_circuit_v"]
        - e["battery_internal_resistance_ohm"] * curr
        - e["battery_discharge_v_per_mah"] * used
    )
    fi = e["battery_current_idle_a"] + e["battery_current_coefficient_a_per_n1p5"] * t15
    out["battery_voltage"] = {"r2": _r2(volt, fv), "rms": _rms(volt - fv)}
    out["battery_current"] = {"r2": _r2(curr, fi), "rms": _rms(curr - fi)}
    cal.detail["validation"]["battery"] = {
        "t": tb,
        "volt": volt,
        "curr": curr,
        "fit_v": fv,
        "fit_i": fi,
    }
    return out


# --------------------------------------------------------------------------------------------
# Files


def calibrate(
    log_path: PathLike, out_dir: PathLike, progress: Callable[[str], Any] = print
) -> tuple[Path, Path]:
    """Fit the Solo's plant numbers from ``log_path``; write calibration.toml and .md.

    Returns (toml path, markdown path). Figures go to ``out_dir/figures`` (PNG and SVG). Every
    file is written to a temporary name and renamed, the TOML last. An unreadable or foreign log
    raises :class:`InputError` with one line naming the file.
    """
    start = time.perf_counter()
    progress(f"reading {log_path}")
    records = flightlog.read_records(log_path, RECORD_TYPES)
    params = flightlog.read_params(log_path)
    version = flightlog.read_version(log_path)
    for rtype in RECORD_TYPES:
        if not records[rtype]:
            raise InputError(f"{log_path}: no {rtype} records (not a Solo flight log?)")
    progress("fitting on " + ", ".join(f"{a:g}-{b:g} s" for a, b in FIT_WINDOWS_S))
    cal = fit_all(records, params, path=log_path)
    progress(f"validating on {VALIDATION_WINDOW_S[0]:g}-{VALIDATION_WINDOW_S[1]:g} s")
    checks = validate(records, cal)
    out = _prepare(Path(out_dir))
    progress(f"writing figures to {out / 'figures'}")
    figures = all_figures(cal, out / "figures")
    meta = _meta(log_path, version)
    md = out / "calibration.md"
    _write_atomic(md, calibration_report(cal, checks, meta, figures, log_path))
    toml = out / "calibration.toml"
    _write_atomic(toml, to_toml(cal.entries, meta, log_path))
    progress(f"wrote {toml} and {md} in {time.perf_counter() - start:.1f} s")
    return toml, md


def _meta(log_path: PathLike, version: str) -> dict[str, Any]:
    return {
        "log_file": Path(log_path).name,
        "firmware": version,
        "fit_windows_s": [list(w) for w in FIT_WINDOWS_S],
        "validation_window_s": list(VALIDATION_WINDOW_S),
        "mass_kg": MASS_KG,
        "generator": GENERATOR,
    }


def _prepare(out: Path) -> Path:
    try:
        (out / "figures").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{out}: cannot create the output folder ({exc.strerror})") from None
    return out


def _write_atomic(path: Path, text: str | bytes) -> None:
    """Write ``path`` whole or not at all: a temporary file beside it, then a rename."""
    data = text.encode("utf-8") if isinstance(text, str) else text
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    try:
        with tmp.open("xb") as f:  # the umask's permissions, unlike mkstemp's 0600
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float | int):
        v = float(v)
        if not math.isfinite(v):
            raise ValueError(f"non-finite value {v} cannot be written")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def to_toml(entries: Mapping[str, Entry], meta: Mapping[str, Any], log_path: PathLike) -> str:
    """calibration.toml's text: a header comment, [meta], then one table per entry."""
    lines = [
        f"# Produced by `solo-sim calibrate {log_path}` (solo_sim.calibration.calibrate).",
        "# Do not edit by hand: rerun it and copy its calibration.toml over this file.",
        "# Each [entry]: value, unit, std (standard error; absent for PARM values), windows_s",
        "# (the log-time windows fitted), method, quality. calibration.md explains every fit.",
        "# models/solo_calibration.toml is a copy of this file; the simulator's solo plant",
        "# reads it.",
        "",
        "[meta]",
    ]
    lines += [f"{k} = {_toml_value(v)}" for k, v in meta.items()]
    for name, en in entries.items():
        lines += [
            "",
            f"[{name}]",
            f"value = {_toml_value(en.value)}",
            f"unit = {_toml_value(en.unit)}",
        ]
        if en.std is not None:
            lines.append(f"std = {_toml_value(en.std)}")
        lines.append(f"windows_s = {_toml_value([list(w) for w in en.windows_s])}")
        lines.append(f"method = {_toml_value(en.method)}")
        lines.append(f"quality = {_toml_value(en.quality)}")
    return "\n".join(lines) + "\n"


def load_calibration(path: PathLike) -> dict[str, float]:
    """``{entry: value}`` for every entry of a calibration TOML file.

    A missing or unreadable file, invalid TOML, a missing required entry (:data:`REQUIRED_ENTRIES`)
    or a value that is not a finite number raises :class:`InputError` naming the file and key.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: no such calibration file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read calibration file ({exc})") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    out: dict[str, float] = {}
    for name, table in doc.items():
        if name == "meta":
            continue
        if not isinstance(table, dict) or "value" not in table:
            raise InputError(f"{path}: [{name}] has no value")
        v = table["value"]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise InputError(f"{path}: [{name}] value {v!r} is not a finite number")
        out[name] = float(v)
    for name in REQUIRED_ENTRIES:
        if name not in out:
            raise InputError(f"{path}: missing entry [{name}]")
    return out


# --------------------------------------------------------------------------------------------
# Figures (PNG and SVG, the style of solo_sim.plots)


def _save_figure(fig: Any, out_dir: Path, name: str) -> list[Path]:
    import io

    import matplotlib.pyplot as plt

    paths = []
    for ext in ("png", "svg"):
        buf = io.BytesIO()
        fig.savefig(
            buf, format=ext, bbox_inches="tight", metadata={"Date": None} if ext == "svg" else None
        )
        path = out_dir / f"{name}.{ext}"
        _write_atomic(path, buf.getvalue())
        paths.append(path)
    plt.close(fig)
    return paths


def _shade(ax: Any) -> None:
    ax.axvspan(*VALIDATION_WINDOW_S, color="0.9", lw=0, zorder=0)


def _means(t: np.ndarray, *ys: np.ndarray) -> tuple[np.ndarray, ...]:
    """1 s means (per 1 s bin of log time), NaN between non-adjacent bins so lines break."""
    b = np.floor(t).astype(int)
    uniq, inv = np.unique(b, return_inverse=True)
    n = np.bincount(inv)
    out = [np.bincount(inv, t) / n]
    for y in ys:
        out.append(np.bincount(inv, y) / n)
    gaps = np.flatnonzero(np.diff(uniq) > 1)
    return tuple(np.insert(o, gaps + 1, np.nan) for o in out)


def all_figures(cal: Calibration, out_dir: Path) -> dict[str, list[Path]]:
    """One figure per fit: thrust, actuation (R² curve and time series), noise, drag, battery."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plots import COLUMN_IN, DOUBLE_IN, STYLE

    out_dir.mkdir(parents=True, exist_ok=True)
    d = cal.detail
    val = d.get("validation", {})
    figs: dict[str, list[Path]] = {}
    with plt.rc_context(STYLE):
        # Thrust
        th = d["thrust"]
        fig, ax = plt.subplots(
            1,
            2,
            figsize=(DOUBLE_IN, 2.2),
            layout="constrained",
            gridspec_kw={"width_ratios": [2.2, 1]},
        )
        _shade(ax[0])
        tm, ym, fm = _means(th["t"], th["y"], th["fit"])
        ax[0].plot(tm, ym, "k", label="m (-f_z), accelerometers (1 s means)")
        ax[0].plot(tm, fm, "C3", label="F_ref Σ g(x_i), thrust model")
        if "thrust" in val:
            v = val["thrust"]
            tv, yv, fv = _means(v["t"], v["y"], v["fit"])
            ax[0].plot(tv, yv, "k", lw=0.5)
            ax[0].plot(tv, fv, "C3", lw=0.5, ls="--", label="validation (not fitted)")
        ax[0].set_xlabel("log time (s)")
        ax[0].set_ylabel("total thrust (N)")
        ax[0].legend(loc="lower left")
        ax[1].plot(th["fit"], th["y"], ".", ms=0.8, color="0.4")
        lim = [min(th["fit"].min(), th["y"].min()), max(th["fit"].max(), th["y"].max())]
        ax[1].plot(lim, lim, "C3", lw=0.8, label="1:1")
        ax[1].set_xlabel("model thrust (N)")
        ax[1].set_ylabel("m (-f_z) (N)")
        ax[1].legend(loc="upper left")
        fig.suptitle(
            f"Thrust scale: F_ref = {cal.entries['rotor_ref_thrust_n'].value:.2f} N "
            "(Loiter 86-150 s; grey: validation window)"
        )
        figs["thrust"] = _save_figure(fig, out_dir, "thrust")

        # Actuation: R²(τ)
        ac = d["actuation"]
        fig, ax = plt.subplots(figsize=(COLUMN_IN, 2.3), layout="constrained")
        taus_ms = ac["taus"] * 1000.0
        ax.axvspan(
            ac["flat"][0] * 1000,
            ac["flat"][1] * 1000,
            color="0.88",
            lw=0,
            label=f"within {R2_TOLERANCE} of best",
        )
        ax.plot(taus_ms, ac["r2_curve"], "C3", label="roll + pitch (fitted model)")
        for a, (axis, c) in enumerate(zip(AXES, ("C0", "C2", "C4"), strict=True)):
            ax.plot(taus_ms, ac["r2_axis_curve"][:, a], c, lw=0.5, ls=":", label=axis)
        ax.plot(taus_ms, ac["lumped_curve"], "k--", lw=0.6, label="lumped first-order lag")
        ax.axvline(taus_ms[ac["best"]], color="C3", lw=0.5)
        ax.set_xlabel("motor time constant τ (ms); lumped: τ_total (ms)")
        ax.set_ylabel("R²")
        ax.legend(loc="upper right", fontsize=5)
        ax.set_title("Angular acceleration fit against the motor lag")
        figs["actuation_r2"] = _save_figure(fig, out_dir, "actuation_r2")

        # Actuation: time series in the ACRO window
        fig, ax = plt.subplots(3, 1, figsize=(DOUBLE_IN, 3.4), sharex=True, layout="constrained")
        t = ac["t"]
        sel = (t >= ACRO_WINDOW_S[0]) & (t <= ACRO_WINDOW_S[1])
        for a, axis in enumerate(AXES):
            ax[a].plot(t[sel], ac["wdot"][sel, a], "k", lw=0.5, label="gyro (central difference)")
            ax[a].plot(
                t[sel],
                ac["b"][a] * ac["u"][sel, a] + ac["d"][a],
                "C3",
                lw=0.6,
                label=f"b lag(τ_{axis}), R² {ac['r2_axis'][a]:.2f} (both windows)",
            )
            ax[a].set_ylabel(f"ω̇ {axis} (rad/s²)")
            ax[a].legend(loc="upper left", fontsize=5)
        ax[-1].set_xlabel("log time (s), ACRO fit window (both sides high-passed)")
        figs["actuation_fit"] = _save_figure(fig, out_dir, "actuation_fit")

        # Noise
        nz = d["noise"]
        fig, ax = plt.subplots(3, 2, figsize=(DOUBLE_IN, 3.2), sharex=True, layout="constrained")
        for c, (kind, unit) in enumerate((("gyro", "rad/s"), ("accel", "m/s²"))):
            for i, axn in enumerate("xyz"):
                a = ax[i, c]
                a.plot(nz["t"], nz[kind]["raw"][:, i], "0.5", lw=0.5, label="IMU3")
                a.plot(nz["tc"], nz[kind]["trend"][:, i], "C3", lw=0.8, label="0.42 s trend")
                a.set_ylabel(f"{kind} {axn} ({unit})")
                a.set_title(f"σ = {nz[kind]['sigma'][i]:.3g} {unit}", fontsize=6)
            ax[-1, c].set_xlabel("log time (s)")
        ax[0, 0].legend(loc="upper right", fontsize=5)
        fig.suptitle(f"In-flight noise, calm hover {CALM_WINDOW_S[0]:g}-{CALM_WINDOW_S[1]:g} s")
        figs["noise"] = _save_figure(fig, out_dir, "noise")

        # Drag
        dr = d["drag"]
        fig, ax = plt.subplots(2, 1, figsize=(DOUBLE_IN, 2.8), sharex=True, layout="constrained")
        for i, axn in enumerate("xy"):
            _shade(ax[i])
            tm, ym, fm = _means(dr["t"], dr["y"][:, i], dr["fit"][:, i])
            ax[i].plot(tm, ym, "k", label="accelerometers (1 s means)")
            ax[i].plot(tm, fm, "C3", label="drag + wind + bias model")
            if "drag" in val:
                v = val["drag"]
                tv, yv, fv = _means(v["t"], v["y"][:, i], v["fit"][:, i])
                ax[i].plot(tv, yv, "k", lw=0.5)
                ax[i].plot(tv, fv, "C3", lw=0.5, ls="--", label="validation (not fitted)")
            ax[i].set_ylabel(f"f_{axn} body (m/s²)")
        ax[0].legend(loc="upper right", fontsize=5)
        ax[-1].set_xlabel("log time (s)")
        fig.suptitle(
            f"Rotor drag: k = {cal.entries['rotor_drag_n_s_m'].value:.3f} N s/m "
            "(Loiter 86-150 s; grey: validation window)"
        )
        figs["drag"] = _save_figure(fig, out_dir, "drag")

        # Battery
        bt = d["battery"]
        fig, ax = plt.subplots(2, 1, figsize=(DOUBLE_IN, 2.8), sharex=True, layout="constrained")
        series = [(bt, "-", 0.8)] + ([(val["battery"], "--", 0.5)] if "battery" in val else [])
        for i, (key, fit, label) in enumerate(
            (("volt", "fit_v", "voltage (V)"), ("curr", "fit_i", "current (A)"))
        ):
            _shade(ax[i])
            for s, ls, lw in series:
                tt, yy, ff = _means(s["t"], s[key], s[fit])
                ax[i].plot(tt, yy, "k", lw=lw)
                ax[i].plot(tt, ff, "C3", lw=lw, ls=ls)
            ax[i].set_ylabel(label)
        ax[0].plot([], [], "k", label="CURR (1 s means)")
        ax[0].plot([], [], "C3", label="model (fit windows)")
        ax[0].plot([], [], "C3", ls="--", lw=0.5, label="model, validation (not fitted)")
        ax[0].legend(loc="upper right", fontsize=5)
        ax[-1].set_xlabel("log time (s)")
        fig.suptitle("Battery: V = V0 - R I - k CurrTot and I = I0 + k_I Σ T^1.5")
        figs["battery"] = _save_figure(fig, out_dir, "battery")
    return figs


# --------------------------------------------------------------------------------------------
# The report


def _pm(e: Entry) -> str:
    v = f"{e.value:.4g}"
    return v if e.std is None else f"{v} ± {e.std:.2g}"


def _rows(entries: Mapping[str, Entry], names: tuple[str, ...] | list[str]) -> list[str]:
    out = ["| entry | value ± std | unit | quality |", "|---|---|---|---|"]
    for n in names:
        e = entries[n]
        out.append(f"| `{n}` | {_pm(e)} | {e.unit} | {e.quality} |")
    return out


def _fig(figures: Mapping[str, list[Path]], name: str, caption: str) -> str:
    png = figures[name][0]
    return f"![{caption}](figures/{png.name})\n\n*{caption}* (also `figures/{png.stem}.svg`)"


def calibration_report(
    cal: Calibration,
    checks: Mapping[str, Mapping[str, float]],
    meta: Mapping[str, Any],
    figures: Mapping[str, list[Path]],
    log_path: PathLike,
) -> str:
    """calibration.md: the model, every fit and its quality, the validation, the limits."""
    e = cal.entries
    d = cal.detail
    th, ac, dr = d["thrust"], d["actuation"], d["drag"]
    model: ThrustModel = d["model"]
    scales = th["imu_scales"]
    v = {k: x.value for k, x in e.items()}
    m = d["mass_kg"]
    slope, f_ref = th["affine_slope"], v["rotor_ref_thrust_n"]
    hover_total = (
        4 * v["rotor_ref_thrust_n"] * float(model.shape(v["hover_pwm_us"], th["mean_volt"]))
    )
    fit_txt = " and ".join(f"{a:g}-{b:g} s" for a, b in FIT_WINDOWS_S)
    L: list[str] = [
        f"# Solo plant calibration from `{meta['log_file']}`",
        "",
        f"Produced by `solo-sim calibrate {log_path}` ({meta['generator']}; "
        "`solo_sim.calibration.calibrate`). Do not edit by hand: rerun it. The numbers are in "
        "`calibration.toml` (each entry: value, unit, std, windows_s, method, quality); "
        "`models/solo_calibration.toml` is a copy of it, and the simulator's `solo` plant "
        "reads that copy.",
        "",
        f"- Log: `{meta['log_file']}`, firmware `{meta['firmware']}`, a real 3DR Solo flight.",
        f"- Fit windows (log seconds, TimeMS / 1000): {fit_txt}: Loiter while airborne, then "
        "ACRO (the best excitation) up to just before the ground strike at 239.09 s.",
        f"- Validation window: {VALIDATION_WINDOW_S[0]:g}-{VALIDATION_WINDOW_S[1]:g} s. No sample "
        "from it enters any fit: every fit takes its data from one function, `fit_samples`, "
        "which returns a fit window's samples and drops any inside the validation window; "
        "`tests/test_calibration.py` replaces every record value in it with garbage and gets "
        "bit-identical entries. It is used below only to check the fitted models.",
        f"- Mass m = {m} kg (Table 1) is an input, not a fit: hover data fix F_ref / m only.",
        f"- Standard errors (`std`): block bootstrap, {BLOCK_S:g} s blocks resampled within each "
        f"fit window, {BOOTSTRAP_N} replicates, seed {SEED}: neighbouring 50 Hz samples are "
        "far from independent, so the least-squares covariance would be too small. R² is "
        "1 - SSR/SST about the mean (it is negative where a model explains less than a "
        "constant would).",
        "- Records: IMU, IMU2, IMU3 (50 Hz; FRD gyro rad/s and specific force m/s²), RCOU "
        "(50 Hz, motor PWM µs), CURR (10 Hz; centivolts, centiamps, mAh), ATT (10 Hz, ZYX "
        "Euler angles, FRD vs NED), NTUN (10 Hz, North/East ground velocity cm/s; logged in "
        "Loiter only), PARM. Slower records are interpolated linearly to the faster ones, "
        "inside each fit window only.",
        "",
        "## The plant model",
        "",
        f"X quad (FRAME = 1), ArduCopter Quad-X motor order, rotor positions in FRD body axes "
        f"with a = l/√2, l = {ARM_LENGTH_M} m (Table 1 arm length): M1 front-right (+a, +a), "
        "CCW; M2 rear-left (-a, -a), CCW; M3 front-left (+a, -a), CW; M4 rear-right (-a, +a), "
        "CW. Body torques from the rotor thrusts T_i (N):",
        "",
        "    τ_roll  = a (T2 + T3 - T1 - T4)",
        "    τ_pitch = a (T1 + T3 - T2 - T4)",
        "    τ_yaw   = c (T1 + T2 - T3 - T4)",
        "",
        f"with c = {YAW_COEFFICIENT_M} m (`params.YAW_COEFFICIENT_M`, cited in the model card); "
        "the total thrust ΣT acts along body -z.",
        "",
        "Thrust from PWM, the inverse of the firmware's `apply_thrust_curve_and_volt_scaling`:",
        "",
        "    x = clip((pwm - pwm_min) / ((pwm_max - pwm_min) s_max), 0, 1/s_max) · V / V_max",
        "    T = F_ref ((1 - e) x + e x²)",
        "",
        f"with pwm_min = RC3_MIN + THR_MIN (RC3_MAX - RC3_MIN) / 1000 = {model.pwm_min_us:g} µs, "
        f"pwm_max = RC3_MAX = {model.pwm_max_us:g} µs, e = MOT_THST_EXPO = {model.expo:.3g}, "
        f"s_max = MOT_THST_MAX = {model.s_max:.3g}, V_max = MOT_THST_BAT_MAX = "
        f"{model.v_max:.3g} V (all read from the log's PARM records), V the battery voltage "
        "(CURR.Volt, interpolated). F_ref is the thrust of one rotor at the firmware's top PWM "
        f"({model.pwm_top_us:.0f} µs, throttle ratio 1) at {model.v_max:.3g} V.",
        "",
        "## 1. Thrust scale",
        "",
        "Least squares of m (-f_z) = F_ref Σ_i g(x_i) on the Loiter window (airborne, 86-150 s): "
        "f is the specific force, the mean of the three IMUs' accelerometers (IMU, IMU2, IMU3), "
        "RCOU and CURR.Volt interpolated to the IMU times.",
        "",
        "The accelerometers are referenced to gravity first. Airborne for 64 s with no net "
        "vertical acceleration, the window's mean specific force rotated to NED (with ATT) must "
        "be (0, 0, -g); the raw accelerometers fall short of g by "
        + ", ".join(f"{100 * (1 - 1 / scales[k]):.1f} % ({k})" for k in IMUS)
        + f", their mean by {100 * (1 - 1 / v['accel_z_gravity_scale']):.1f} %. f_z is scaled by "
        f"g / mean(-f_down) = {v['accel_z_gravity_scale']:.4f} (`accel_z_gravity_scale`) before "
        f"the fit; without it F_ref would be {th['f_raw']:.3f} N. Whether the error is a scale "
        "factor or an offset the data cannot tell (f_z hardly varies); the correction is the "
        "same near hover either way.",
        "",
        *_rows(
            e,
            [
                "rotor_ref_thrust_n",
                "accel_z_gravity_scale",
                "hover_thrust_per_rotor_n",
                "hover_pwm_us",
                "max_thrust_per_rotor_n",
            ],
        ),
        "",
        f"F_ref is fixed by the mean level: at the median Loiter PWM ({v['hover_pwm_us']:.0f} "
        f"µs) and the window's mean voltage ({th['mean_volt']:.2f} V) the model's total thrust "
        f"is {hover_total:.2f} N against m g = {m * GRAVITY_M_S2:.2f} N. The swings about it "
        f"do not match: R² {th['r2']:.2f} (50 Hz), {th['r2_1s']:.2f} (1 s means); an affine "
        f"fit's slope is {slope:.2f} N per unit Σg against F_ref = {f_ref:.2f} N, so the "
        f"accelerometer sees about {slope / f_ref:.0%} of the thrust changes the firmware's "
        "curve predicts. Inflow changes in climb and forward flight (up to 12 m/s here) and a "
        "thrust curve flatter than MOT_THST_EXPO = 0.8 near hover would both do this; this log "
        "cannot separate them, so the curve's shape stays the firmware's and only its scale is "
        "fitted. Hover data fix F_ref / m only: for another mass, F_ref scales with it.",
        "",
        _fig(figures, "thrust", "Total thrust: accelerometers against the thrust model"),
        "",
        "## 2. Parameters from the log",
        "",
        "Read from PARM records (data from the log, not fits); method `PARM <NAME>`.",
        "",
        *_rows(
            e,
            [
                "pwm_min_us",
                "pwm_max_us",
                "thrust_expo",
                "thrust_max_fraction",
                "battery_v_max",
                "battery_v_min",
                "hover_throttle",
            ],
        ),
        "",
        "## 3-4. Actuation lag and effectiveness",
        "",
        "Per axis, ω̇(t) = b_axis · lag_τ(τ_axis(t)) + d_axis, with ω̇ the central difference "
        "of the IMU3 gyro (the rate loop's IMU) at 50 Hz and τ_axis from RCOU through the "
        "thrust model and F_ref. The regressor models the known parts of the path exactly "
        "rather than lumping them into one lag: the torque (RCOU samples, linear between them, "
        f"delayed by one {LOOP_S * 1000:g} ms loop) goes through the motor lag τ (first order) "
        f"and the gyro's 2-pole Butterworth at INS_GYRO_FILTER = {d['gyro_filter_hz']:g} Hz "
        "(both by matrix exponentials, exact for that input), and is then averaged over "
        "[t_{k-1}, t_{k+1}], because (ω_{k+1} - ω_{k-1}) / (t_{k+1} - t_{k-1}) is the mean of "
        "ω̇ over that interval, not its value at t_k. τ is searched on a 2 ms grid 0-0.2 s for "
        "the largest combined roll + pitch R²; b and d are linear least squares at each τ.",
        "",
        "Both sides are high-passed alike (each less its centered 0.22 s moving average) before "
        "the fit. Without that the fit fails (combined R² "
        f"{_unfiltered_note(ac)}): in forward flight and after the ACRO rolls the modelled "
        "torque stays at several tenths of a N m for a second or more while the gyro shows no "
        "angular acceleration, so something the model lacks balances it, most likely "
        "aerodynamic moments that grow with airspeed (rotor flapping). A linear filter applied "
        "to both sides leaves b unchanged and removes d and those slow moments; what is left "
        "is mainly the band above about 3 Hz, where the torque drives ω̇.",
        "",
        f"The brief's lumped model (one first-order lag τ_total on the 50 Hz samples, no filter, "
        f"no interval mean) reaches a combined R² of only {ac['lumped_curve'].max():.3f} on the "
        f"same high-passed data against {ac['r2_curve'].max():.3f} here: a first-order lag "
        "cannot produce the phase (beyond -90°) that the gyro filter and the interval mean add. "
        "delay_total_s is therefore τ plus the known delays "
        f"({ac['known_delay'] * 1000:.1f} ms: the Butterworth's low-frequency group delay "
        f"√2/(2π·{d['gyro_filter_hz']:g} Hz) and one loop), the low-frequency equivalent of the "
        "brief's τ_total.",
        "",
        *_rows(
            e,
            [
                "motor_time_constant_s",
                "delay_total_s",
                "effectiveness_roll_rad_s2_per_n_m",
                "effectiveness_pitch_rad_s2_per_n_m",
                "effectiveness_yaw_rad_s2_per_n_m",
                "inertia_xx_kg_m2",
                "inertia_yy_kg_m2",
                "inertia_zz_kg_m2",
            ],
        ),
        "",
        "What 50 Hz snapshots cannot resolve: the log samples every 20 ms (Nyquist 25 Hz), so "
        "a lag of a few ms changes the fit by less than its noise; the R² curve is flat within "
        f"{R2_TOLERANCE} over τ = {ac['flat'][0] * 1000:.0f}-{ac['flat'][1] * 1000:.0f} ms. τ is "
        "the lag of the whole ESC + motor + propeller chain, and only relative to the gyro "
        "filter and loop delays taken from the firmware; if those are off, τ absorbs the "
        "difference. The RCOU values are snapshots of a 400 Hz output, so the PWM between "
        "samples (and its aliased high-frequency part) is unknown. The flight is closed-loop: "
        "part of the torque is the controller's reaction to the measured rate, which biases a "
        "direct regression; R² near 0.5 is what remains.",
        "",
        "The inertias are 1 / b: what the thrust model's torque needs to give the measured ω̇. "
        "b is what the log determines; the inertia also carries the thrust curve's slope at "
        "hover (section 1: the measured thrust swings are smaller than the curve predicts, "
        "which would make the true torques, and so the inertias, smaller). Table 1: "
        + ", ".join(
            f"{n} {TABLE1_INERTIA[a]:g} kg m² (here {v[f'inertia_{n[1:]}_kg_m2']:.3g}, "
            f"{v[f'inertia_{n[1:]}_kg_m2'] / TABLE1_INERTIA[a]:.2f} x)"
            for n, a in (("Ixx", "roll"), ("Iyy", "pitch"), ("Izz", "yaw"))
        )
        + ". Yaw is doubtful: its R² is low, and the yaw torque also has the rotors' reaction "
        "to their own acceleration, which the model (c T only) omits.",
        "",
        _fig(figures, "actuation_r2", "R² against the motor time constant"),
        "",
        _fig(figures, "actuation_fit", "Angular acceleration and the fitted model, ACRO window"),
        "",
        "## 5. Sensor noise in flight",
        "",
        f"In the calm hover {CALM_WINDOW_S[0]:g}-{CALM_WINDOW_S[1]:g} s (inside the Loiter fit "
        f"window; {d['noise']['calm']}, ground speed under 0.2 m/s), the IMU3 gyro and "
        "accelerometer less a centered 21-sample (0.42 s) moving average; σ² is scaled by "
        "N/(N-1) (the mean takes 1/N of white noise's variance with it). The trend window is "
        "long enough to leave the 2.4-25 Hz band to the noise and short enough to follow the "
        "hover's slow attitude and position corrections (under 1 Hz). The logged values are "
        f"the Butterworth-filtered signal (INS_GYRO_FILTER = {d['gyro_filter_hz']:g} Hz; "
        "INS_ACCEL_FILTER for the accelerometer), whose equivalent noise bandwidth is "
        "1.1107 f_c, so the one-sided white-noise density is S = σ² / (1.1107 f_c), given as "
        "√S. Snapshots at 50 Hz alias everything above 25 Hz (motor and blade-pass vibration "
        "at 100 Hz and more) into the band, so the spectrum's shape is not recoverable; this "
        "is vibration plus sensor noise in flight, many times a datasheet's at-rest noise.",
        "",
        *_rows(
            e,
            [
                "gyro_noise_density_rad_s_rthz",
                "gyro_noise_density_x_rad_s_rthz",
                "gyro_noise_density_y_rad_s_rthz",
                "gyro_noise_density_z_rad_s_rthz",
                "accel_noise_density_m_s2_rthz",
                "accel_noise_density_x_m_s2_rthz",
                "accel_noise_density_y_m_s2_rthz",
                "accel_noise_density_z_m_s2_rthz",
            ],
        ),
        "",
        _fig(figures, "noise", "IMU3 in the calm hover, with the removed trend"),
        "",
        "## 6. Rotor drag, mean wind, accelerometer bias",
        "",
        "Linear least squares on the Loiter window of the body-frame horizontal specific force "
        "(mean of the three IMUs, FRD x and y) against the body-frame ground velocity: "
        "f_b = -κ (Rᵀ v_g)_xy + (Rᵀ β)_xy + bias_xy, with R the body-to-NED rotation from ATT "
        "(ZYX, interpolated, yaw unwrapped), v_g = (NTUN VelX, VelY, 0) / 100 m/s (the vertical "
        "velocity is ignored), unknowns κ, β = κ w (w the mean wind, NED), bias_x, bias_y. "
        f"rotor_drag_n_s_m = κ m, wind = β / κ. The yaw turned through {dr['yaw_span']:.0f}° "
        "in the window, which is what separates the wind from the bias.",
        "",
        *_rows(
            e,
            [
                "rotor_drag_n_s_m",
                "wind_mean_n_m_s",
                "wind_mean_e_m_s",
                "accel_bias_x_m_s2",
                "accel_bias_y_m_s2",
                "wind_residual_accel_m_s2",
            ],
        ),
        "",
        "What the data cannot resolve: the residual (`wind_residual_accel_m_s2`) mixes gusts "
        "with vibration and the model's errors, so it is only an upper bound on gust forcing. "
        "The wind is a mean over the window; the EKF estimates no wind in this log (EKF2 VWN, "
        "VWE are zero throughout), so there is nothing to check it against. The bias includes "
        "any thrust misalignment and the accelerometers' own x, y offsets, whose scale factors "
        "these windows cannot check (the IMUs disagree by a few per cent on x and y).",
        "",
        _fig(figures, "drag", "Body horizontal specific force against the drag model"),
        "",
        "## 7. Battery",
        "",
        "Least squares on both fit windows (CURR, 10 Hz) of V = V0 - R I - k CurrTot, and of the "
        "current I = I0 + k_I Σ_i T_i^1.5 (momentum theory: rotor power ∝ T^1.5) with T_i from "
        "RCOU through the thrust model, interpolated to the CURR times.",
        "",
        *_rows(
            e,
            [
                "battery_open_circuit_v",
                "battery_internal_resistance_ohm",
                "battery_discharge_v_per_mah",
                "battery_current_idle_a",
                "battery_current_coefficient_a_per_n1p5",
            ],
        ),
        "",
        "R is an effective resistance: the pack's sag has its own slow dynamics, lumped in. "
        "The flight spans only part of the discharge and a narrow band of thrust about hover, "
        "so V0 and k extrapolate poorly outside it, and I0 (the current at zero thrust) is an "
        "extrapolation far outside the data, not the vehicle's idle current.",
        "",
        _fig(figures, "battery", "Battery voltage and current against the models"),
        "",
        "## Validation",
        "",
        f"The fitted models on {VALIDATION_WINDOW_S[0]:g}-{VALIDATION_WINDOW_S[1]:g} s (Loiter), "
        "data no fit has seen:",
        "",
        "| model | R² | RMS |",
        "|---|---|---|",
        *(f"| {k.replace('_', ' ')} | {c['r2']:.3f} | {c['rms']:.3g} |" for k, c in checks.items()),
        "",
        "Units of RMS: N (thrust), rad/s² (angular acceleration), m/s² (drag), V and A "
        f"(battery). The thrust model's mean error there is {checks['thrust']['bias']:.3f} N.",
        "",
        "## What these data cannot determine",
        "",
        "- The mass and the absolute inertia: hover fixes F_ref / m, and the angular fit fixes "
        "b = (torque per unit modelled torque) / I, so both rest on m = 1.5 kg and on the "
        "firmware's thrust curve.",
        "- The thrust curve's shape (MOT_THST_EXPO) and the yaw coefficient c: taken from the "
        "firmware and the model card.",
        "- Motor lags of a few ms, and anything above the 25 Hz Nyquist frequency of the "
        "log's 50 Hz snapshots: the gyro filter and loop delays are taken from the firmware.",
        "- Wind gusts as opposed to vibration; vertical drag (the vertical velocity is not in "
        "the fit).",
        "",
        "## All entries",
        "",
        "| entry | value ± std | unit | windows (s) | method |",
        "|---|---|---|---|---|",
        *(
            f"| `{n}` | {_pm(x)} | {x.unit} | "
            f"{', '.join(f'{a:g}-{b:g}' for a, b in x.windows_s) or '-'} | {x.method} |"
            for n, x in e.items()
        ),
        "",
    ]
    return "\n".join(L)


def _unfiltered_note(ac: Mapping[str, Any]) -> str:
    ratios = ", ".join(f"{r:.1f}" for r in ac["unfiltered_inertia_ratio"])
    return (
        f"{ac['unfiltered_r2']:.2f} at its best τ, with implied inertias {ratios} x Table 1 "
        "for roll, pitch, yaw"
    )
