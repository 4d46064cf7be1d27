"""``solo-sim validate LOG --vehicle DIR`` on ArduCopter 4.x logs: a twin's rate loop scored on
the windows its calibration held out (``validation/rate4x.py``), on the three committed
known-truth logs flown by the real firmware."""

import json
import math
import subprocess

import numpy as np
import pytest

from solo_sim.calibration import calibrate
from solo_sim.validation import metrics as m
from solo_sim.validation import rate4x
from solo_sim.vehicle_file import open_vehicle

from .conftest import REPO, SOLO_SIM

SOLO_LOG = REPO / "data" / "sitl-solo" / "solo_sitl_seed22.bin"
PLUS_LOG = REPO / "data" / "sitl-quad-plus" / "quad_plus_sitl_seed23.bin"
HEAVY_LOG = REPO / "data" / "sitl-quad-x-heavy" / "quad_x_heavy_sitl_seed23.bin"
LOG171 = REPO / "data" / "solo-flight" / "log171.bin"


@pytest.fixture(scope="module")
def twins(sitl_twins, tmp_path_factory):
    """Each known-truth log's twin folder: the Solo's calibrated by the rule, the other two
    told their airframe (conftest.sitl_twins)."""
    solo = tmp_path_factory.mktemp("solo-twin")
    calibrate(SOLO_LOG, solo, progress=lambda _: None)
    return {"solo": (SOLO_LOG, solo), "quad-plus": (PLUS_LOG, sitl_twins["sitl-quad-plus"][2]),
            "quad-x-heavy": (HEAVY_LOG, sitl_twins["sitl-quad-x-heavy"][2])}  # fmt: skip


@pytest.fixture(scope="module")
def validated(twins):
    return {k: rate4x.validate_4x(log, open_vehicle(d), None, progress=lambda _: None)
            for k, (log, d) in twins.items()}  # fmt: skip


# Where a goal misses, measured (the plant's own numbers miss it by as much: test below).
PLUS_ROLL = ("the Quad +'s roll: R² 0.889 and J 145 on the held-out excitation; the replay with "
             "the plant's own numbers scores the same (0.890, 144): the reduced model, not the "
             "twin's numbers")  # fmt: skip
MISSES = {("quad-plus", "p", "rate-loop R² on the held-out excitation"): PLUS_ROLL,
          ("quad-plus", "p", "J of the target -> rate response"): PLUS_ROLL}  # fmt: skip
GOALS = ("rate-loop R² on the held-out excitation", "R² above the uncalibrated twin's",
         "J of the target -> rate response")  # fmt: skip
CASES = [
    pytest.param(v, a, g, id=f"{v}-{a}-{g}",
                 marks=[pytest.mark.xfail(strict=True, reason=MISSES[v, a, g])]
                 if (v, a, g) in MISSES else [])
    for v in ("solo", "quad-plus", "quad-x-heavy") for a in "pqr" for g in GOALS
]  # fmt: skip


@pytest.mark.parametrize(("vehicle", "axis", "goal"), CASES)
def test_each_twin_meets_its_goals_on_the_held_out_excitation(vehicle, axis, goal, validated):
    """R² at least 0.9 (issue 23's bar), above the uncalibrated twin's, and J at most 100, per
    body axis on the last thirds of the ACRO bursts, which no fit read."""
    v = validated[vehicle]
    found = [g for g in v.goals if g["goal"] == goal and g["axis"] == axis]
    assert len(found) == 1 and found[0]["met"] is True, found


def test_the_windows_are_the_calibrations_held_out_thirds(validated, twins):
    """By default the windows are the twin's [meta] holdout_windows_s of this log: the Loiter's
    last third (hover) and each ACRO burst's (excitation), none overlapping a fit window."""
    v = validated["solo"]
    assert [h.window for h in v.windows] == [tuple(w) for w in v.twin.meta["holdout_windows_s"]]
    assert [(h.kind, h.mode) for h in v.windows] == [("hover", "LOITER")] + [
        ("excitation", "ACRO")] * 3  # fmt: skip
    assert v.overlap == []
    fits = v.twin.meta["fit_windows_s"]
    assert all(b <= w[0] or a >= w[1] for h in v.windows for w in [h.window] for a, b in fits)


