"""Fit 7: the battery."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .entries import Calibration, Entry
from .signals import _interp_pwm
from .stats import _bootstrap_std, _Design, _r2, _rms, _wls
from .thrust import ThrustModel
from .windows import FIT_WINDOWS_S, Records, _segments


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
