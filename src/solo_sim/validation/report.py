"""``solo-sim validate``: a fidelity report that can tell plants apart.

Two replays of one log window on one plant (``rate_replay``: the log's rate targets drive the
firmware's rate loop; ``replay``: the pid in Loiter's form on the log's attitude set-points,
as ``replay-log`` flies it, scored by its simulated estimate) and, per axis, the numbers of
:mod:`.metrics` against the real vehicle: rate-loop R², attitude RMS, the closed-loop
frequency response set-point -> attitude (Welch, coherence, Tischler's J), the phase at 1 Hz
and the attitude-error spectrum ratio sim/real in two bands. Every goal of issue 21 is printed
with its measured value and its bar, met or not; nothing here is tuned toward them.

The noise floor is the real vehicle against itself: J of its response on the Loiter
development window (86-150 s) against that on the validation window (150-217 s). A plant
whose J is below it cannot be told from the real vehicle by this measure.
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import plots
from ..errors import InputError
from ..files import write_text
from ..params import ARM_LENGTH_M, INERTIA_KG_M2, MASS_KG
from ..plant.config import preset
from ..runner import _json_text, out_folder
from ..trace import AXES
from ..vehicle_file import VehicleFile, vehicle_and_plant
from . import metrics as m
from .flightlog import read_attitude
from .rate_replay import RATE_AXES, RateReplay, prediction, rate_replay, read_rates
from .replay import Replay, estimate_deg, parse_window, replay
from .series import Series, csv_of

DEFAULT_WINDOW = "150:217"
FS_HZ = 10.0  # the log's ATT and RATE rate
BANDS_HZ = ((0.1, 1.0), (1.0, 4.5))
PHASE_HZ = 1.0
# The log's two Loiter windows, for its noise floor (calibration.windows: fit, validation).
FLOOR_WINDOWS_S = ((86.0, 150.0), (150.0, 217.0))
# Goals of issue 21 on 150-217 s: rate-loop R² per axis, and the ratios' bounds.
RATE_R2_BAR = {"roll": 0.75, "pitch": 0.75, "yaw": 0.9}
PHASE_BAR_DEG = 10.0
SPECTRUM_RATIO_BOUNDS = (0.5, 2.0)
RMS_RATIO_BAR = 0.7
RATE_OF = dict(zip(AXES, RATE_AXES, strict=True))


@dataclass
class Runs:
    """One plant's two replays of the window."""

    rates: RateReplay  # the plant's prediction (rate_replay.prediction): R² and J
    rates_turbulent: RateReplay  # the whole plant, turbulence drawn: its R² beside
    attitude: Replay
    estimate_deg: dict[str, np.ndarray]


def calibration_windows(path: str = "") -> tuple[str, list[tuple[float, float]]]:
    """A calibration file (default: the solo plant's) and its [meta] fit_windows_s (log
    seconds)."""
    path = path or preset("solo").calibration
    try:
        meta = tomllib.loads(Path(path).read_text(encoding="utf-8")).get("meta", {})
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"{path}: cannot read the calibration's [meta] ({exc})") from None
    return path, [(float(a), float(b)) for a, b in meta.get("fit_windows_s", [])]


def overlapping(
    fits: list[tuple[float, float]], window_s: tuple[float, float]
) -> list[tuple[float, float]]:
    """The fit windows that share more than an end point with ``window_s``."""
    return [(lo, hi) for lo, hi in fits if lo < window_s[1] and hi > window_s[0]]


def _fly(log_path: Path, window: tuple[float, float], plant: str | VehicleFile,
         progress) -> Runs:  # fmt: skip
    """Both replays on a preset or a vehicle file's plant (the rate replay on the Solo's body:
    a 3.3 log is the Solo's, and ``validate`` refuses a vehicle of another body for it)."""
    name = plant if isinstance(plant, str) else plant.name
    progress(f"rate-loop replay on the {name} plant ({window[1] - window[0]:.1f} s)")
    whole = preset(plant) if isinstance(plant, str) else vehicle_and_plant(plant)[1]
    predictor = prediction(whole)
    rates = rate_replay(log_path, window, predictor)
    # A plant without turbulence (the paper's) is its own prediction: the same flight.
    turbulent = rates if predictor == whole else rate_replay(log_path, window, whole)
    att = replay(log_path, f"{window[0]}:{window[1]}", ["pid"], "ideal", progress, plant)
    return Runs(rates, turbulent, att, estimate_deg(att, "pid"))


