"""``solo-sim compare``: every controller on every scenario, a metrics table, the paper's figures
and a claims section computed from the table (the paper's Section IV D).

Claims and the thresholds that stand for the paper's words:

* "the proposed controller can exhibit the smallest tracking errors" under disturbances: ATSMC has
  the smallest IAE summed over the three axes in the ``disturbance`` scenario;
* "the fastest convergence" under parametric variation: ATSMC has the smallest worst-axis 2 %
  settling time in the ``parametric`` scenario (never settling counts as infinitely slow);
* "reduced chattering": ATSMC has the smallest torque total variation, summed over axes and
  scenarios, of all controllers compared (the sliding-mode comparators alone are shown too);
* "all controllers show similar performance as in nominal conditions": every controller's summed
  nominal IAE is within a factor of 2 of the best.

A diverged run counts as worse than any finished one.
"""

import csv
import io
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import plots
from ..controllers import canonical_name, controller_class, display_name
from ..errors import InputError
from ..files import write_text
from ..resources import scenarios_dir
from ..runner import (
    RunOutput,
    VideoOptions,
    finished_lines,
    not_ok,
    prepare_out_dir,
    run_one_of_many,
)
from ..scenario import OVERRIDE_NAMES, late_steps_warning, load_scenario, with_overrides
from ..trace import AXES
from ..vehicle_file import VehicleFile, with_vehicle
from .claims import PAPER_CONTROLLERS, PAPER_SCENARIOS, Claim, claims_table
from .tuning import FREE_PARAMETERS, tune

SLIDING_MODE = ("smc", "atsm", "aqcsm")
SIMILAR_FACTOR = 2.0
SPIN_RAD_S = 2.0 * math.pi  # one turn a second: no attitude manoeuvre of the paper's needs that
METRIC_KEYS = (
    "rise_time_s", "settling_time_s", "overshoot_pct", "steady_state_error_rad", "iae_rad_s",
    "rms_after_settling_rad", "control_effort_n2m2s", "torque_tv_n_m", "alpha_min", "alpha_max",
)  # fmt: skip
RUN_KEYS = ("saturation_fraction", "out_of_range_fraction", "rotor_cmd_min_n", "rotor_cmd_max_n")


@dataclass
class Study:
    scenarios: list[str]
    controllers: list[str]
    runs: dict[tuple[str, str], RunOutput]

    def metrics(self, scenario: str, controller: str) -> dict[str, Any]:
        return self.runs[(scenario, controller)].metrics

    def ok(self, scenario: str, controller: str) -> bool:
        return self.runs[(scenario, controller)].result.status == "ok"

    def total(self, scenario: str, controller: str, key: str) -> float:
        if not self.ok(scenario, controller):
            return math.inf
        return sum(self.metrics(scenario, controller)["axes"][a][key] for a in AXES)

    def worst_settling(self, scenario: str, controller: str) -> float:
        if not self.ok(scenario, controller):
            return math.inf
        ts = [self.metrics(scenario, controller)["axes"][a]["settling_time_s"] for a in AXES]
        return math.inf if None in ts else max(ts)


def parse_controllers(text: str | None) -> list[str]:
    """``a,b,c`` from the command line, each a known controller, in the order given."""
    if text is None:
        return list(PAPER_CONTROLLERS)
    names = [canonical_name(n.strip()) for n in text.split(",") if n.strip()]
    if not names:
        raise InputError("--controllers: expected a comma-separated list of controller names")
    for n in names:
        controller_class(n, "--controllers")
    if len(set(names)) != len(names):
        raise InputError(f"--controllers: a controller is named twice in {text!r}")
    return names


