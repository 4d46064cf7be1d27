"""``solo-sim compare`` and ``replay-log`` end to end on short horizons."""

import csv
import math

import numpy as np
import pytest

from solo_sim.errors import InputError
from solo_sim.flightlog import default_log_path, read_attitude
from solo_sim.paper.claims import PAPER_CONTROLLERS
from solo_sim.paper.compare import compare, parse_controllers
from solo_sim.replay import replay, write_replay

FIGURES = {"fig3_nominal_response", "fig4_torques", "fig5_disturbance_response",
           "fig6_parametric_vs_nominal", "fig8_torques_by_controller", "fig9_roll_pitch_all",
           "fig10_yaw_error_zoom"}  # fmt: skip


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp")
    report, ok = compare([], list(PAPER_CONTROLLERS), out, duration_s=2.5, progress=lambda _: None)
    return out, report, ok


def test_compare_writes_table_logs_and_figures(compared):
    out, report, ok = compared
    assert ok
    rows = list(csv.DictReader(open(out / "metrics.csv", encoding="utf-8")))
    assert len(rows) == 15
    assert {(r["scenario"], r["controller"]) for r in rows} == {
        (s, c) for s in ("nominal", "disturbance", "parametric") for c in PAPER_CONTROLLERS
    }
    assert len(list((out / "logs").glob("*.mcap"))) == 15
    figs = sorted((out / "figures").iterdir())
    assert {p.stem for p in figs} == FIGURES and len(figs) == 2 * len(FIGURES)
    assert all(p.stat().st_size > 5000 for p in figs)
    paper, solo = report.read_text().split("## Would it fly on a Solo?")
    assert paper.count("| IV D, ") == 4
    assert (out / "metrics.md").read_text().count("\n") == 17
    # The same study on the solo plant: its own logs, table and claims.
    assert solo.count("| IV D, ") == 4
    assert len(list((out / "solo" / "logs").glob("*.mcap"))) == 15
    assert len(list(csv.DictReader(open(out / "solo" / "metrics.csv", encoding="utf-8")))) == 15


def test_compare_claims_follow_the_table(compared):
    out, report, _ = compared
    rows = list(csv.DictReader(open(out / "metrics.csv", encoding="utf-8")))
    iae = {
        r["controller"]: sum(float(r[f"{a}_iae_rad_s"]) for a in ("roll", "pitch", "yaw"))
        for r in rows
        if r["scenario"] == "disturbance"
    }
    atsmc_smallest = all(iae["atsmc"] < v for c, v in iae.items() if c != "atsmc")
    line = next(ln for ln in report.read_text().splitlines() if ln.startswith("| IV D, dist"))
    assert line.endswith("| yes |" if atsmc_smallest else "| **no** |")


def test_pid_rows_run_at_400_hz(compared):
    out, _, _ = compared
    rows = list(csv.DictReader(open(out / "metrics.csv", encoding="utf-8")))
    rates = {r["controller"]: r["control_rate_hz"] for r in rows}
    assert rates["pid"] == "400" and rates["atsmc"] == "1000"


def test_controller_list_is_checked():
    assert parse_controllers("atsmc, pid") == ["atsmc", "pid"]
    with pytest.raises(InputError, match="--controllers: unknown controller 'x'"):
        parse_controllers("atsmc,x")
    with pytest.raises(InputError, match="named twice"):
        parse_controllers("pid,pid")


@pytest.fixture(scope="module")
def replayed():
    return replay(default_log_path(), "30:45", ["atsmc", "pid"], "ideal", progress=lambda _: None)


def test_replay_rms_is_computed_from_the_log_and_the_runs(replayed, tmp_path):
    att = read_attitude(default_log_path()).window(30, 45)
    real_roll = math.sqrt(np.mean((att.roll_deg - att.des_roll_deg) ** 2))
    assert replayed.rms["real"]["roll"] == pytest.approx(real_roll)
    assert replayed.status == {"atsmc": "ok", "pid": "ok"}
    for ctl in ("atsmc", "pid"):
        assert all(0.0 < v < 10.0 for v in replayed.rms[ctl].values())
    assert replayed.rms["atsmc"] != replayed.rms["pid"]
    report = write_replay(replayed, default_log_path(), tmp_path)
    assert "| real Solo vs its set-points |" in report.read_text()
    assert (tmp_path / "figures" / "replay_attitude.png").stat().st_size > 5000


def test_replay_starts_from_the_real_attitude(replayed):
    for _ctl, tr in replayed.sims.items():
        assert math.degrees(tr["roll"][0]) == pytest.approx(replayed.real["roll"][0], abs=1e-6)
        assert math.degrees(tr["pitch"][0]) == pytest.approx(replayed.real["pitch"][0], abs=1e-6)