def _status(runs: Runs) -> dict[str, str]:
    """How each replay ended: ``ok``, or its status and reason (a run that diverged is scored on
    the part it flew)."""

    def said(status: str, reason: str) -> str:
        return status if status == "ok" else f"{status} ({reason})" if reason else status

    att, turb = runs.attitude, runs.rates_turbulent
    return {"rate_replay": said(runs.rates.status, runs.rates.reason),
            "rate_replay_with_turbulence": said(turb.status, turb.reason),
            "attitude_replay": said(att.status["pid"], att.reason["pid"])}  # fmt: skip


def _response(t: np.ndarray, u: np.ndarray, y: np.ndarray, segment: int) -> m.Response:
    return m.frequency_response(m.uniform(t, u, FS_HZ), m.uniform(t, y, FS_HZ), FS_HZ, segment)


def _segment(t: np.ndarray) -> int:
    return min(m.SEGMENT_SAMPLES, len(m.uniform(t, t, FS_HZ)))


def _response_json(r: m.Response) -> dict[str, Any]:
    return {"f_hz": r.f_hz.tolist(), "gain_db": r.gain_db.tolist(),
            "phase_deg": r.phase_deg.tolist(), "coherence": r.coherence.tolist()}  # fmt: skip


def noise_floor(log_path: Path) -> dict[str, float] | None:
    """Per axis, J of the real response on 86-150 s against the real one on 150-217 s (the
    measured side: the validation window); None when the log does not span both."""
    att = read_attitude(log_path)
    if att.t_s[0] > FLOOR_WINDOWS_S[0][0] or att.t_s[-1] < FLOOR_WINDOWS_S[1][1]:
        return None
    resp = []
    for lo, hi in FLOOR_WINDOWS_S:
        w = att.window(lo, hi)
        ref, real = _att_series(w)
        resp.append({a: _response(w.t_s, ref[a], real[a], m.SEGMENT_SAMPLES) for a in AXES})
    return {a: m.mismatch_cost(resp[0][a], resp[1][a])[0] for a in AXES}


def _att_series(w) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    from .flightlog import unwrap_deg

    real = {"roll": w.roll_deg, "pitch": w.pitch_deg, "yaw": unwrap_deg(w.yaw_deg)}
    ref = {"roll": w.des_roll_deg, "pitch": w.des_pitch_deg, "yaw": unwrap_deg(w.des_yaw_deg)}
    ref["yaw"] = ref["yaw"] + 360.0 * np.round((real["yaw"][0] - ref["yaw"][0]) / 360.0)
    return ref, real


def rate_series(rr: RateReplay) -> Series:
    return Series(rr.t_s, rr.ref_dps, rr.real_dps, rr.sim_dps)


def _scores(s: Series, axis: str) -> dict[str, Any]:
    """R², RMS (real and sim against their set-points, sim against real) and the two set-point
    -> response estimates of one axis, on the samples the simulation reached."""
    ok = np.isfinite(s.sim[axis])
    t, ref, real = s.t_s[ok], s.ref[axis][ok], s.real[axis][ok]
    sim, sim_ref = s.sim[axis][ok], s.sim_reference(axis)[ok]
    seg = _segment(t)
    real_resp, sim_resp = _response(t, ref, real, seg), _response(t, sim_ref, sim, seg)
    return {
        "r2": m.r2(real, sim),
        "rms": {
            "sim_vs_ref": m.rms(sim - sim_ref),
            "real_vs_ref": m.rms(real - ref),
            "sim_vs_real": m.rms(sim - real),
        },
        "real_resp": real_resp,
        "sim_resp": sim_resp,
        "j": m.mismatch_cost(sim_resp, real_resp),
        "error": (m.uniform(t, ref - real, FS_HZ), m.uniform(t, sim_ref - sim, FS_HZ), seg),
    }


