"""Figures (PNG and SVG, the style of solo_sim.plots); matplotlib is imported lazily."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..files import write_bytes
from .actuation import AXES, R2_TOLERANCE
from .entries import Calibration
from .progress import tick
from .windows import ACRO_WINDOW_S, CALM_WINDOW_S, VALIDATION_WINDOW_S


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
        write_bytes(path, buf.getvalue())
        paths.append(path)
    plt.close(fig)
    tick(f"figures: {name} written")  # about a second each: the slowest stage on log171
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
    """One figure per fit: thrust, actuation (R² curve and time series), noise, drag, battery,
    flapping, turbulence."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..plots import COLUMN_IN, DOUBLE_IN, STYLE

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
                a.plot(nz["tc"], nz[kind]["trend"][:, i], "C3", lw=0.8, label="0.1 s quadratic fit")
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

        # Blade flapping: the 1 s-mean torque the motors hold against the airspeed
        fl = d["flapping"]
        fig, ax = plt.subplots(1, 2, figsize=(DOUBLE_IN, 2.4), layout="constrained")
        for i, (axn, comp, sign) in enumerate((("roll", 1, 1.0), ("pitch", 0, -1.0))):
            for key, colour, label in (("loiter", "k", "Loiter"), ("acro", "C0", "ACRO")):
                w = fl[key]
                x = sign * w["rows"]["sv"][:, comp]
                p = w["p"]
                # The torque less the fitted nuisances: what the airspeed term alone explains.
                y = w["rows"]["torque"][:, i] + p[1 + i] - p[3 + i] * w["rows"]["domega"][:, i]
                ax[i].plot(x, y, ".", color=colour, ms=2, label=f"{label} (1 s means)")
                xs = np.array([x.min(), x.max()])
                ax[i].plot(xs, p[0] * xs, color=colour, lw=0.8, label=f"{label}: k = {p[0]:.3f}")
            ax[i].set_xlabel(("s v_y" if axn == "roll" else "-s v_x") + " (m/s)")
            ax[i].set_ylabel(f"motor {axn} torque (N m)")
        ax[0].legend(loc="upper left", fontsize=5)
        fig.suptitle(
            f"Blade flapping: k_f = {cal.entries['flapping_n_m_s_m'].value:.3f} N m s/m "
            "(Loiter 86-150 s; ACRO 217.2-239 s fitted on its own)"
        )
        figs["flapping"] = _save_figure(fig, out_dir, "flapping")

        # Turbulence: each segment's W20, the median and the calm hover
        tb = d["turbulence"]
        fig, ax = plt.subplots(figsize=(COLUMN_IN, 2.2), layout="constrained")
        ax.axvspan(*CALM_WINDOW_S, color="0.9", lw=0, zorder=0)
        ax.semilogy(tb["t"] + 0.5 * tb["segment_s"], tb["w20"], "k.", label="4 s segments")
        w20 = cal.entries["turbulence_w20_m_s"].value
        ax.axhline(w20, color="C3", lw=0.8, label=f"median {w20:.1f} m/s")
        ax.set_xlabel("log time (s)")
        ax.set_ylabel("W20 read from d (m/s)")
        ax.legend(loc="upper right", fontsize=5)
        ax.set_title("Turbulence (upper bound; grey: calm hover)", fontsize=7)
        figs["turbulence"] = _save_figure(fig, out_dir, "turbulence")
    return figs
