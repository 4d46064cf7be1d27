"""Fits 3-4: actuation lag and effectiveness."""

from __future__ import annotations

import math

import numpy as np

from ..linalg import expm
from ..params import INERTIA_KG_M2, YAW_COEFFICIENT_M
from .entries import Calibration, Entry
from .signals import RATE_IMU, _pwm, _volt
from .stats import _Design
from .thrust import ThrustModel, body_torques
from .windows import FIT_WINDOWS_S, Records, _segments

LOOP_S = 1.0 / 400.0  # ArduCopter 3.3's fast loop on a Pixhawk: one loop of delay
TAU_GRID_S = np.round(np.arange(0.0, 0.2 + 1e-9, 0.002), 6)
R2_TOLERANCE = 0.002  # τ_total whose combined R² is within this of the best: the "flat" range
HIGHPASS_SAMPLES = 11  # centered moving average, 0.22 s: removed before the actuation fit

AXES = ("roll", "pitch", "yaw")
TABLE1_INERTIA = dict(zip(AXES, INERTIA_KG_M2, strict=True))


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
    return expm(m[:, None] * durations[None, :, None, None])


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
