"""``solo-sim reproduce``: the paper's three simulation studies and a claim-by-claim report.

Every verdict is computed from the runs' metrics with the thresholds below; none is written by
hand. The paper's words are quoted next to the threshold that stands for them.
"""

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .. import params
from ..controllers.atsmc import ATSMCGains, alpha_without_cap
from ..files import write_text
from ..logging.mcap_log import software_versions
from ..resources import scenarios_dir
from ..runner import RunOutput, VideoOptions, not_ok, prepare_out_dir, run_scenario
from ..scenario import Scenario, SimConfig, load_scenario, with_overrides
from ..trace import AXES
from ..vehicle_file import VehicleFile, with_vehicle
from .claims import NEVER_SETTLED, PAPER_CONTROLLERS, PAPER_SCENARIOS, Claim, claims_table
from .compare import solo_plant_section

# Thresholds standing for the paper's words (documented in the README).
SETTLE_WITHIN_S = 1.0  # "within one second"
SMALL_OVERSHOOT_PCT = 10.0  # "with a small overshoot"
SIMILAR_SETTLING_S = 0.2  # "within a similar time period as in nominal conditions"
IDENTICAL_SETTLING_S = 0.1  # "settling time ... almost identical"
IDENTICAL_OVERSHOOT_PP = 2.0  # "overshoot ... almost identical" (percentage points)
ALPHA_BOUNDS = (params.ATSMC_ALPHA_MIN[0], params.ATSMC_ALPHA_MAX[0])  # "2.001 <= α <= 2.12"

RATE_STUDY_HZ = (1000, 2000, 5000, 10000)


def _fmt(v: float | None, spec: str = ".3f", unit: str = " s", never: str = NEVER_SETTLED) -> str:
    return never if v is None else f"{v:{spec}}{unit}"


def _axes_line(m: dict[str, Any], key: str, spec: str, unit: str) -> str:
    return ", ".join(f"{a} {_fmt(m['axes'][a][key], spec, unit)}" for a in AXES)


def claim_nominal(nom: dict[str, Any]) -> Claim:
    ok = all(
        (ax := nom["axes"][a])["settling_time_s"] is not None
        and ax["settling_time_s"] <= SETTLE_WITHIN_S
        and ax["overshoot_pct"] <= SMALL_OVERSHOOT_PCT
        for a in AXES
    )
    return Claim(
        "IV A (nominal)",
        "drives the angles to the reference values within one second and with a small "
        f"overshoot (here: 2 % settling time <= {SETTLE_WITHIN_S:g} s and overshoot <= "
        f"{SMALL_OVERSHOOT_PCT:g} % on every axis)",
        f"settling: {_axes_line(nom, 'settling_time_s', '.3f', ' s')}; overshoot: "
        f"{_axes_line(nom, 'overshoot_pct', '.2f', ' %')}; steady-state error: "
        + ", ".join(
            f"{a} {math.degrees(nom['axes'][a]['steady_state_error_rad']):+.3f} deg" for a in AXES
        ),
        ok,
    )


def _settling_compare(a: dict[str, Any], b: dict[str, Any], tol_s: float) -> tuple[bool, str]:
    ok, parts = True, []
    for axis in AXES:
        ta, tb = a["axes"][axis]["settling_time_s"], b["axes"][axis]["settling_time_s"]
        if ta is None or tb is None:
            ok = False
            parts.append(f"{axis} {_fmt(tb)} vs nominal {_fmt(ta)}")
        else:
            ok &= abs(tb - ta) <= tol_s
            parts.append(f"{axis} {tb:.3f} s vs nominal {ta:.3f} s")
    return ok, "; ".join(parts)


def claim_disturbance(nom: dict[str, Any], dist: dict[str, Any]) -> Claim:
    ok, text = _settling_compare(nom, dist, SIMILAR_SETTLING_S)
    return Claim(
        "IV B (0.5 N m disturbances)",
        "rejects the disturbances and reaches the expected attitude within a similar time "
        f"period as in nominal conditions (here: every axis settles, within "
        f"{SIMILAR_SETTLING_S:g} s of its nominal settling time)",
        "settling: "
        + text
        + "; steady-state error: "
        + ", ".join(
            f"{a} {math.degrees(dist['axes'][a]['steady_state_error_rad']):+.3f} deg" for a in AXES
        ),
        ok,
    )


def claim_parametric(nom: dict[str, Any], par: dict[str, Any]) -> Claim:
    ok, text = _settling_compare(nom, par, IDENTICAL_SETTLING_S)
    os_parts = []
    for axis in AXES:
        d = par["axes"][axis]["overshoot_pct"] - nom["axes"][axis]["overshoot_pct"]
        ok &= abs(d) <= IDENTICAL_OVERSHOOT_PP
        os_parts.append(f"{axis} {d:+.2f} pp")
    return Claim(
        "IV C (0.8 kg payload, ΔI)",
        "the settling time and overshoot of the responses are almost identical to nominal "
        f"(here: settling within {IDENTICAL_SETTLING_S:g} s and overshoot within "
        f"{IDENTICAL_OVERSHOOT_PP:g} percentage points of nominal, every axis)",
        "settling: " + text + "; overshoot change: " + ", ".join(os_parts),
        ok,
    )