def run_study(
    scenario_paths: Sequence[Path],
    controllers: list[str],
    out_dir: Path,
    duration_s: float | None = None,
    progress: Callable[[str], None] = print,
    video: VideoOptions | None = None,
    plant: str | None = None,
    warn: Callable[[str], None] | None = None,
    override_names: Mapping[str, str] = OVERRIDE_NAMES,
    vehicle: VehicleFile | None = None,
) -> Study:
    """Every controller on every scenario; ``warn`` gets a line for each scenario whose
    reference steps the run (``duration_s``) cuts off, before anything runs.
    ``override_names``: how messages name the overrides (``with_overrides``' ``names``).
    ``vehicle``: a vehicle file whose body and plant fly every run (``with_vehicle``)."""
    bases = [load_scenario(p) for p in scenario_paths]
    names = [b.name for b in bases]
    if len(set(names)) != len(names):
        raise InputError(f"compare: two scenario files share the name {names!r}; names must differ")
    resolved = {(b.name, c): with_overrides(b, duration_s=duration_s, controller=c, plant=plant,
                                            names=override_names)
                for b in bases for c in controllers}  # fmt: skip
    if vehicle is not None:
        resolved = {k: with_vehicle(scn, vehicle) for k, scn in resolved.items()}
    logs = prepare_out_dir(out_dir) / "logs"
    if warn is not None:
        for b in bases:
            line = late_steps_warning(resolved[(b.name, controllers[0])])
            if line:
                warn(line)
    runs = {}
    for i, ((scn_name, ctl), scn) in enumerate(resolved.items(), 1):
        progress(f"[{i}/{len(resolved)}] {scn_name} with {ctl}")
        runs[(scn_name, ctl)] = run_one_of_many(scn, logs, write_metrics=False, video=video)
    return Study(names, controllers, runs)


def _cell(v: Any) -> str:
    if v is None:
        return ""
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def table_rows(study: Study) -> list[dict[str, Any]]:
    rows = []
    for (scn, ctl), out in study.runs.items():
        row: dict[str, Any] = {
            "scenario": scn,
            "controller": display_name(ctl),
            "status": out.result.status,
            "reason": out.result.reason or "",
            "control_rate_hz": out.scenario.sim.control_rate_hz,
        }
        for a in AXES:
            for k in METRIC_KEYS:
                row[f"{a}_{k}"] = out.metrics["axes"][a][k]
        for k in RUN_KEYS:
            row[k] = out.metrics[k]
        rows.append(row)
    return rows


def write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    f = io.StringIO(newline="")
    w = csv.DictWriter(f, fieldnames=list(rows[0]))
    w.writeheader()
    for r in rows:
        w.writerow({k: _cell(v) for k, v in r.items()})
    write_text(path, f.getvalue())


def markdown_table(study: Study) -> str:
    """The headline metrics, one row per controller x scenario (errors in degrees)."""
    head = (
        "| scenario | controller | status | IAE Σ (deg s) | worst settling (s) | "
        "max overshoot (%) | steady-state error roll/pitch/yaw (deg) | torque TV Σ (N m) | "
        "rotor commands (N) |"
    )
    lines = [head, "|---|---|---|---|---|---|---|---|---|"]
    for (scn, ctl), out in study.runs.items():
        m = out.metrics["axes"]
        if out.metrics["rotor_cmd_min_n"] is None:  # no tick flown: nothing measured
            lines.append(f"| {scn} | {display_name(ctl)} | {out.result.status} |" + " – |" * 6)
            continue
        ts = study.worst_settling(scn, ctl)
        lines.append(
            f"| {scn} | {display_name(ctl)} | {out.result.status} | "
            f"{sum(m[a]['iae_rad_s'] for a in AXES) * plots.DEG:.3f} | "
            f"{'never' if math.isinf(ts) else f'{ts:.3f}'} | "
            f"{max(m[a]['overshoot_pct'] or 0.0 for a in AXES):.2f} | "
            + "/".join(f"{m[a]['steady_state_error_rad'] * plots.DEG:+.3f}" for a in AXES)
            + f" | {sum(m[a]['torque_tv_n_m'] for a in AXES):.0f} | "
            f"{out.metrics['rotor_cmd_min_n']:.2f} to {out.metrics['rotor_cmd_max_n']:.2f} |"
        )
    return "\n".join(lines)


def _ranking(values: dict[str, float], fmt: str) -> str:
    return ", ".join(
        f"{display_name(c)} {'∞' if math.isinf(v) else format(v, fmt)}"
        for c, v in sorted(values.items(), key=lambda kv: kv[1])
    )


def _smallest(values: dict[str, float], who: str = "atsmc") -> bool:
    best = values[who]
    return math.isfinite(best) and all(best < v for c, v in values.items() if c != who)


