"""Fit 7: the battery."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..errors import InputError
from .actuation import _lag
from .entries import Calibration, Entry
from .signals import _pwm
from .stats import _bootstrap_std, _Design, _r2, _rms, _wls
from .thrust import ThrustModel
from .windows import (
    DISARMED_WINDOW_S,
    FIT_WINDOWS_S,
    PathLike,
    Records,
    _segments,
    disarmed_samples,
)

# Time constants (s) tried for the logged current's lag behind the thrust: BATT_MONITOR = 5,
# the Solo's smart battery, reports its own fuel gauge's averaged current over SMBus.
CURRENT_LAG_GRID_S = np.round(np.arange(0.0, 2.0001, 0.05), 3)


def _battery_rows(
    seg: Mapping, model: ThrustModel, f_ref: float, lags_s: np.ndarray = CURRENT_LAG_GRID_S
) -> tuple:
    """CURR times, Volt (V), Curr (A), CurrTot (mAh) and Σ T_i^1.5 (N^1.5) from RCOU through
    the thrust model, first-order lagged by each of ``lags_s`` on RCOU's grid: (len(lags), N)."""
    c = seg["CURR"]
    t = c["t_s"]
    volt, curr, used = c["Volt"] / 100.0, c["Curr"] / 100.0, c["CurrTot"]
    tr = seg["RCOU"]["t_s"]
    thrust = f_ref * model.shape(_pwm(seg), np.interp(tr, t, volt)[:, None])
    t15 = np.sum(np.clip(thrust, 0.0, None) ** 1.5, axis=-1)
    lagged = _lag(t15[:, None], tr, np.atleast_1d(lags_s))[:, :, 0]
    return t, volt, curr, used, np.stack([np.interp(t, tr, y) for y in lagged])


def _idle_current(records: Records, path: PathLike) -> tuple[float, float, int]:
    """Mean CURR.Curr (A) on the ground before arming, its standard error from 1 s means, and
    the number of samples: the avionics' draw, what is left of the current at zero thrust."""
    c = disarmed_samples(records).get("CURR", {})
    t = np.asarray(c.get("t_s", []))
    if len(t) == 0:
        raise InputError(
            f"{path}: no CURR records before arming "
            f"({DISARMED_WINDOW_S[0]:g}-{DISARMED_WINDOW_S[1]:g} s)"
        )
    i = c["Curr"] / 100.0
    blocks = np.floor(t).astype(int)
    means = np.array([i[blocks == b].mean() for b in np.unique(blocks)])
    sd = float(means.std(ddof=1) / np.sqrt(len(means))) if len(means) > 1 else float(i.std())
    return float(i.mean()), sd, len(t)


