"""The reproduction report: every verdict follows from the measured metrics."""

import copy
import json

import pytest

from solo_sim.paper.reproduce import (
    claim_alpha,
    claim_disturbance,
    claim_nominal,
    claim_parametric,
    reproduce,
)
from solo_sim.trace import AXES


def _metrics(settle=0.8, overshoot=2.0, alpha=(2.001, 2.05)):
    return {
        "axes": {
            a: {
                "settling_time_s": settle,
                "overshoot_pct": overshoot,
                "steady_state_error_rad": 0.0,
                "alpha_min": alpha[0],
                "alpha_max": alpha[1],
            }
            for a in AXES
        }
    }


def test_nominal_claim_follows_settling_and_overshoot():
    assert claim_nominal(_metrics()).holds
    assert not claim_nominal(_metrics(settle=1.2)).holds
    assert not claim_nominal(_metrics(settle=None)).holds
    assert not claim_nominal(_metrics(overshoot=15.0)).holds
    m = _metrics()
    m["axes"]["yaw"]["settling_time_s"] = 1.01
    assert not claim_nominal(m).holds


def test_disturbance_and_parametric_claims_compare_with_nominal():
    nom = _metrics()
    assert claim_disturbance(nom, _metrics(settle=0.95)).holds
    assert not claim_disturbance(nom, _metrics(settle=1.05)).holds
    assert not claim_disturbance(_metrics(settle=None), _metrics()).holds
    assert claim_parametric(nom, _metrics(settle=0.85, overshoot=3.5)).holds
    assert not claim_parametric(nom, _metrics(settle=0.85, overshoot=4.5)).holds
    assert not claim_parametric(nom, _metrics(settle=0.95)).holds


def test_alpha_claim_reads_the_measured_range():
    runs = {"a": _metrics(), "b": _metrics(alpha=(2.001, 2.12))}
    assert claim_alpha(runs, 30.0).holds
    bad = copy.deepcopy(runs)
    bad["b"]["axes"]["yaw"]["alpha_max"] = 2.2
    c = claim_alpha(bad, 30.0)
    assert not c.holds and "2.2000" in c.measured


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep")
    report, failed = reproduce(out, progress=lambda _: None)
    return out, report, failed


def test_reproduce_writes_three_runs_and_a_report(reproduced):
    out, report, failed = reproduced
    # The paper's runs all finish. On the solo plant, whose differential thrust is a third of the
    # thrust model's, the paper's 0.5 N m torques on every axis tip some controllers over; each
    # is named (the report's solo section lists them), the others finish.
    assert failed and all(f.startswith("disturbance with ") and " on the solo plant: diverged "
                          in f for f in failed), failed  # fmt: skip
    for name in ("nominal", "disturbance", "parametric"):
        files = {p.name for p in (out / name).iterdir()}
        assert files == {"metrics.json", f"{name}_atsmc_seed0.mcap"}
    paper, solo = report.read_text().split("## Would it fly on a Solo?")
    assert paper.count("| IV ") == 4
    assert "## Beyond the paper" in paper and "10000 Hz" in paper
    assert solo.count("| IV D, ") == 4 and solo.count("| nominal |") == 5


def test_report_verdicts_are_the_claims_recomputed_from_the_written_metrics(reproduced):
    out, report, _ = reproduced
    m = {
        n: json.loads((out / n / "metrics.json").read_text())["metrics"]
        for n in ("nominal", "disturbance", "parametric")
    }
    text = report.read_text()
    for claim in (
        claim_nominal(m["nominal"]),
        claim_disturbance(m["nominal"], m["disturbance"]),
        claim_parametric(m["nominal"], m["parametric"]),
    ):
        row = f"| {claim.section} | {claim.paper} | {claim.measured} | " + (
            "yes |" if claim.holds else "**no** |"
        )
        assert row in text
