"""Figures matching the paper's, from Traces: PNG (300 dpi) and SVG, sized for a paper column.

Single-column figures are 3.5 in wide and double-column ones 7.16 in (IEEE), with 7-8 pt text, so
they are readable printed at that size. Angles are shown in degrees (the edge), rates in deg/s.
"""

import math
from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from .controllers import display_name
from .files import staged
from .metrics import axis_error
from .trace import AXES, Trace

COLUMN_IN, DOUBLE_IN = 3.5, 7.16
DEG = 180.0 / math.pi
RATES = {"roll": "p", "pitch": "q", "yaw": "r"}
ZOOM_LIMIT_DEG = 10.0  # fig. 10 scales to the controllers whose yaw error stays within this
STYLE = {
    "font.size": 7,
    "axes.titlesize": 7,
    "axes.labelsize": 7,
    "legend.fontsize": 6,
    "xtick.labelsize": 6,
    "ytick.labelsize": 6,
    "lines.linewidth": 0.8,
    "axes.grid": True,
    "grid.linewidth": 0.3,
    "savefig.dpi": 300,
    "svg.hashsalt": "solo-sim",  # stable SVG ids: the same data give the same file
}
COLORS = {"atsmc": "C3", "smc": "C0", "atsm": "C2", "aqcsm": "C4", "pid": "C1"}

Runs = Mapping[tuple[str, str], Trace]  # (scenario, controller) -> trace


def _save(fig, out_dir: Path, name: str) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / f"{name}.png", out_dir / f"{name}.svg"]
    for p in paths:
        with staged(p) as tmp:
            fig.savefig(tmp, format=p.suffix[1:], bbox_inches="tight",
                        metadata={"Date": None} if p.suffix == ".svg" else None)  # fmt: skip
    plt.close(fig)
    return paths


def _color(controller: str, i: int) -> str:
    return COLORS.get(controller, f"C{5 + i}")


def attitude_response(
    trace: Trace,
    title: str,
    out_dir: Path,
    name: str,
    baseline: Trace | None = None,
    baseline_label: str = "nominal",
) -> list[Path]:
    """Angles against references (left) and body rates (right), one row per axis."""
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(3, 2, figsize=(COLUMN_IN, 3.6), sharex=True, layout="constrained")
        t = trace["t_s"]
        for r, axis in enumerate(AXES):
            a, b = ax[r, 0], ax[r, 1]
            if baseline is not None:
                a.plot(baseline["t_s"], baseline[axis] * DEG, "k:", lw=0.7, label=baseline_label)
                b.plot(
                    baseline["t_s"], baseline[RATES[axis]] * DEG, "k:", lw=0.7, label=baseline_label
                )
            a.plot(t, trace[f"{axis}_ref"] * DEG, "k--", lw=0.6, label="reference")
            a.plot(t, trace[axis] * DEG, "C3", label="response")
            b.plot(t, trace[RATES[axis]] * DEG, "C0")
            a.set_ylabel(f"{axis} (deg)")
            b.set_ylabel(f"{RATES[axis]} (deg/s)")
        ax[0, 0].legend(loc="best")
        if baseline is not None:
            ax[0, 1].legend(loc="best")
        for c in range(2):
            ax[2, c].set_xlabel("time (s)")
        fig.suptitle(title)
        return _save(fig, out_dir, name)


def torques_with_inset(
    trace: Trace, title: str, out_dir: Path, name: str, window_s: tuple[float, float]
) -> list[Path]:
    """Control torques, with an inset zoomed on ``window_s`` to show the switching."""
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(3, 1, figsize=(COLUMN_IN, 3.6), sharex=True, layout="constrained")
        t = trace["t_s"]
        sel = (t >= window_s[0]) & (t <= window_s[1])
        for r, axis in enumerate(AXES):
            tau = trace[f"tau_{axis}"]
            ax[r].plot(t, tau, "C3", lw=0.5)
            ax[r].set_ylabel(f"τ {axis} (N m)")
            ins = ax[r].inset_axes([0.62, 0.55, 0.36, 0.4])
            ins.plot(t[sel], tau[sel], "C3", lw=0.6, marker=".", ms=1.5)
            ins.tick_params(labelsize=5)
            ins.grid(True, lw=0.2)
        ax[2].set_xlabel("time (s)")
        fig.suptitle(title)
        return _save(fig, out_dir, name)


def torques_side_by_side(
    runs: Runs, scenario: str, controllers: list[str], out_dir: Path, name: str
) -> list[Path]:
    """Each controller's torques in its own column, same scales: the chattering side by side."""
    with plt.rc_context(STYLE):
        n = len(controllers)
        fig, ax = plt.subplots(
            3,
            n,
            figsize=(DOUBLE_IN, 3.4),
            sharex=True,
            sharey="row",
            layout="constrained",
            squeeze=False,
        )
        for c, ctl in enumerate(controllers):
            tr = runs[(scenario, ctl)]
            for r, axis in enumerate(AXES):
                ax[r, c].plot(tr["t_s"], tr[f"tau_{axis}"], _color(ctl, c), lw=0.4)
                if c == 0:
                    ax[r, c].set_ylabel(f"τ {axis} (N m)")
            ax[0, c].set_title(display_name(ctl))
            ax[2, c].set_xlabel("time (s)")
        fig.suptitle(f"Control torques, {scenario} scenario")
        return _save(fig, out_dir, name)