def test_the_replay_flies_the_twins_numbers_and_tells_a_bad_twin_from_a_good_one(twins, tmp_path):
    """The same twin with its lags tripled, or its slopes halved, scores lower R² on every
    axis and misses the bar: the score can fail. A twin's file is what flies (its [plant]
    numbers override its calibration's)."""
    log, folder = twins["quad-x-heavy"]
    good = rate4x.validate_4x(log, open_vehicle(folder), None, progress=lambda _: None)
    toml = (folder / "vehicle.toml").read_text()
    cal = good.twin.plant
    for name, extra in (
        ("slow", f"motor_time_constant_s = {3 * cal.motor_time_constant_s!r}\n"
                 f"motor_time_constant_roll_s = {3 * cal.axis_time_constants_s[0]!r}\n"
                 f"motor_time_constant_pitch_s = {3 * cal.axis_time_constants_s[1]!r}\n"),
        ("weak", f"thrust_slope_roll = {cal.thrust_slope_roll / 2!r}\n"
                 f"thrust_slope_pitch = {cal.thrust_slope_pitch / 2!r}\n"
                 f"thrust_slope_yaw = {cal.thrust_slope_yaw / 2!r}\n"),
    ):  # fmt: skip
        bad = tmp_path / name
        bad.mkdir()
        for f in ("calibration.toml", "arducopter.parm"):
            (bad / f).write_bytes((folder / f).read_bytes())
        (bad / "vehicle.toml").write_text(toml + extra)
        v = rate4x.validate_4x(log, open_vehicle(bad), None, progress=lambda _: None)
        for a in "pqr":
            mine, theirs = v.scores[v.twin.name][a], good.scores[good.twin.name][a]
            assert mine["excitation_r2"] < theirs["excitation_r2"] - 0.05, (name, a)
            assert mine["excitation_r2"] < rate4x.R2_BAR, (name, a, mine["excitation_r2"])


def test_the_quad_plus_roll_miss_is_the_replays_model_not_the_twins_numbers(twins, tmp_path):
    """The plant's own slopes and lags (the truth: 1 and 0.04 s) in place of the fitted ones
    score the Quad +'s roll within 0.01 of the twin's R²: its miss of 0.9 is what the reduced
    replay leaves out of the MuJoCo plant, not a wrong fit."""
    log, folder = twins["quad-plus"]
    fitted = rate4x.validate_4x(log, open_vehicle(folder), None, progress=lambda _: None)
    truth = tmp_path / "truth"
    truth.mkdir()
    for f in ("calibration.toml", "arducopter.parm"):
        (truth / f).write_bytes((folder / f).read_bytes())
    (truth / "vehicle.toml").write_text((folder / "vehicle.toml").read_text() + "".join(
        f"{k} = {v!r}\n" for k, v in (
            ("motor_time_constant_s", 0.04), ("motor_time_constant_roll_s", 0.04),
            ("motor_time_constant_pitch_s", 0.04), ("thrust_slope_roll", 1.0),
            ("thrust_slope_pitch", 1.0), ("thrust_slope_yaw", 1.0))))  # fmt: skip
    v = rate4x.validate_4x(log, open_vehicle(truth), None, progress=lambda _: None)
    mine, plant = fitted.scores[fitted.twin.name]["p"], v.scores[v.twin.name]["p"]
    assert abs(mine["excitation_r2"] - plant["excitation_r2"]) < 0.01
    assert plant["excitation_r2"] < rate4x.R2_BAR


def test_a_hover_is_reported_beside_its_floor_without_a_bar(validated):
    """The held-out Loiter's roll and pitch rates answer the gusts: the logged targets
    themselves explain less than none of them (floor R² < 0), so no replay driven by them can;
    the twin is reported beside that floor and no goal reads it."""
    for v in validated.values():
        x = v.scores[v.twin.name]
        for a in "pq":
            assert x[a]["hover_r2_floor"] < 0.2 and math.isfinite(x[a]["hover_r2"])
        assert not any("hover" in g["goal"] for g in v.goals)