def rate_numbers(rates: Series | RateReplay) -> dict[str, dict[str, Any]]:
    """Per axis (roll, pitch, yaw: p, q, r), the rates' scores against the real ones: R², RMS
    (deg/s) and J of the set-point -> rate response, sim against real."""
    s = rate_series(rates) if isinstance(rates, RateReplay) else rates
    out: dict[str, dict[str, Any]] = {}
    for a in AXES:
        x = _scores(s, RATE_OF[a])
        j, n = x["j"]
        out[a] = {"rate_r2": x["r2"], "rate_rms_dps": x["rms"], "rate_mismatch_cost_j": j,
                  "rate_mismatch_points": n}  # fmt: skip
    return out


def axis_numbers(
    rates: Series, attitude: Series, rates_turbulent: Series | None = None
) -> tuple[dict[str, dict[str, Any]], dict[str, Any]]:
    """Per axis, the report's numbers; and the spectra and responses for the figures."""
    out = rate_numbers(rates)
    turbulent = None if rates_turbulent is None else rate_numbers(rates_turbulent)
    figs: dict[str, Any] = {"response": {}, "error_psd": {}}
    for a in AXES:
        if turbulent is not None:
            out[a]["rate_r2_with_turbulence"] = turbulent[a]["rate_r2"]
        x = _scores(attitude, a)
        real_resp, sim_resp = x["real_resp"], x["sim_resp"]
        e_real, e_sim, seg = x["error"]
        j, n = x["j"]
        ratios = {
            f"{lo:g}-{hi:g}_hz": m.band_power(e_sim, FS_HZ, (lo, hi), seg)
            / m.band_power(e_real, FS_HZ, (lo, hi), seg)
            for lo, hi in BANDS_HZ
        }
        out[a] |= {
            "attitude_rms_deg": x["rms"],
            "response": {"real": _response_json(real_resp), "sim": _response_json(sim_resp)},
            "mismatch_cost_j": j,
            "mismatch_points": n,
            "phase_1hz_deg": {
                "real": m.phase_at(real_resp, PHASE_HZ),
                "sim": m.phase_at(sim_resp, PHASE_HZ),
            },
            "error_spectrum_ratio": ratios,
        }
        figs["response"][a] = (real_resp, sim_resp)
        figs["error_psd"][a] = (m.psd(e_real, FS_HZ, seg), m.psd(e_sim, FS_HZ, seg))
    return out, figs


def attitude_series(runs: Runs) -> Series:
    ar = runs.attitude
    return Series(ar.t_s, ar.ref, ar.real, runs.estimate_deg)


def _axis_numbers(runs: Runs) -> tuple[dict[str, dict[str, Any]], dict[str, Any]]:
    return axis_numbers(rate_series(runs.rates), attitude_series(runs),
                        rate_series(runs.rates_turbulent))  # fmt: skip


