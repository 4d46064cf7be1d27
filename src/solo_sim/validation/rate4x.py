"""``solo-sim validate LOG --vehicle DIR`` on an ArduCopter 4.x log: the twin's rate loop, scored
on the windows its calibration held out.

What is flown. The log's rate targets (RATE.RDes/PDes/YDes) through ArduCopter 4.x's rate PID
and mixer (the log's own ATC_RAT_* and MOT_* parameters) into the twin's actuation: its thrust
model and F_ref, each mode's thrust slope and lag, the rotors' spin-up reaction on yaw, its
frame's torques over its inertia (``calibration/rate_response4x.py``: the model ``calibrate``
fits, here with the numbers of the twin's ``vehicle.toml``, as ``solo-sim run --vehicle`` flies
them), the gyro's filter fed back; one shot per window, from the measured gyro at its start. The
MuJoCo plant is not flown: its firmware chain is ArduCopter 3.3's (``plant/motors.py``); the
MuJoCo twin meets 4.x's own firmware in SITL (``solo-sim sitl --vehicle``).

What is scored, per axis (p, q, r), against the rate loop's gyro (IMU, 50 Hz snapshots):

* on the held-out **excitation** windows (ACRO, AUTOTUNE, ...: ``calibration/segments.py``'s
  last thirds), together: R² of the simulated rates against the real ones, their RMS
  difference, and Tischler's mismatch cost J of the target -> rate frequency response (Welch over
  the windows' 64-sample segments, none spanning two windows; gated at the real response's
  coherence 0.6, over the frequencies the targets excited, :data:`INPUT_POWER_FRACTION`;
  ``metrics.mismatch_cost``);
* on the held-out **hover**: the same R², reported without a bar, beside its floor, the R² of
  the logged targets themselves against the rates: what a replay that tracked its targets
  perfectly would score. A hover's rates answer the gusts more than the targets (on the SITL
  logs its floor is below 0 on roll and pitch), and a replay driven by the targets cannot
  predict gusts;
* the **uncalibrated twin** beside it: the same airframe with the thrust model alone (every
  slope 1, every lag 0): the numbers ``calibrate`` fitted must beat it.

Goals (each with its value and bar in validation.json): R² on the held-out excitation at least
:data:`R2_BAR` (issue 23's bar), above the uncalibrated twin's, and J at most :data:`J_BAR`.
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .. import plots
from ..calibration import segments
from ..calibration.airframe import META_KEYS, YAW_SOURCE, Airframe
from ..calibration.compat import RECORD_TYPES_4X, params_as_33, records_as_33
from ..calibration.frame import frame_of
from ..calibration.rate_response import LOOP_HZ
from ..calibration.rate_response4x import (
    Segment4x,
    pid_vector_4x,
    simulate_4x,
    spin_up_lead_s,
)
from ..calibration.thrust import ThrustModel
from ..calibration.windows import Window, validation_samples
from ..errors import InputError
from ..files import write_text
from ..params import ARM_LENGTH_M, INERTIA_KG_M2, MASS_KG, YAW_COEFFICIENT_M
from ..plant.config import PlantConfig
from ..runner import _json_text, out_folder
from ..vehicle_file import VehicleFile, vehicle_and_plant
from . import flightlog
from . import metrics as m
from .rate_replay import RATE_AXES
from .series import series_csv

R2_BAR = 0.9  # issue 23: the rate loop's R² on the held-out part
# Tischler & Remple (2012), Aircraft and Rotorcraft System Identification, 2nd ed., ch. 11: a
# response's mismatch cost J of at most 100 is an acceptable level of fidelity (at most 50,
# nearly indistinguishable from flight).
J_BAR = 100.0
# J's band: the frequencies the targets excited, their power at least 1 % of its peak (20 dB
# down). Above it the closed loop's own feedback (the attitude controller answering the rates a
# loop later) gives targets and rates a coherence near 1 at gains no input asked for: on
# data/sitl-quad-plus a 19 dB "response" at 14 Hz with coherence 0.98 and 0.1 % of the input's
# peak power. (Tischler & Remple ch. 11 take J over the range the input excites.)
INPUT_POWER_FRACTION = 0.01
FS_HZ = 50.0  # the gyro snapshots' rate in the SITL logs (LOG_FILE_RATEMAX 50)
# 1.28 s at 50 Hz (0.78 Hz resolution): a held-out third of a 9 s burst (3 s) holds three
# half-overlapping segments. With 128 it holds one, and Welch's coherence from one average is 1
# whatever the data (its bias falls as 1 / averages), so the J's coherence gate would pass noise:
# on data/sitl-solo, 128 gave J 2000-5300 at R² 0.92-0.98, 64 gave 27-36 (32: 2-71).
SEGMENT_SAMPLES = 64
DEG_PER_RAD = 180.0 / np.pi
UNCALIBRATED = "uncalibrated twin"


@dataclass(frozen=True)
class Twin:
    """What a twin flies its rate loop on: its name and file, its plant (``vehicle.toml``'s
    ``[plant]``), its airframe (mass, arm, inertia, rotors) and its calibration's [meta]."""

    name: str
    path: Path
    plant: PlantConfig
    frame: Airframe
    meta: dict[str, Any]

    @property
    def slopes(self) -> np.ndarray:
        p = self.plant
        return np.array([p.thrust_slope_roll, p.thrust_slope_pitch, p.thrust_slope_yaw])

    @property
    def lags_s(self) -> np.ndarray:
        """Roll, pitch and yaw modes' lags, s (yaw's is the collective's, as the plant has it)."""
        return np.array([*self.plant.axis_time_constants_s, self.plant.motor_time_constant_s])

    def uncalibrated(self) -> Twin:
        """The same airframe on the thrust model alone: every slope 1, every lag 0."""
        plant = replace(self.plant, thrust_slope_roll=1.0, thrust_slope_pitch=1.0,
                        thrust_slope_yaw=1.0, motor_time_constant_s=0.0,
                        motor_time_constant_roll_s=None,
                        motor_time_constant_pitch_s=None)  # fmt: skip
        return replace(self, name=UNCALIBRATED, plant=plant)