def claims(study: Study) -> list[Claim]:
    """The paper's Section IV D claims, each computed from the study's metrics."""
    out = []
    if "atsmc" not in study.controllers or len(study.controllers) < 2:
        return out
    ctls = study.controllers
    if "disturbance" in study.scenarios:
        iae = {c: study.total("disturbance", c, "iae_rad_s") * plots.DEG for c in ctls}
        out.append(
            Claim(
                "IV D, disturbances",
                "the proposed controller exhibits the smallest tracking errors (here: "
                "smallest IAE summed over the axes)",
                "IAE Σ (deg s): " + _ranking(iae, ".3f"),
                _smallest(iae),
            )
        )
    if "parametric" in study.scenarios:
        ts = {c: study.worst_settling("parametric", c) for c in ctls}
        out.append(
            Claim(
                "IV D, parametric variation",
                "the proposed controller provides the fastest convergence (here: "
                "smallest worst-axis 2 % settling time)",
                "worst-axis settling time (s): " + _ranking(ts, ".3f"),
                _smallest(ts),
            )
        )
    tv = {c: sum(study.total(s, c, "torque_tv_n_m") for s in study.scenarios) for c in ctls}
    sm = {c: v for c, v in tv.items() if c in (*SLIDING_MODE, "atsmc")}
    out.append(
        Claim(
            "IV D, chattering",
            "the proposed controller results in reduced chattering (here: smallest "
            "torque total variation summed over axes and scenarios)",
            "torque TV (N m): "
            + _ranking(tv, ".0f")
            + (
                f"; among the sliding-mode controllers: "
                f"{'smallest' if _smallest(sm) else 'not the smallest'}"
                if len(sm) > 1
                else ""
            ),
            _smallest(tv),
        )
    )
    if "nominal" in study.scenarios:
        iae = {c: study.total("nominal", c, "iae_rad_s") * plots.DEG for c in ctls}
        best = min(iae.values())
        out.append(
            Claim(
                "IV D, nominal",
                "all controllers show similar performance in nominal conditions (here: "
                f"every summed IAE within a factor of {SIMILAR_FACTOR:g} of the best)",
                "IAE Σ (deg s): " + _ranking(iae, ".3f"),
                all(v <= SIMILAR_FACTOR * best for v in iae.values()),
            )
        )
    return out


def authority_notes(study: Study) -> list[str]:
    """Where a disturbance exceeds the largest torque a controller can command on an axis."""
    notes = []
    for (scn, ctl), out in study.runs.items():
        full = getattr(
            out.scenario.controller.gains or controller_class(ctl).default_gains(),
            "torque_full_scale_n_m",
            None,
        )
        if full is None:
            continue
        mean = out.scenario.disturbance.mean_n_m
        for axis, d, f in zip(AXES, mean, full, strict=True):
            if abs(d) > f:
                notes.append(
                    f"- {scn}, {ctl}: the {axis} disturbance of {abs(d):g} N m exceeds the "
                    f"largest {axis} torque it can command, {f:.3f} N m (its full-scale "
                    "output on the Solo's rotors), so it cannot hold that axis."
                )
    return notes


def figures(study: Study, out_dir: Path) -> list[Path]:
    """The paper's figures that the study's scenarios and controllers allow."""
    runs = {k: v.result.trace for k, v in study.runs.items()}
    fig_dir = out_dir / "figures"
    made: list[Path] = []
    have = set(study.scenarios)
    if "atsmc" in study.controllers:
        if "nominal" in have:
            nom = runs[("nominal", "atsmc")]
            made += plots.attitude_response(
                nom, "ATSMC, nominal conditions (paper Fig. 3)", fig_dir, "fig3_nominal_response"
            )
            made += plots.torques_with_inset(
                nom, "ATSMC control torques (paper Fig. 4)", fig_dir, "fig4_torques", (1.0, 1.03)
            )
        if "disturbance" in have:
            made += plots.attitude_response(
                runs[("disturbance", "atsmc")],
                "ATSMC with 0.5 N m disturbances (paper Fig. 5)",
                fig_dir,
                "fig5_disturbance_response",
            )
        if {"nominal", "parametric"} <= have:
            made += plots.attitude_response(
                runs[("parametric", "atsmc")],
                "ATSMC, parametric variation (paper Fig. 6)",
                fig_dir,
                "fig6_parametric_vs_nominal",
                baseline=runs[("nominal", "atsmc")],
            )
    first = study.scenarios[0] if "nominal" not in have else "nominal"
    made += plots.torques_side_by_side(
        runs, first, study.controllers, fig_dir, "fig8_torques_by_controller"
    )
    made += plots.roll_pitch_all(
        runs, study.scenarios, study.controllers, fig_dir, "fig9_roll_pitch_all"
    )
    # The zoom ends where the shortest run that flew at all does.
    end = min((len(tr) / tr.control_rate_hz for tr in runs.values() if len(tr)), default=0.0)
    made += plots.yaw_error_zoom(
        runs, study.scenarios, study.controllers, fig_dir, "fig10_yaw_error_zoom", (0.6 * end, end)
    )
    return made