def goals(
    axes: dict[str, dict[str, Any]],
    paper: dict[str, dict[str, Any]] | None,
    floor: dict[str, float] | None,
) -> list[dict[str, Any]]:
    """Every goal of issue 21 with its measured value, its bar and whether it is met (None:
    cannot be measured here)."""
    found: list[dict[str, Any]] = []

    def add(goal: str, axis: str, value: Any, bar: str, met: bool | None) -> None:
        found.append({"goal": goal, "axis": axis, "value": value, "bar": bar, "met": met})

    for a, x in axes.items():
        add("rate-loop R²", a, x["rate_r2"], f">= {RATE_R2_BAR[a]:g}",
            bool(x["rate_r2"] >= RATE_R2_BAR[a]))  # fmt: skip
        if paper is not None:
            p = paper[a]["rate_r2"]
            add("rate-loop R² above the paper plant's", a, x["rate_r2"], f"> {p:.3f}",
                bool(x["rate_r2"] > p))  # fmt: skip
        ph = x["phase_1hz_deg"]
        d = float((ph["sim"] - ph["real"] + 180.0) % 360.0 - 180.0)  # wrapped, deg
        add("phase at 1 Hz, sim - real (deg)", a, d, f"within ±{PHASE_BAR_DEG:g}",
            bool(abs(d) <= PHASE_BAR_DEG))  # fmt: skip
        fl = None if floor is None else floor[a]
        j = x["mismatch_cost_j"]
        add("J no larger than the log's noise floor", a, j,
            "<= (no floor)" if fl is None else f"<= {fl:.1f}",
            None if fl is None or not np.isfinite(j) else bool(j <= fl))  # fmt: skip
        lo, hi = SPECTRUM_RATIO_BOUNDS
        for band, r in x["error_spectrum_ratio"].items():
            add(f"attitude-error spectrum ratio sim/real, {band}", a, r, f"in [{lo:g}, {hi:g}]",
                bool(lo <= r <= hi))  # fmt: skip
        if paper is not None:
            mine = x["attitude_rms_deg"]["sim_vs_real"]
            bar = RMS_RATIO_BAR * paper[a]["attitude_rms_deg"]["sim_vs_real"]
            add("attitude sim-vs-real RMS at most 0.7x the paper plant's (deg)", a, mine,
                f"<= {bar:.3f}", bool(mine <= bar))  # fmt: skip
    add("every identified number within its uncertainty of a second method", "all", None,
        "see the calibration report", None)  # fmt: skip
    return found


@dataclass
class Validation:
    plant: str
    window_s: tuple[float, float]
    rates: Series
    attitude: Series
    status: dict[str, str]
    axes: dict[str, dict[str, Any]]
    paper_axes: dict[str, dict[str, Any]] | None
    paper_status: dict[str, str] | None
    floor: dict[str, float] | None
    goals: list[dict[str, Any]]
    calibration: str
    fit_windows_s: list[tuple[float, float]]
    overlap: list[tuple[float, float]]
    figures: dict[str, Any]
    who: str = "sim"  # the simulation's name in the series files and figures
    extra: dict[str, Any] = field(default_factory=dict)  # more of validation.json (SITL's)
    notes: list[str] = field(default_factory=list)  # more of validation.md, after the runs


def validate(
    log_path: Path,
    window: str | None,
    plant: str | VehicleFile,
    progress: Callable[[str], None] = print,
    warn: Callable[[str], None] = print,
) -> Validation:
    """Both replays of ``window`` (log seconds, ``START:END``; default 150:217) on ``plant`` (a
    preset, or a vehicle file of the Solo's body: ``solo-sim calibrate``'s folder of log171,
    ``models/solo``), scored per axis; on a plant other than the paper's the paper plant is
    flown as well, for the goals that compare with it. ``warn`` gets one line when the window
    overlaps the calibration's fit windows (its numbers were fitted on some of the data they
    are scored on)."""
    start, end = parse_window(window or DEFAULT_WINDOW, read_attitude(log_path))
    read_rates(log_path, (start, end))  # no RATE records: an input error before any flight
    calibrated = plant == "solo" or not isinstance(plant, str)
    cal, fits = calibration_windows("" if isinstance(plant, str) else _solo_body(plant))
    overlap = overlapping(fits, (start, end))
    name = plant if isinstance(plant, str) else plant.name
    if overlap and calibrated:
        shown = ", ".join(f"{lo:g}-{hi:g}" for lo, hi in overlap)
        warn(f"the window {start:g}:{end:g} overlaps the calibration's fit windows ({shown} s): "
             f"the {name} plant is scored on data it was fitted on")  # fmt: skip
    runs = _fly(log_path, (start, end), plant, progress)
    axes, figs = _axis_numbers(runs)
    paper_axes, paper_status = None, None
    if plant != "paper":
        paper = _fly(log_path, (start, end), "paper", progress)
        paper_axes, _ = _axis_numbers(paper)
        paper_status = _status(paper)
    progress("noise floor: the real vehicle's J between 86-150 s and 150-217 s")
    floor = noise_floor(log_path)
    overlap = overlap if calibrated else []
    return Validation(name, (start, end), rate_series(runs.rates), attitude_series(runs),
                      _status(runs), axes, paper_axes, paper_status, floor,
                      goals(axes, paper_axes, floor), cal, fits,
                      overlap, figs)  # fmt: skip