def fit_battery(
    records: Records, model: ThrustModel, f_ref: float, path: PathLike = "log"
) -> Calibration:
    """V = V0 - R I - k CurrTot and I = I0 + k_I Σ T_i^1.5 on both fit windows (CURR, 10 Hz),
    with I0 measured on the ground before arming, not fitted (it is the draw at zero thrust,
    far outside the thrusts that flight spans)."""
    i0, i0_sd, n0 = _idle_current(records, path)
    rows = [(w, _battery_rows(seg, model, f_ref)) for w, seg in enumerate(_segments(records))]
    t, volt, curr, used = (np.concatenate([r[i] for _, r in rows]) for i in range(4))
    t15 = np.concatenate([r[4] for _, r in rows], axis=1)  # (lags, N)
    design = _Design.of([(r[0], w) for w, r in rows])
    xv = np.stack([np.ones_like(t), -curr, -used], axis=-1)
    y = curr - i0

    def current_fit(w: np.ndarray | None) -> tuple[int, float]:
        """(index of the lag, k_I): the lag whose one-parameter LS leaves the least residual."""
        ww = np.ones_like(t) if w is None else w
        k = np.sum(ww * t15 * y, axis=1) / np.sum(ww * t15 * t15, axis=1)
        sse = np.sum(ww * (y - k[:, None] * t15) ** 2, axis=1)
        j = int(np.argmin(sse))
        return j, float(k[j])

    def estimate(w: np.ndarray | None) -> np.ndarray:
        j, k = current_fit(w)
        return np.concatenate([_wls(xv, volt, w), [k, CURRENT_LAG_GRID_S[j]]])

    est = estimate(None)
    sd = _bootstrap_std(estimate, design)
    # The lag is found on a grid: never less than the grid's own quantisation error.
    sd[4] = max(sd[4], float(np.diff(CURRENT_LAG_GRID_S[:2])[0]) / np.sqrt(12.0))
    j = int(np.flatnonzero(CURRENT_LAG_GRID_S == est[4])[0])
    fv, fi = xv @ est[:3], i0 + est[3] * t15[j]
    # The free-intercept fit without the lag (the method before), for the report.
    free = _wls(np.stack([np.ones_like(t), t15[0]], axis=-1), curr)
    fi_free = free[0] + free[1] * t15[0]
    qv = (
        f"R² {_r2(volt, fv):.3f}, RMS {_rms(volt - fv) * 1000:.0f} mV, n {len(t)} (CURR 10 Hz), "
        f"{design.n_blocks} blocks; R is an effective (sag) resistance"
    )
    r2_no_lag = _r2(curr, i0 + est[3] * t15[0])
    qi = (
        f"R² {_r2(curr, fi):.3f}, RMS {_rms(curr - fi):.2f} A, n {len(t)} (R² {r2_no_lag:.3f} "
        f"without the lag); with I0 fitted and no lag (as before): I0 {free[0]:.1f} A, k_I "
        f"{free[1]:.3g}, R² {_r2(curr, fi_free):.3f}"
    )
    mv = "LS of V = V0 - R I - k CurrTot (CURR.Volt, Curr, CurrTot)"
    mi = (
        "LS of I - I0 = k_I lag_τ(Σ T_i^1.5) (CURR.Curr; T_i from RCOU through the thrust "
        "model; I0 measured disarmed; τ the logged current's lag, on a 0.05 s grid 0-2 s)"
    )
    lo, hi = DISARMED_WINDOW_S
    wins = FIT_WINDOWS_S
    e = {
        "battery_open_circuit_v": Entry(float(est[0]), "V", f"V0, {mv}", qv, float(sd[0]), wins),
        "battery_internal_resistance_ohm": Entry(
            float(est[1]), "ohm", f"R, {mv}", qv, float(sd[1]), wins
        ),
        "battery_discharge_v_per_mah": Entry(
            float(est[2]), "V/mAh", f"k, {mv}", qv, float(sd[2]), wins
        ),
        "battery_current_idle_a": Entry(
            i0,
            "A",
            f"I0: mean CURR.Curr on the ground, disarmed, {lo:g}-{hi:g} s (before the ARMED "
            "event; ground data, neither a fit window nor the validation window)",
            f"n {n0}; std: standard error of the 1 s means",
            i0_sd,
            (DISARMED_WINDOW_S,),
        ),
        "battery_current_coefficient_a_per_n1p5": Entry(
            float(est[3]),
            "A/N^1.5",
            f"k_I, {mi} (momentum theory: P ∝ T^1.5)",
            qi,
            float(sd[3]),
            wins,
        ),
        "battery_current_sensor_lag_s": Entry(
            float(est[4]),
            "s",
            f"τ, {mi}: the smart battery's averaging (BATT_MONITOR = 5, SMBus); a property of "
            "the log's current, not of the plant's",
            qi,
            float(sd[4]),
            wins,
        ),
    }
    detail = {"t": t, "volt": volt, "curr": curr, "fit_v": fv, "fit_i": fi, "lag_index": j}
    return Calibration(e, {"battery": detail})