def roll_pitch_all(
    runs: Runs, scenarios: list[str], controllers: list[str], out_dir: Path, name: str
) -> list[Path]:
    """Roll and pitch angles and rates of every controller, one row per scenario."""
    cols = (("roll", "deg"), ("pitch", "deg"), ("p", "deg/s"), ("q", "deg/s"))
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(
            len(scenarios),
            4,
            figsize=(DOUBLE_IN, 1.5 * len(scenarios) + 0.6),
            sharex=True,
            layout="constrained",
            squeeze=False,
        )
        for r, scn in enumerate(scenarios):
            for c, (col, unit) in enumerate(cols):
                a = ax[r, c]
                first = runs[(scn, controllers[0])]
                if col in ("roll", "pitch"):
                    a.plot(
                        first["t_s"], first[f"{col}_ref"] * DEG, "k--", lw=0.6, label="reference"
                    )
                for i, ctl in enumerate(controllers):
                    tr = runs[(scn, ctl)]
                    a.plot(
                        tr["t_s"],
                        tr[col] * DEG,
                        color=_color(ctl, i),
                        lw=0.6,
                        label=display_name(ctl),
                    )
                a.set_ylabel(f"{col} ({unit})")
                if r == 0:
                    a.set_title(col)
            ax[r, 0].annotate(
                scn, xy=(0.02, 0.9), xycoords="axes fraction", fontsize=6, weight="bold"
            )
        for c in range(4):
            ax[-1, c].set_xlabel("time (s)")
        fig.legend(
            *ax[0, 0].get_legend_handles_labels(),
            loc="outside upper center",
            ncols=len(controllers) + 1,
        )
        return _save(fig, out_dir, name)


def yaw_error_zoom(
    runs: Runs,
    scenarios: list[str],
    controllers: list[str],
    out_dir: Path,
    name: str,
    window_s: tuple[float, float],
) -> list[Path]:
    """Steady-state yaw tracking error of every controller, zoomed on ``window_s``."""
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(
            len(scenarios),
            1,
            figsize=(COLUMN_IN, 1.2 * len(scenarios) + 0.5),
            sharex=True,
            layout="constrained",
            squeeze=False,
        )
        for r, scn in enumerate(scenarios):
            bounded, off_scale = [], []
            for i, ctl in enumerate(controllers):
                tr = runs[(scn, ctl)]
                t = tr["t_s"]
                sel = (t >= window_s[0]) & (t <= window_s[1])
                e = axis_error(tr, "yaw")[sel] * DEG
                ax[r, 0].plot(t[sel], e, color=_color(ctl, i), lw=0.6, label=display_name(ctl))
                if e.size and np.abs(e).max() <= ZOOM_LIMIT_DEG:
                    bounded.append(e)
                else:
                    off_scale.append(display_name(ctl))
            # A zoom: a controller that lost yaw (tens of degrees) would hide the others.
            if bounded and off_scale:
                lo = min(e.min() for e in bounded)
                hi = max(e.max() for e in bounded)
                pad = 0.1 * (hi - lo) + 1e-3
                ax[r, 0].set_ylim(lo - pad, hi + pad)
                ax[r, 0].annotate(f"{', '.join(off_scale)}: off scale (> {ZOOM_LIMIT_DEG:g} deg)",
                                  xy=(0.99, 0.04), xycoords="axes fraction", ha="right",
                                  fontsize=5)  # fmt: skip
            ax[r, 0].set_ylabel("yaw error (deg)")
            ax[r, 0].set_title(scn)
        ax[-1, 0].set_xlabel("time (s)")
        fig.legend(*ax[0, 0].get_legend_handles_labels(), loc="outside upper center", ncols=3)
        return _save(fig, out_dir, name)


def replay_attitude(
    t_s: np.ndarray,
    real: Mapping[str, np.ndarray],
    ref: Mapping[str, np.ndarray],
    sims: Mapping[str, Trace],
    out_dir: Path,
    name: str,
) -> list[Path]:
    """Real Solo attitude, its set-points and each simulated controller's attitude, per axis."""
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(3, 1, figsize=(DOUBLE_IN, 4.2), sharex=True, layout="constrained")
        for r, axis in enumerate(AXES):
            a = ax[r]
            a.plot(t_s, ref[axis], "k--", lw=0.6, label="set-point (log)")
            a.plot(t_s, real[axis], "k", lw=0.9, label="real Solo (log)")
            for i, (ctl, tr) in enumerate(sims.items()):
                y = tr[axis] * DEG
                if axis == "yaw":  # unwrapped, on the same turn as the logged yaw
                    y = np.degrees(np.unwrap(tr[axis]))
                    y += 360.0 * np.round((real[axis][0] - y[0]) / 360.0)
                a.plot(
                    tr["t_s"] + t_s[0],
                    y,
                    color=_color(ctl, i),
                    lw=0.6,
                    label=f"simulated {display_name(ctl)}",
                )
            a.set_ylabel(f"{axis} (deg)")
        ax[-1].set_xlabel("log time (s)")
        fig.legend(
            *ax[0].get_legend_handles_labels(), loc="outside upper center", ncols=len(sims) + 2
        )
        return _save(fig, out_dir, name)