def load_twin(vf: VehicleFile) -> Twin:
    """The twin a vehicle file describes; its plant must be the solo preset's firmware chain
    with a calibration (what ``solo-sim calibrate`` writes)."""
    vehicle, plant = vehicle_and_plant(vf)
    if plant.allocation != "firmware" or not plant.calibration:
        raise InputError(f"{vf.path}: plant: validate replays a log's firmware on a calibrated "
                         "solo plant (preset = \"solo\" with a calibration, as solo-sim "
                         "calibrate writes it)")  # fmt: skip
    cal = tomllib.loads(Path(plant.calibration).read_text(encoding="utf-8"))
    frame = Airframe(
        vehicle.mass_kg or MASS_KG,
        vehicle.arm_length_m or ARM_LENGTH_M,
        tuple(plant.inertia_kg_m2 or INERTIA_KG_M2),  # type: ignore[arg-type]
        YAW_COEFFICIENT_M,
        plant.rotor_inertia_kg_m2,
        plant.hover_rotor_speed_rad_s,
        dict.fromkeys(META_KEYS, str(vf.path)) | {"yaw_coefficient_m": YAW_SOURCE},
    )
    return Twin(vf.name, vf.path, plant, frame, cal.get("meta", {}))


@dataclass(frozen=True)
class HeldOut:
    """One scored window: its kind ("excitation" or "hover"), flight mode, and per body axis
    (p, q, r) at the gyro's times, deg/s: the targets, the real rates and each twin's."""

    window: Window
    kind: str
    mode: str
    t_s: np.ndarray
    ref: dict[str, np.ndarray]
    real: dict[str, np.ndarray]
    sim: dict[str, dict[str, np.ndarray]]  # who -> axis -> deg/s