def test_the_cli_writes_the_report_and_the_series(twins, tmp_path):
    log, folder = twins["solo"]
    out = tmp_path / "v"
    r = subprocess.run([SOLO_SIM, "validate", str(log), "--vehicle", str(folder), "--out",
                        str(out)], capture_output=True, text=True, timeout=300)  # fmt: skip
    assert r.returncode == 0, r.stderr
    doc = json.loads((out / "validation.json").read_text())
    assert len(doc["goals"]) == 9 and all(g["met"] for g in doc["goals"])
    assert [w["kind"] for w in doc["windows"]] == ["hover"] + ["excitation"] * 3
    rows = (out / "rate_series.csv").read_text().splitlines()
    assert rows[0].startswith("t_s,who,p_dps,q_dps,r_dps,p_ref_dps")
    assert {row.split(",")[1] for row in rows[1:]} == {"real", doc["twin"], "uncalibrated twin"}
    md = (out / "validation.md").read_text()
    assert "Not the MuJoCo model" in md and "| p | " in md
    assert (out / "figures" / "validation_bode.png").exists()
    assert "goals met: 9 of 9" in r.stdout


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        ([str(SOLO_LOG)], "--vehicle: " + str(SOLO_LOG) + " is an ArduCopter 4.x log"),
        ([str(SOLO_LOG), "--vehicle", "{solo}", "--plant", "solo"],
         "--vehicle: it replaces the plant; give --vehicle or --plant, not both"),
        ([str(SOLO_LOG), "--vehicle", "{solo}", "--window", "50:52"],
         "--window: 50:52 is not inside one airborne flight mode of solo_sitl_seed22.bin"),
        ([str(SOLO_LOG), "--vehicle", "{solo}", "--window", "95:x"],
         "--window: '95:x' is not START:END"),
        ([str(HEAVY_LOG), "--vehicle", "{quad-plus}"],
         "the twin is a Quad + and quad_x_heavy_sitl_seed23.bin a Quad X"),
        ([str(LOG171), "--vehicle", "{quad-x-heavy}", "--window", "100:110"],
         "a 3.3 log is the Solo's (log171.bin)"),
    ],
)  # fmt: skip
def test_bad_input_is_one_line_exit_2_and_writes_nothing(argv, message, twins, tmp_path):
    argv = [a.format(**{k: str(d) for k, (_, d) in twins.items()}) for a in argv]
    out = tmp_path / "o"
    r = subprocess.run([SOLO_SIM, "validate", *argv, "--out", str(out)], capture_output=True,
                       text=True, timeout=300)  # fmt: skip
    assert r.returncode == 2, (r.stdout, r.stderr)
    line = r.stderr.strip()
    assert "\n" not in line and message in line, line
    assert not out.exists()


def test_a_window_on_fitted_data_is_scored_and_said(twins):
    log, folder = twins["solo"]
    said = []
    v = rate4x.validate_4x(log, open_vehicle(folder), "95:99", progress=lambda _: None,
                           warn=said.append)  # fmt: skip
    assert v.overlap == [(95.0, 99.0)] and len(said) == 1 and "fitted on" in said[0]


def test_a_frequency_response_of_separate_records_spans_no_gap():
    """Welch over two records of y = 2 u (a 6.02 dB gain, no phase): exactly that, coherence
    1, though the records are unrelated at their joint (joined, the jump would leak)."""
    rng = np.random.default_rng(7)
    u1, u2 = rng.normal(size=200), 5.0 + rng.normal(size=150)
    resp = m.records_response([(u1, 2 * u1), (u2, 2 * u2)], 50.0, 64)
    np.testing.assert_allclose(resp.gain_db, 20 * np.log10(2.0), atol=1e-9)
    np.testing.assert_allclose(resp.phase_deg, 0.0, atol=1e-9)
    np.testing.assert_allclose(resp.coherence, 1.0, atol=1e-9)
    assert resp.input_power.shape == resp.f_hz.shape
    n1, n2 = (200 - 64) // 32 + 1, (150 - 64) // 32 + 1
    one = m.frequency_response(u1, 2 * u1, 50.0, 64)
    np.testing.assert_allclose(resp.input_power * (n1 + n2),
                               one.input_power * n1 + m.frequency_response(
                                   u2, 2 * u2, 50.0, 64).input_power * n2)  # fmt: skip


def test_the_bundled_solo_folder_validates_log171_as_the_solo_plant(tmp_path):
    """A 3.3 log with ``--vehicle models/solo`` is the MuJoCo validate of ``--plant solo``: the
    same numbers (to rounding: the body is built from the folder's mass and arm)."""
    docs = {}
    for name, flag in (("vehicle", ["--vehicle", str(REPO / "models" / "solo")]),
                       ("plant", ["--plant", "solo"])):  # fmt: skip
        r = subprocess.run([SOLO_SIM, "validate", str(LOG171), "--window", "100:106", *flag,
                            "--out", str(tmp_path / name)], capture_output=True, text=True,
                           timeout=600)  # fmt: skip
        assert r.returncode == 0, r.stderr
        docs[name] = json.loads((tmp_path / name / "validation.json").read_text())
    assert docs["vehicle"]["plant"] == "log171" and docs["plant"]["plant"] == "solo"
    for axis, x in docs["plant"]["axes"].items():
        y = docs["vehicle"]["axes"][axis]
        assert y["rate_r2"] == pytest.approx(x["rate_r2"], rel=1e-9)
        assert y["mismatch_cost_j"] == pytest.approx(x["mismatch_cost_j"], rel=1e-9)
        for k, val in x["attitude_rms_deg"].items():
            assert y["attitude_rms_deg"][k] == pytest.approx(val, rel=1e-9)
    assert [g["met"] for g in docs["vehicle"]["goals"]] == [
        g["met"] for g in docs["plant"]["goals"]
    ]