def _solo_body(vf: VehicleFile) -> str:
    """A vehicle file's calibration file, refused unless it flies the Solo's body (a 3.3 log's
    replays fly Table 1's mass, arm and inertia)."""
    vehicle, plant = vehicle_and_plant(vf)
    solo = (vehicle.mass_kg in (None, MASS_KG) and vehicle.arm_length_m in (None, ARM_LENGTH_M)
            and plant.inertia_kg_m2 in (None, INERTIA_KG_M2))  # fmt: skip
    if not solo or not plant.calibration:
        raise InputError(f"--vehicle: {vf.path}: a 3.3 log is the Solo's (log171.bin): validate "
                         "flies it on a calibrated solo plant of Table 1's body (mass, arm, "
                         "inertia), such as models/solo")  # fmt: skip
    return plant.calibration


def write_validation(v: Validation, log_path: Path, out_dir: Path) -> Path:
    """``validation.md``, ``validation.json``, ``attitude_series.csv``, ``rate_series.csv`` and
    ``figures/validation_*`` in ``out_dir``."""
    with out_folder(out_dir):
        write_text(out_dir / "rate_series.csv", csv_of(v.rates, RATE_AXES, "dps", v.who))
        write_text(out_dir / "attitude_series.csv", csv_of(v.attitude, AXES, "deg", v.who))
        payload = {
            "log": str(log_path), "plant": v.plant, "window_s": list(v.window_s),
            "calibration": v.calibration, "calibration_fit_windows_s": v.fit_windows_s,
            "window_overlaps_fit": bool(v.overlap),
            "status": v.status, "paper_status": v.paper_status,
            "axes": v.axes, "paper_axes": v.paper_axes, "noise_floor_j": v.floor,
            "goals": v.goals, **v.extra,
        }  # fmt: skip
        write_text(out_dir / "validation.json", _json_text(payload))
        figs = _figures(v, out_dir / "figures")
        report = out_dir / "validation.md"
        write_text(report, _markdown(v, log_path, figs))
    return report


def _figures(v: Validation, out: Path) -> list[Path]:
    label = "simulated" if v.who == "sim" else v.who
    paths = []
    for s, axes, unit, name in ((v.rates, RATE_AXES, "deg/s", "validation_rates"),
                                (v.attitude, AXES, "deg", "validation_attitude")):  # fmt: skip
        paths += plots.log_series(s.t_s, s.ref, s.real, s.sim, axes, unit, out, name, label,
                                  s.sim_ref)  # fmt: skip
    paths += plots.bode(v.figures["response"], m.COHERENCE_MIN, out, "validation_bode", label)
    paths += plots.error_spectra(v.figures["error_psd"], BANDS_HZ, out, "validation_spectra",
                                 label)  # fmt: skip
    return [p for p in paths if p.suffix == ".png"]


def _num(x: Any, fmt: str = ".3f") -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "–"
    return format(x, fmt)