@dataclass
class Validation4x:
    log: Path
    twin: Twin
    windows: list[HeldOut]
    scores: dict[str, dict[str, dict[str, Any]]]  # who -> axis -> numbers
    goals: list[dict[str, Any]]
    overlap: list[Window]
    responses: dict[str, tuple]  # axis -> (real, twin) Response on the excitation


def default_windows(log_path: Path, twin: Twin) -> list[Window]:
    """The windows the twin's calibration held out of this log; a twin of another flight: every
    hover and excitation stretch of this one, by the rule (``calibration/segments.py``)."""
    if twin.meta.get("log_file") == log_path.name:
        held = [tuple(w) for w in twin.meta.get("holdout_windows_s", [])]
        if not held:
            raise InputError(f"{twin.path}: its calibration holds nothing of {log_path.name} out "
                             "(calibrated with --fit and no --holdout): give --window")  # fmt: skip
        return held  # type: ignore[return-value]
    _, found = segments.stretches(log_path)
    kinds = segments.EXCITATION_MODES | segments.HOVER_MODES
    return [(s.start_s, s.end_s) for s in found if s.mode in kinds]


def _kind(found: Sequence[segments.Stretch], window: Window, log_name: str) -> tuple[str, str]:
    """A window's kind and flight mode: the mode of the rule's stretch (``found``) it lies in."""
    for s in found:
        if s.start_s - 1e-6 <= window[0] and window[1] <= s.end_s + 1e-6:
            kind = "excitation" if s.mode in segments.EXCITATION_MODES else "hover"
            return kind, s.mode
    have = ", ".join(f"{s.mode} {s.start_s:g}-{s.end_s:g}" for s in found)
    raise InputError(f"--window: {window[0]:g}:{window[1]:g} is not inside one airborne flight "
                     f"mode of {log_name} ({have})")  # fmt: skip


def replay_4x(log_path: Path, twins: Sequence[Twin], windows: Sequence[Window]) -> list[HeldOut]:
    """Each window flown by each twin (the module's docstring)."""
    records = records_as_33(flightlog.read_records(log_path, RECORD_TYPES_4X))
    params = params_as_33(flightlog.read_params(log_path))
    log_frame = frame_of(params, log_path)
    prm = pid_vector_4x(params)
    shown = {"x": "X", "plus": "+"}
    models = {}
    for twin in twins:
        if twin.plant.frame != log_frame:
            raise InputError(f"{twin.path}: the twin is a Quad {shown[twin.plant.frame]} "
                             f"and {log_path.name} a Quad {shown[log_frame]}")  # fmt: skip
        mo = twin.plant.motors
        models[twin.name] = ThrustModel(mo.pwm_min_us, mo.pwm_max_us, mo.thrust_expo,
                                        mo.thrust_max_fraction, mo.battery_v_max)  # fmt: skip
    _, found = segments.stretches(log_path)
    out = []
    for w in windows:
        kind, mode = _kind(found, w, log_path.name)
        samples = validation_samples(records, w)
        sim: dict[str, dict[str, np.ndarray]] = {}
        seg = None
        for twin in twins:
            seg = Segment4x.from_samples(samples, w, params, twin.plant.motors.ref_thrust_n,
                                         twin.frame, models[twin.name],
                                         twin.plant.frame)  # fmt: skip
            gyro, _ = simulate_4x(seg, prm, params["INS_GYRO_FILTER"], twin.slopes, twin.lags_s,
                                  spin_up_lead_s(twin.frame))  # fmt: skip
            grid = seg.t0 + np.arange(len(gyro)) / LOOP_HZ
            sim[twin.name] = {a: DEG_PER_RAD * np.interp(seg.t_gyro, grid, gyro[:, k])
                              for k, a in enumerate(RATE_AXES)}  # fmt: skip
        assert seg is not None
        grid = seg.t0 + np.arange(len(seg.targets)) / LOOP_HZ
        ref = {a: DEG_PER_RAD * np.interp(seg.t_gyro, grid, seg.targets[:, k])
               for k, a in enumerate(RATE_AXES)}  # fmt: skip
        real = {a: DEG_PER_RAD * seg.gyro[:, k] for k, a in enumerate(RATE_AXES)}
        out.append(HeldOut(w, kind, mode, seg.t_gyro, ref, real, sim))
    return out