def log_series(
    t_s: np.ndarray,
    ref: Mapping[str, np.ndarray],
    real: Mapping[str, np.ndarray],
    sim: Mapping[str, np.ndarray],
    axes: tuple[str, ...],
    unit: str,
    out_dir: Path,
    name: str,
    sim_label: str = "simulated",
    sim_ref: Mapping[str, np.ndarray] | None = None,
    real_label: str = "real Solo",
) -> list[Path]:
    """Per axis, at the log's sample times: the set-point, the real vehicle (``real_label``) and
    the simulation (``sim_label``), and the simulation's own set-point where it made one
    (``sim_ref``)."""
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(len(axes), 1, figsize=(DOUBLE_IN, 4.2), sharex=True,
                               layout="constrained")  # fmt: skip
        for a, axis in zip(ax, axes, strict=True):
            a.plot(t_s, ref[axis], "k--", lw=0.5, label="set-point (log)")
            a.plot(t_s, real[axis], "k", lw=0.8, label=f"{real_label} (log)")
            if sim_ref is not None:
                a.plot(t_s, sim_ref[axis], "--", color="C1", lw=0.5, label=f"{sim_label} set-point")
            a.plot(t_s, sim[axis], color="C1", lw=0.6, label=sim_label)
            a.set_ylabel(f"{axis} ({unit})")
        ax[-1].set_xlabel("log time (s)")
        fig.legend(*ax[0].get_legend_handles_labels(), loc="outside upper center",
                   ncols=3 if sim_ref is None else 4)  # fmt: skip
        return _save(fig, out_dir, name)


def bode(responses: Mapping[str, tuple], coherence_min: float, out_dir: Path, name: str,
         sim_label: str = "simulated", real_label: str = "real Solo"):  # fmt: skip
    """Per axis (columns): gain (dB), phase (deg) and coherence of the real and the simulated
    set-point -> attitude response (``validation.metrics.Response`` pairs); the coherence gate
    of the mismatch cost as a dotted line."""
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(3, len(responses), figsize=(DOUBLE_IN, 4.8), sharex=True,
                               squeeze=False, layout="constrained")  # fmt: skip
        for c, (axis, pair) in enumerate(responses.items()):
            for resp, label, style in zip(pair, (real_label, sim_label), ("k", "C1"),
                                          strict=True):  # fmt: skip
                ax[0, c].semilogx(resp.f_hz, resp.gain_db, color=style, label=label)
                ax[1, c].semilogx(resp.f_hz, resp.phase_deg, color=style)
                ax[2, c].semilogx(resp.f_hz, resp.coherence, color=style)
            ax[2, c].axhline(coherence_min, color="k", ls=":", lw=0.5)
            ax[0, c].set_title(axis)
            ax[2, c].set_xlabel("frequency (Hz)")
        for r, label in enumerate(("gain (dB)", "phase (deg)", "coherence γ²")):
            ax[r, 0].set_ylabel(label)
        fig.legend(*ax[0, 0].get_legend_handles_labels(), loc="outside upper center", ncols=2)
        return _save(fig, out_dir, name)


def error_spectra(spectra: Mapping[str, tuple], bands_hz, out_dir: Path, name: str,
                  sim_label: str = "simulated"):  # fmt: skip
    """Per axis: the attitude-error power spectral density (deg²/Hz) of the real vehicle and of
    the simulation (``((f, psd), (f, psd))`` pairs), the ratio's bands shaded."""
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(1, len(spectra), figsize=(DOUBLE_IN, 2.2), squeeze=False,
                               layout="constrained")  # fmt: skip
        for a, (axis, pair) in zip(ax[0], spectra.items(), strict=True):
            for (f, p), label, style in zip(pair, ("real Solo", sim_label), ("k", "C1"),
                                            strict=True):  # fmt: skip
                a.loglog(f[1:], p[1:], color=style, label=label)
            for i, (lo, hi) in enumerate(bands_hz):
                a.axvspan(lo, hi, color=f"C{i}", alpha=0.08, lw=0)
            a.set_title(axis)
            a.set_xlabel("frequency (Hz)")
        ax[0, 0].set_ylabel("error PSD (deg²/Hz)")
        fig.legend(*ax[0, 0].get_legend_handles_labels(), loc="outside upper center", ncols=2)
        return _save(fig, out_dir, name)