def claim_alpha(runs: dict[str, dict[str, Any]], uncapped_max: float) -> Claim:
    lo = min(m["axes"][a]["alpha_min"] for m in runs.values() for a in AXES)
    hi = max(m["axes"][a]["alpha_max"] for m in runs.values() for a in AXES)
    ok = ALPHA_BOUNDS[0] - 1e-12 <= lo and hi <= ALPHA_BOUNDS[1] + 1e-12
    return Claim(
        "IV C (adaptive gain)",
        f"the adaptive gain stays in {ALPHA_BOUNDS[0]} <= α_i(t) <= {ALPHA_BOUNDS[1]}",
        f"α ranged over [{lo:.4f}, {hi:.4f}] N m in the three runs. This is enforced: the "
        f"implementation keeps α within the paper's [α_m, α_M]. Eq. 24 integrated along the "
        f"same σ without the cap α_M reaches α = {uncapped_max:.3f} N m",
        ok,
    )


def _md_metrics_table(runs: dict[str, RunOutput]) -> str:
    head = "| metric | " + " | ".join(f"{s} {a}" for s in runs for a in AXES) + " |"
    sep = "|---|" + "---|" * (len(runs) * 3)
    rows = [head, sep]
    spec = (
        ("rise time (s)", "rise_time_s", 1.0, ".3f"),
        ("settling time 2 % (s)", "settling_time_s", 1.0, ".3f"),
        ("overshoot (%)", "overshoot_pct", 1.0, ".2f"),
        ("steady-state error (deg)", "steady_state_error_rad", 180 / math.pi, "+.3f"),
        ("IAE (deg s)", "iae_rad_s", 180 / math.pi, ".3f"),
        ("RMS after settling (deg)", "rms_after_settling_rad", 180 / math.pi, ".4f"),
        ("control effort (N² m² s)", "control_effort_n2m2s", 1.0, ".3f"),
        ("torque TV (N m)", "torque_tv_n_m", 1.0, ".0f"),
        ("α min (N m)", "alpha_min", 1.0, ".4f"),
        ("α max (N m)", "alpha_max", 1.0, ".4f"),
    )
    for label, key, scale, f in spec:
        cells = []
        for out in runs.values():
            for a in AXES:
                v = out.metrics["axes"][a][key]
                cells.append("–" if v is None else format(v * scale, f))
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def _rate_study(
    nominal: Scenario, progress: Callable[[str], None]
) -> tuple[list[str], list[RunOutput]]:
    lines = [
        "| control and physics rate | "
        + " | ".join(f"{a} settling (s)" for a in AXES)
        + " | "
        + " | ".join(f"{a} steady-state error (deg)" for a in AXES)
        + " | torque TV roll (N m) |",
        "|---|" + "---|" * 7,
    ]
    runs = []
    for hz in RATE_STUDY_HZ:
        scn = dataclasses.replace(nominal, name=f"nominal at {hz} Hz",
                                  sim=SimConfig(hz, hz, nominal.sim.actuation))  # fmt: skip
        progress(f"  rate study: nominal at {hz} Hz")
        runs.append(run_scenario(scn, None))
        m = runs[-1].metrics["axes"]
        settle = " | ".join(_fmt(m[a]["settling_time_s"], ".3f", "", "never") for a in AXES)
        sse = " | ".join(f"{math.degrees(m[a]['steady_state_error_rad']):+.3f}" for a in AXES)
        lines.append(f"| {hz} Hz | {settle} | {sse} | {m['roll']['torque_tv_n_m']:.0f} |")
    return lines, runs