def _cat(parts: Sequence[HeldOut], what: str, axis: str = "", who: str = "") -> np.ndarray:
    """The windows' ``what`` ("t_s", "ref", "real", or "sim" of ``who``) on ``axis``, joined."""

    def one(h: HeldOut) -> np.ndarray:
        if what == "t_s":
            return h.t_s
        return h.sim[who][axis] if what == "sim" else getattr(h, what)[axis]

    return np.concatenate([one(h) for h in parts])


def _records(parts: Sequence[HeldOut], axis: str, who: str | None) -> list:
    """(target, rate) per window, on a uniform grid; the real rates where ``who`` is None."""
    return [(m.uniform(h.t_s, h.ref[axis], FS_HZ),
             m.uniform(h.t_s, h.real[axis] if who is None else h.sim[who][axis], FS_HZ))
            for h in parts]  # fmt: skip


def score(held: Sequence[HeldOut], who: str) -> tuple[dict[str, dict[str, Any]], dict]:
    """Per axis, ``who``'s numbers (the module's docstring); and the excitation's responses."""
    exc = [h for h in held if h.kind == "excitation"]
    hover = [h for h in held if h.kind == "hover"]
    out: dict[str, dict[str, Any]] = {}
    responses = {}
    for a in RATE_AXES:
        x: dict[str, Any] = {}
        if exc:
            real, sim = _cat(exc, "real", a), _cat(exc, "sim", a, who)
            real_resp = m.records_response(_records(exc, a, None), FS_HZ, SEGMENT_SAMPLES)
            sim_resp = m.records_response(_records(exc, a, who), FS_HZ, SEGMENT_SAMPLES)
            excited = real_resp.input_power >= INPUT_POWER_FRACTION * real_resp.input_power.max()
            real_resp, sim_resp = real_resp.where(excited), sim_resp.where(excited)
            j, n = m.mismatch_cost(sim_resp, real_resp)
            x |= {"excitation_r2": m.r2(real, sim), "excitation_rms_dps": m.rms(sim - real),
                  "excitation_j": j, "excitation_j_points": n,
                  "excitation_samples": len(real)}  # fmt: skip
            responses[a] = (real_resp, sim_resp)
        if hover:
            real, sim = _cat(hover, "real", a), _cat(hover, "sim", a, who)
            x |= {"hover_r2": m.r2(real, sim), "hover_rms_dps": m.rms(sim - real),
                  "hover_r2_floor": m.r2(real, _cat(hover, "ref", a))}  # fmt: skip
        out[a] = x
    return out, responses


def goals(scores: dict[str, dict[str, dict[str, Any]]], twin: str) -> list[dict[str, Any]]:
    """Each goal per axis with its value, bar and whether it is met (None: not measurable, no
    held-out excitation)."""
    found = []
    for a in RATE_AXES:
        mine, base = scores[twin][a], scores[UNCALIBRATED][a]
        r2, j = mine.get("excitation_r2"), mine.get("excitation_j")
        b = base.get("excitation_r2")
        found += [
            {"goal": "rate-loop R² on the held-out excitation", "axis": a, "value": r2,
             "bar": f">= {R2_BAR:g}", "met": None if r2 is None else bool(r2 >= R2_BAR)},
            {"goal": "R² above the uncalibrated twin's", "axis": a, "value": r2,
             "bar": "> –" if b is None else f"> {b:.3f}",
             "met": None if r2 is None else bool(r2 > b)},
            {"goal": "J of the target -> rate response", "axis": a, "value": j,
             "bar": f"<= {J_BAR:g}",
             "met": None if j is None or not np.isfinite(j) else bool(j <= J_BAR)},
        ]  # fmt: skip
    return found