def _markdown(v: Validation, log_path: Path, figs: list[Path]) -> str:
    lo, hi = v.window_s
    fits = ", ".join(f"{a:g}-{b:g}" for a, b in v.fit_windows_s) or "none stated"
    what = "SITL replay (ArduCopter flying" if v.who == "sitl" else "validation of"
    lines = [
        f"# solo-sim: {what} the `{v.plant}` plant{')' if v.who == 'sitl' else ''} on "
        f"`{log_path}`, {lo:g}-{hi:g} s",
        "",
        f"The solo plant's calibration: `{v.calibration}`, fitted on {fits} s (its [meta] "
        "fit_windows_s).",
    ]
    if v.overlap:
        lines += ["", f"**Warning: this window overlaps the calibration's fit windows "
                  f"({', '.join(f'{a:g}-{b:g}' for a, b in v.overlap)} s): the solo plant is "
                  "scored here on data it was fitted on.**"]  # fmt: skip
    floor = (
        "not computed (the log does not span 86-217 s)"
        if v.floor is None
        else ", ".join(f"{a} {_num(v.floor[a], '.1f')}" for a in AXES)
    )
    runs = (
        []
        if v.who != "sim"
        else [
            "",
            f"Runs: rate-loop replay {v.status['rate_replay']} (with turbulence: "
            f"{v.status['rate_replay_with_turbulence']}), attitude replay "
            f"{v.status['attitude_replay']}"
            + (
                ""
                if v.paper_status is None
                else f"; the paper plant's: {v.paper_status['rate_replay']}"
                f", {v.paper_status['attitude_replay']}"
            )
            + ". A run that did not finish is scored on the part it flew. The rate-loop replay "
            "scores the plant's prediction, its turbulence's random draw off (a draw cannot be the "
            "day's gusts); the R² of the whole plant, turbulence drawn, is beside it. Noise floor "
            "(the real "
            f"vehicle's own J, 86-150 s against 150-217 s): {floor}.",
        ]
    )
    lines += runs or ["", *v.notes, "", f"Noise floor (the real vehicle's own J, 86-150 s "
                                        f"against 150-217 s): {floor}."]  # fmt: skip
    lines += [
        "",
        "| axis | rate R² (with turbulence) | rate J | rate RMS sim/real vs ref (deg/s) "
        "| att RMS sim/real vs ref (deg) | att RMS sim vs real (deg) | J (n) "
        "| phase 1 Hz sim/real (deg) "
        "| err spectrum ratio 0.1-1 / 1-4.5 Hz |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for a, x in v.axes.items():
        rr, at, ph, sr = (x["rate_rms_dps"], x["attitude_rms_deg"], x["phase_1hz_deg"],
                          list(x["error_spectrum_ratio"].values()))  # fmt: skip
        lines.append(
            f"| {a} | {_num(x['rate_r2'])} ({_num(x.get('rate_r2_with_turbulence'))}) | "
            f"{_num(x['rate_mismatch_cost_j'], '.1f')} | "
            f"{_num(rr['sim_vs_ref'], '.2f')} / "
            f"{_num(rr['real_vs_ref'], '.2f')} | {_num(at['sim_vs_ref'])} / "
            f"{_num(at['real_vs_ref'])} | {_num(at['sim_vs_real'])} | "
            f"{_num(x['mismatch_cost_j'], '.1f')} ({x['mismatch_points']}) | "
            f"{_num(ph['sim'], '.1f')} / {_num(ph['real'], '.1f')} | "
            f"{_num(sr[0], '.2f')} / {_num(sr[1], '.2f')} |"
        )
    if v.paper_axes is not None:
        lines += ["", "The paper plant on the same window, for the goals that compare with it: "
                  + "; ".join(f"{a} rate R² {_num(x['rate_r2'])}, att RMS vs real "
                              f"{_num(x['attitude_rms_deg']['sim_vs_real'])} deg"
                              for a, x in v.paper_axes.items()) + "."]  # fmt: skip
    lines += [
        "",
        "## Goals (issue 21; their bars are set for 150-217 s, reported whatever they are)",
        "",
        "| goal | axis | measured | bar | met |",
        "|---|---|---|---|---|",
    ]
    for g in v.goals:
        met = {True: "yes", False: "**no**", None: "–"}[g["met"]]
        lines.append(f"| {g['goal']} | {g['axis']} | {_num(g['value'])} | {g['bar']} | {met} |")
    lines += [
        "",
        "See docs/validation.md for what each number means.",
        "",
        *(f"![{p.stem}](figures/{p.name})" for p in figs),
        "",
    ]
    return "\n".join(lines)


def summary_lines(v: Validation) -> list[str]:
    """The goals as the command prints them."""
    met = {True: "met", False: "NOT met", None: "not measured"}
    return [f"{g['goal']} [{g['axis']}]: {_num(g['value'])} ({g['bar']}): {met[g['met']]}"
            for g in v.goals]  # fmt: skip
