"""``solo-sim compare`` and ``replay-log`` end to end on short horizons."""

import csv
import math
import re
import textwrap

import numpy as np
import pytest

from solo_sim.errors import InputError
from solo_sim.paper.claims import PAPER_CONTROLLERS
from solo_sim.paper.compare import compare, parse_controllers
from solo_sim.validation.flightlog import default_log_path, read_attitude
from solo_sim.validation.replay import replay, write_replay

from .test_cli import solo

FIGURES = {"fig3_nominal_response", "fig4_torques", "fig5_disturbance_response",
           "fig6_parametric_vs_nominal", "fig8_torques_by_controller", "fig9_roll_pitch_all",
           "fig10_yaw_error_zoom"}  # fmt: skip


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp")
    report, failed = compare([], list(PAPER_CONTROLLERS), out, duration_s=2.5,
                             progress=lambda _: None)  # fmt: skip
    return out, report, failed


def test_compare_writes_table_logs_and_figures(compared):
    out, report, failed = compared
    # Every run finished on the paper plant. On the solo plant the paper's 0.5 N m yaw torque is
    # more than its identified yaw authority holds, the vehicle spins up, and some controllers
    # leave the envelope; each such run is named, with its reason, and the others finish.
    assert failed and all(f.startswith("disturbance with ") and " on the solo plant: " in f
                          for f in failed), failed  # fmt: skip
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


CONTROLLERS = """
    class Boom:
        def __init__(self, kp=1.0):
            raise RuntimeError("no calibration table")
        def __call__(self, t, state, ref):
            return (0.0, 0.0, 0.0)

    def rolls(t, state, ref):
        if ref.roll != 0.0:
            raise RuntimeError("asked to roll")
        return (0.0, 0.0, 0.0)
"""


@pytest.fixture
def calm(tmp_path):
    """A scenario with no step (``rolls`` flies it), and the controllers beside it."""
    (tmp_path / "mine.py").write_text(textwrap.dedent(CONTROLLERS))
    scn = tmp_path / "calm.toml"
    scn.write_text("duration_s = 0.3\n")
    return scn


def _rows(path):
    return {
        (r["scenario"], r["controller"]): r for r in csv.DictReader(open(path, encoding="utf-8"))
    }


def test_compare_reports_a_controller_whose_init_raises_as_failed_and_finishes(calm, tmp_path):
    out = tmp_path / "c"
    r = solo("compare", calm, "--controllers", f"atsmc,{calm.parent / 'mine.py'}:Boom",
             "--plant", "solo", "--out", out)  # fmt: skip
    assert (r.returncode, r.stderr) == (1, "")
    why = "__init__ raised RuntimeError: no calibration table (mine.py line 4)"
    assert r.stdout.splitlines()[-1] == (
        f"1 run did not finish ok: calm with mine.py:Boom on the solo plant: failed ({why})"
    )
    rows = _rows(out / "metrics.csv")
    assert rows[("calm", "atsmc")]["status"] == "ok"
    assert float(rows[("calm", "atsmc")]["roll_iae_rad_s"]) > 0.0
    boom = rows[("calm", "mine.py:Boom")]
    assert (boom["status"], boom["reason"]) == ("failed", f"controller mine.py:Boom: {why}")
    assert all(boom[f"{a}_iae_rad_s"] == "" for a in ("roll", "pitch", "yaw"))
    assert [p.name for p in (out / "logs").iterdir()] == ["calm_atsmc_solo_seed0.mcap"]
    report = (out / "compare.md").read_text()
    assert "| calm | mine.py:Boom | failed | – | – | – | – | – | – |" in report
    assert f"- calm with mine.py:Boom on the solo plant: failed ({why})" in report


def test_compare_exit_status_and_last_line_count_the_solo_plant_section(calm, tmp_path):
    out = tmp_path / "c"
    r = solo("compare", calm, "--controllers", f"{calm.parent / 'mine.py'}:rolls",
             "--duration", "0.6", "--out", out)  # fmt: skip
    assert r.returncode == 1 and "Traceback" not in r.stderr
    # No torque at all: the 0.5 N m disturbance tips it over before its roll step.
    failed = "failed (raised RuntimeError: asked to roll at tick 500 (t = 0.5000 s))"
    last = r.stdout.splitlines()[-1]
    tipped = re.search(r"at t = (\d\.\d{4}) s\)", last)
    # Uncontrolled, 0.5 N m about roll on Table 1's 0.00885 kg m² takes sqrt(2 (π/2) I / τ) =
    # 0.24 s to 90 deg; the motors' own torque, flapping and pitch change it by a fraction.
    assert tipped and 0.15 < float(tipped.group(1)) < 0.4, last
    fails = [
        f"nominal with mine.py:rolls on the solo plant: {failed}",
        "disturbance with mine.py:rolls on the solo plant: diverged (roll or pitch left the "
        f"paper's envelope A.4 (|angle| > 90 deg) at t = {tipped.group(1)} s)",
        f"parametric with mine.py:rolls on the solo plant: {failed}",
    ]
    assert last == "3 runs did not finish ok: " + "; ".join(fails)
    assert _rows(out / "metrics.csv")[("calm", "mine.py:rolls")]["status"] == "ok"
    statuses = [row["status"] for row in _rows(out / "solo" / "metrics.csv").values()]
    assert statuses == ["failed", "diverged", "failed"]
    paper, solo_section = (out / "compare.md").read_text().split("## Would it fly on a Solo?")
    assert "Every run finished ok." in paper
    assert all(f"- {line}" in solo_section for line in fails)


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


def test_replay_gives_failed_controllers_their_reason_a_status_and_no_rms(calm, tmp_path):
    out, mine = tmp_path / "r", calm.parent / "mine.py"
    r = solo("replay-log", default_log_path(), "--window", "150:152", "--controllers",
             f"atsmc,{mine}:Boom,{mine}:rolls", "--out", out)  # fmt: skip
    assert r.returncode == 1 and "Traceback" not in r.stderr
    boom_why = "__init__ raised RuntimeError: no calibration table (mine.py line 4)"
    rolls_why = "raised RuntimeError: asked to roll at tick 0 (t = 0.0000 s)"
    assert r.stdout.splitlines()[-1] == (
        "2 runs did not finish ok: "
        f"replay-log171 with mine.py:Boom on the paper plant: failed ({boom_why}); "
        f"replay-log171 with mine.py:rolls on the paper plant: failed ({rolls_why})"
    )
    boom, rolls = f"controller mine.py:Boom: {boom_why}", f"controller mine.py:rolls: {rolls_why}"
    rows = list(csv.reader(open(out / "replay_rms.csv", encoding="utf-8")))
    assert rows[0] == ["who", "rms_roll_deg", "rms_pitch_deg", "rms_yaw_deg", "status", "reason"]
    assert [row[0] for row in rows[1:4]] == ["real", "atsmc", "atsmc vs real"]
    assert all(0.0 < float(v) < 10.0 for row in rows[1:4] for v in row[1:4])
    assert [row[4] for row in rows[1:4]] == ["", "ok", "ok"]
    assert rows[4:] == [
        ["mine.py:Boom", "", "", "", "failed", boom],
        ["mine.py:Boom vs real", "", "", "", "failed", boom],
        ["mine.py:rolls", "", "", "", "failed", rolls],
        ["mine.py:rolls vs real", "", "", "", "failed", rolls],
    ]
    report = (out / "replay.md").read_text()
    assert "| simulated mine.py:rolls vs the real attitude | – | – | – | failed |" in report
    assert (out / "figures" / "replay_attitude.png").stat().st_size > 5000