def compare(
    scenario_paths: Sequence[Path] | None,
    controllers: list[str],
    out_dir: Path,
    duration_s: float | None = None,
    progress: Callable[[str], None] = print,
    video: VideoOptions | None = None,
    plant: str | None = None,
    warn: Callable[[str], None] | None = None,
    override_names: Mapping[str, str] = OVERRIDE_NAMES,
    vehicle: VehicleFile | None = None,
) -> tuple[Path, list[str]]:
    """Run the study into ``out_dir`` and write its tables, figures and ``compare.md``; return
    the report and each run of every section that did not finish ok (``runner.not_ok``).

    ``vehicle``: a vehicle file that flies every run in place of each scenario's body and plant
    (its name in every log's name, and said in the report). Unless the study itself is on the
    ``solo`` plant or on a vehicle, ``compare.md`` ends with the paper's scenarios flown by every
    controller on the ``solo`` plant (``solo_plant_section``).
    ``warn`` gets one line per scenario whose reference steps ``duration_s`` cuts off (the
    claims would then be computed on steps never flown), each line once.
    ``override_names``: how messages name ``duration_s`` and ``plant`` (the command line passes
    its flags)."""
    paths = list(scenario_paths) or [scenarios_dir() / f"{n}.toml" for n in PAPER_SCENARIOS]
    said: set[str] = set()

    def warn_once(line: str) -> None:
        if warn is not None and line not in said:
            said.add(line)
            warn(line)

    study = run_study(paths, controllers, out_dir, duration_s, progress, video, plant, warn_once,
                      override_names, vehicle)  # fmt: skip
    rows = table_rows(study)
    write_csv(rows, out_dir / "metrics.csv")
    table = markdown_table(study)
    write_text(out_dir / "metrics.md", table + "\n")
    progress("figures")
    figs = figures(study, out_dir)
    found = claims(study)
    tuning_lines = []
    if "nominal" in study.scenarios and any(c in FREE_PARAMETERS for c in controllers):
        progress("tuning rule check")
        nominal = study.runs[("nominal", controllers[0])].scenario
        for c in controllers:
            if c in FREE_PARAMETERS:
                tn = tune(c, nominal)
                cells = ", ".join(
                    f"{v:g}: {'diverged' if iae is None else f'{iae * plots.DEG:.3f}'}"
                    for v, iae in tn.iae_by_value
                )
                tuning_lines.append(
                    f"- `{c}` {tn.parameter}: nominal IAE Σ (deg s) by value "
                    f"{cells}; chosen {tn.chosen:g}, default "
                    f"{getattr(controller_class(c).default_gains(), tn.parameter)[0]:g}"
                )
    notes = authority_notes(study)
    failed = not_ok(study.runs.values())
    md = [
        "# solo-sim: controller comparison (paper Section IV D)",
        "",
        f"Scenarios: {', '.join(study.scenarios)}. Controllers: {', '.join(controllers)}. "
        "Generated by `solo-sim compare`; every number is computed from the runs in `logs/`.",
        "",
        *_vehicle_lines(vehicle),
        "## Claims",
        "",
        *claims_table(found),
        "",
        "## Metrics",
        "",
        table,
        "",
        "Every metric per axis is in `metrics.csv`.",
        "",
        *finished_lines(failed),
        "## How the comparators were set",
        "",
        "Table 2's values wherever a comparator has the same parameter; every sliding-mode "
        "comparator switches with ATSMC's lower gain α_m = 2.001 N m; the PID uses the real "
        "Solo's parameters from the flight log at the Solo's 400 Hz. Parameters the paper does "
        "not give were chosen by one rule for all (`src/solo_sim/paper/tuning.py`: nominal "
        "scenario only, grid 0.1, 1, 10, 100, smallest summed IAE among runs that do not "
        "diverge):",
        "",
        *(tuning_lines or ["- (no tuned comparator in this study)"]),
        "",
        "## Notes",
        "",
        *(notes or ["- none"]),
        "",
        "## Figures",
        "",
        *(f"![{p.stem}](figures/{p.name})" for p in figs if p.suffix == ".png"),
        "",
    ]
    if plant != "solo" and vehicle is None:
        lines, solo_failed = solo_plant_section(
            out_dir / "solo", controllers, duration_s, progress, warn_once, override_names
        )
        md += lines
        failed += solo_failed
    report = out_dir / "compare.md"
    write_text(report, "\n".join(md))
    return report, failed