def validate_4x(log_path: Path, vf: VehicleFile, window: str | None,
                progress: Callable[[str], None] = print,
                warn: Callable[[str], None] = print) -> Validation4x:  # fmt: skip
    """``validate`` on a 4.x log: the twin of ``vf`` and its uncalibrated self on the held-out
    windows (``window``: ``START:END[,...]`` in log seconds, else :func:`default_windows`)."""
    twin = load_twin(vf)
    windows = (default_windows(log_path, twin) if window is None
               else list(segments.parse_windows(window, "--window")))  # fmt: skip
    overlap = []
    if twin.meta.get("log_file") == log_path.name:
        fits = [tuple(w) for w in twin.meta.get("fit_windows_s", [])]
        overlap = [w for w in windows if any(a < w[1] and b > w[0] for a, b in fits)]
        if overlap:
            warn(f"--window: {', '.join(f'{a:g}:{b:g}' for a, b in overlap)} overlaps the twin's "
                 "fit windows: it is scored on data it was fitted on")  # fmt: skip
    progress(
        f"rate-loop replay of {len(windows)} window(s) on {twin.name} and the "
        f"{UNCALIBRATED} (ArduCopter 4.x's rate PID and mixer, the twin's actuation)"
    )
    held = replay_4x(log_path, [twin, twin.uncalibrated()], windows)
    if not any(h.kind == "excitation" for h in held):
        warn("no held-out excitation window: the R² and J goals cannot be measured")
    scores, responses = {}, {}
    for who in (twin.name, UNCALIBRATED):
        scores[who], resp = score(held, who)
        if who == twin.name:
            responses = resp
    return Validation4x(log_path, twin, held, scores, goals(scores, twin.name), overlap,
                        responses)  # fmt: skip


def write_validation_4x(v: Validation4x, out_dir: Path) -> Path:
    """``validation.md``, ``validation.json``, ``rate_series.csv`` (every window's samples: the
    real rates and each twin's, with the log's targets) and ``figures/`` in ``out_dir``."""
    w = v.windows
    ref = {a: _cat(w, "ref", a) for a in RATE_AXES}
    rows = {"real": ({a: _cat(w, "real", a) for a in RATE_AXES}, ref)}
    for who in v.scores:
        rows[who] = ({a: _cat(w, "sim", a, who) for a in RATE_AXES}, ref)
    payload = {
        "log": str(v.log), "vehicle": str(v.twin.path), "twin": v.twin.name,
        "windows": [{"window_s": list(h.window), "kind": h.kind, "mode": h.mode}
                    for h in v.windows],
        "windows_overlap_fit": [list(o) for o in v.overlap],
        "scores": v.scores, "goals": v.goals,
    }  # fmt: skip
    with out_folder(out_dir):
        write_text(out_dir / "rate_series.csv", series_csv(_cat(w, "t_s"), RATE_AXES, "dps",
                                                           rows))  # fmt: skip
        write_text(out_dir / "validation.json", _json_text(payload))
        figs = _figures(v, out_dir / "figures")
        report = out_dir / "validation.md"
        write_text(report, _markdown(v, figs))
    return report


def _figures(v: Validation4x, out: Path) -> list[Path]:
    """The held-out excitation's rates (each window after the other, NaN between them so no
    line joins two) and the target -> rate Bode of the real vehicle and the twin."""
    exc = [h for h in v.windows if h.kind == "excitation"]
    if not exc:
        return []
    gap = np.array([np.nan])

    def joined(what: str, who: str = "") -> dict[str, np.ndarray]:
        return {a: np.concatenate([x for h in exc for x in (_cat([h], what, a, who), gap)])
                for a in RATE_AXES}  # fmt: skip

    t = np.concatenate([x for h in exc for x in (h.t_s, h.t_s[-1:])])
    paths = plots.log_series(t, joined("ref"), joined("real"), joined("sim", v.twin.name),
                             RATE_AXES, "deg/s", out, "validation_rates", v.twin.name,
                             real_label="real vehicle")  # fmt: skip
    paths += plots.bode(v.responses, m.COHERENCE_MIN, out, "validation_bode", v.twin.name,
                        real_label="real vehicle")  # fmt: skip
    return [p for p in paths if p.suffix == ".png"]