def reproduce(
    out_dir: Path,
    progress: Callable[[str], None] = print,
    video: VideoOptions | None = None,
    plant: str | VehicleFile | None = None,
) -> tuple[Path, list[str]]:
    """Run the paper's scenarios into ``out_dir``; write ``report.md``. Returns it and each run
    of every section (the studies and the ``solo`` plant's included) that did not finish ok
    (``runner.not_ok``).

    ``plant`` overrides the scenarios' plant preset (``paper``), or a vehicle file (``--vehicle``:
    its body and plant) replaces it; on the ``solo`` plant or a vehicle the studies of the
    idealised plant (control rate, rotor limits) are left out. The report ends with every
    controller on the ``solo`` plant either way."""
    out_dir = prepare_out_dir(out_dir)
    runs: dict[str, RunOutput] = {}
    vehicle = plant if isinstance(plant, VehicleFile) else None
    on_solo = plant == "solo" or vehicle is not None
    for name in PAPER_SCENARIOS:
        scn = load_scenario(scenarios_dir() / f"{name}.toml")
        scn = with_vehicle(scn, vehicle) if vehicle else with_overrides(scn, plant=plant)
        progress(f"running {name} ({scn.duration_s:g} s simulated)")
        runs[name] = run_scenario(scn, out_dir / name, video=video)
    metrics = {k: v.metrics for k, v in runs.items()}
    flown = list(runs.values())

    gains = ATSMCGains()
    uncapped = 0.0
    for out in runs.values():
        trace = out.result.trace
        sigma = np.stack([trace[f"sigma_{a}"] for a in AXES], axis=1)
        dt = 1.0 / trace.control_rate_hz
        uncapped = max(uncapped, float(alpha_without_cap(sigma, dt, gains).max()))
    claims = [
        claim_nominal(metrics["nominal"]),
        claim_disturbance(metrics["nominal"], metrics["disturbance"]),
        claim_parametric(metrics["nominal"], metrics["parametric"]),
        claim_alpha(metrics, uncapped),
    ]
    if not on_solo:
        rate_lines, rate_runs = _rate_study(runs["nominal"].scenario, progress)
        rotor_scn = dataclasses.replace(
            runs["nominal"].scenario,
            name="nominal, rotor actuation",
            sim=dataclasses.replace(runs["nominal"].scenario.sim, actuation="rotor"),
        )
        progress("  actuation study: nominal with the Solo's rotor limits")
        rotor = run_scenario(rotor_scn, None)
        rm = rotor.metrics
        flown += [*rate_runs, rotor]

    versions = software_versions()
    md = [
        "# solo-sim: reproduction of Hoang, Phung & Ha, *Adaptive Twisting Sliding Mode Control "
        "for Quadrotor UAVs*, Section IV A-C",
        "",
        "Generated by `solo-sim reproduce`; every number below is computed from the runs in this "
        "folder. Software: " + ", ".join(f"{k} {v}" for k, v in versions.items()) + ".",
        "",
        (
            f"Set-up: the vehicle `{vehicle.name}` (`--vehicle {vehicle.path}`: its own body and "
            "plant in place of Table 1's Solo), ATSMC with Table 2's gains (tuned for the Solo), "
            "physics and control at 1 kHz. References:"
            if vehicle
            else "Set-up: the `solo` plant (`--plant solo`: the real Solo identified from its "
            "flight log; see the last section), ATSMC with Table 2's gains, physics and control "
            "at 1 kHz. References:"
            if on_solo
            else "Set-up: the 3DR Solo of Table 1 in MuJoCo, ATSMC with Table 2's gains, "
            "physics and control at 1 kHz, `ideal` actuation (the paper's assumption: any "
            "torque is delivered). References:"
        )
        + " roll -10 deg at 0.5 s, pitch +10 deg at 1 s, yaw +45 deg at 2 s; 5 s runs.",
        "",
        "## Claims",
        "",
        *claims_table(claims),
    ]
    md += [
        "",
        "## Metrics",
        "",
        "Definitions in the README (python-control's names: rise 10-90 %, settling 2 %, "
        "overshoot %). Errors in degrees at this edge.",
        "",
        _md_metrics_table(runs),
        "",
        "Runs: "
        + ", ".join(
            f"{k}: {v.result.status}" + (f" ({v.result.reason})" if v.result.reason else "")
            for k, v in runs.items()
        )
        + ".",
        "",
    ]
    if not on_solo:
        md += [
            "## Beyond the paper",
            "",
            "### Discretisation: the control rate sets the steady-state error",
            "",
            "The twisting term switches ±α ≈ ±2 N m every tick; on I_xx = 8.85e-3 kg m² that is "
            "about 0.23 rad/s of σ per millisecond, so σ settles into a period-two limit cycle "
            "whose centre is not forced to zero. The attitude error is that centre divided by λ. "
            "The same nominal scenario at faster control and physics rates:",
            "",
            *rate_lines,
            "",
            "### Actuation: what the ideal torques ask of the rotors",
            "",
            "In the nominal run the mixer asked the rotors for "
            f"{metrics['nominal']['rotor_cmd_min_n']:.2f}"
            f" to {metrics['nominal']['rotor_cmd_max_n']:.2f} N, outside the Solo's [0, "
            f"{metrics['nominal']['rotor_max_thrust_n']:.2f}] N in "
            f"{metrics['nominal']['out_of_range_fraction'] * 100:.1f} % of ticks. With each rotor "
            f'clamped to that range (`actuation = "rotor"`) the nominal run '
            + (
                f"diverged: {rotor.result.reason}."
                if rotor.result.status != "ok"
                else "finished with steady-state errors "
                + ", ".join(
                    f"{a} {math.degrees(rm['axes'][a]['steady_state_error_rad']):+.3f} deg"
                    for a in AXES
                )
                + f", rotors saturated in {rm['saturation_fraction'] * 100:.1f} % of ticks."
            ),
            "",
        ]
    solo_lines, solo_failed = solo_plant_section(
        out_dir / "solo", PAPER_CONTROLLERS, None, progress
    )
    md += solo_lines
    report = out_dir / "report.md"
    write_text(report, "\n".join(md))
    return report, not_ok(flown) + solo_failed