def _vehicle_lines(vehicle: VehicleFile | None) -> list[str]:
    """Markdown: the vehicle file every run flew, if one did."""
    if vehicle is None:
        return []
    return [f"Vehicle: `{vehicle.name}` (`{vehicle.path}`): its `[plant]` replaces every "
            "scenario's and its `[vehicle]` keys theirs; its name is in every log's name.",
            ""]  # fmt: skip


def solo_plant_section(
    out_dir: Path,
    controllers: Sequence[str] = PAPER_CONTROLLERS,
    duration_s: float | None = None,
    progress: Callable[[str], None] = print,
    warn: Callable[[str], None] | None = None,
    override_names: Mapping[str, str] = OVERRIDE_NAMES,
) -> tuple[list[str], list[str]]:
    """Markdown: the paper's three scenarios on the ``solo`` plant for every controller, with
    the same claims: rotor limits, motor lag, IMU noise and a real estimator, wind; and each of
    its runs that did not finish ok (``runner.not_ok``)."""
    paths = [scenarios_dir() / f"{n}.toml" for n in PAPER_SCENARIOS]
    progress("the paper's scenarios on the solo plant")
    study = run_study(
        paths, list(controllers), out_dir, duration_s, progress, None, "solo", warn, override_names
    )
    write_csv(table_rows(study), out_dir / "metrics.csv")
    found = claims(study)
    rel = out_dir.name
    # initial: a run that failed before its first tick has no yaw rate to take the largest of.
    peak = {
        k: np.max(np.abs(o.result.trace["yaw_rate"]), initial=0.0) for k, o in study.runs.items()
    }
    spun = [
        f"{s} with {c} ({math.degrees(r):.0f} deg/s)"
        for (s, c), r in peak.items()
        if r > SPIN_RAD_S
    ]
    failed = not_ok(study.runs.values())
    lines = [
        "## Would it fly on a Solo? The paper's scenarios on the `solo` plant",
        "",
        "The same scenarios and gains (Table 2 for ATSMC) on the plant identified from the real "
        "Solo's flight log (`--plant solo`, `models/solo/calibration.toml`): X frame, the "
        "firmware's mixer and thrust curve with its PWM limits, a motor lag, a sagging battery, "
        "an IMU with noise, bias and the 20 Hz gyro filter, a complementary-filter estimator "
        "whose output is all the controller sees, mean wind plus Dryden turbulence, rotor drag "
        "and blade flapping. Status `diverged` means the vehicle left the paper's envelope or "
        f"blew up. Logs and `metrics.csv` in `{rel}/`.",
        "",
        *claims_table(found),
        "",
        markdown_table(study),
        "",
        *finished_lines(failed),
        f"Runs whose yaw rate exceeded {math.degrees(SPIN_RAD_S):.0f} deg/s (the vehicle lost yaw "
        "and spun, so their yaw metrics describe a spinning vehicle; no aerodynamic yaw damping "
        "is modelled, so the rates are upper bounds): "
        + ("; ".join(spun) if spun else "none")
        + ".",
        "",
    ]
    return lines, failed