def _num(x: Any, fmt: str = ".3f") -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "–"
    return format(x, fmt)


def _markdown(v: Validation4x, figs: list[Path]) -> str:
    twin = v.twin.name
    wins = "; ".join(f"{h.window[0]:g}-{h.window[1]:g} s ({h.mode}, {h.kind})" for h in v.windows)
    lines = [
        f"# solo-sim: validation of the twin `{twin}` on `{v.log.name}` (ArduCopter 4.x)",
        "",
        f"The twin: `{v.twin.path}`. Its rate loop replayed on {wins}: the log's rate targets "
        "through ArduCopter 4.x's rate PID and mixer (the log's parameters) into the twin's "
        "actuation (thrust model, slopes, lags, the rotors' spin-up reaction, inertia), against "
        "the rate loop's gyro. Not the MuJoCo model: its firmware chain is 3.3's "
        "(validation/rate4x.py says why; `solo-sim sitl --vehicle` flies the MuJoCo twin on "
        "4.x). Beside it the uncalibrated twin (thrust model alone: slopes 1, lags 0).",
    ]
    if v.overlap:
        lines += [
            "",
            "**Scored on data the twin was fitted on**: "
            + ", ".join(f"{a:g}-{b:g} s" for a, b in v.overlap)
            + ".",
        ]
    lines += [
        "",
        "| axis | who | R² excitation | RMS excitation (deg/s) | J excitation (n) "
        "| R² hover | hover floor (targets' R²) |",
        "|---|---|---|---|---|---|---|",
    ]
    for a in RATE_AXES:
        for who, x in v.scores.items():
            lines.append(
                f"| {a} | {who} | {_num(x.get('excitation_r2'))} | "
                f"{_num(x.get('excitation_rms_dps'), '.2f')} | "
                f"{_num(x.get('excitation_j'), '.1f')} ({x.get('excitation_j_points', 0)}) | "
                f"{_num(x.get('hover_r2'))} | {_num(x.get('hover_r2_floor'))} |"
            )
    lines += ["", "## Goals", "", "| goal | axis | value | bar | met |", "|---|---|---|---|---|"]
    for g in v.goals:
        met = {True: "yes", False: "**no**", None: "not measured"}[g["met"]]
        lines.append(f"| {g['goal']} | {g['axis']} | {_num(g['value'])} | {g['bar']} | {met} |")
    lines += [
        "",
        "A hover's rates answer the gusts more than the targets: its floor is the R² a "
        "replay that tracked the targets perfectly would score, so the hover has no bar.",
    ]
    lines += ["", *[f"![{p.stem}](figures/{p.name})" for p in figs]]
    return "\n".join(lines) + "\n"


def summary_lines(v: Validation4x) -> list[str]:
    """The console's lines: per axis the twin's R² and J on the excitation, then the goals met."""
    out = []
    for a in RATE_AXES:
        x, b = v.scores[v.twin.name][a], v.scores[UNCALIBRATED][a]
        out.append(
            f"{a}: R² {_num(x.get('excitation_r2'))} (uncalibrated "
            f"{_num(b.get('excitation_r2'))}), J {_num(x.get('excitation_j'), '.1f')}, "
            f"hover R² {_num(x.get('hover_r2'))} (floor {_num(x.get('hover_r2_floor'))})"
        )
    met = sum(g["met"] is True for g in v.goals)
    out.append(f"goals met: {met} of {len(v.goals)}")
    return out
