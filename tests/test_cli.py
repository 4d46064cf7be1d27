"""The command line as a user meets it: files written, exit status, one-line errors."""

import json
import os
import subprocess
import sys

import pytest

from .bad_calibrations import BAD_CALIBRATIONS, IDS, scenario_beside, write_calibration
from .conftest import REPO

NOMINAL = REPO / "scenarios" / "nominal.toml"
LOG = REPO / "data" / "solo-flight" / "log171.bin"


def solo(*args, cwd=None):
    exe = os.path.join(os.path.dirname(sys.executable), "solo-sim")
    return subprocess.run(
        [exe, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=300
    )


def test_run_writes_exactly_one_log_and_its_metrics(tmp_path):
    out = tmp_path / "out dir é"  # spaces and unicode in paths
    r = solo("run", NOMINAL, "--out", out, "--duration", "1.5", "--seed", "3")
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "nominal_atsmc_seed3.mcap"]
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "ok" and m["seed"] == 3 and m["log"] == "nominal_atsmc_seed3.mcap"
    assert m["metrics"]["simulated_s"] == 1.5
    assert "settling time 2% (s)" in r.stdout and "roll" in r.stdout


def _one_line_error(r, starts):
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f"solo-sim: error: {starts}"), lines[0]
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize(
    ("content", "starts"),
    [
        ("duration_s = 1.0\nbogus = 2\n", "{f}: bogus: unknown key"),
        ("[vehicle]\npayload_mass_kg = nan\n", "{f}: vehicle.payload_mass_kg: must be finite"),
        (
            "[vehicle]\ninertia_delta = [[0, 0.0044, -0.0077], [0.0044, 0, 0.0115], "
            "[-0.0077, 0.0115, 0]]\n",
            "{f}: vehicle.inertia_delta / vehicle.payload_*: the "
            "vehicle's inertia is not positive definite (eigenvalues -0.0002951",
        ),
        ("[sim]\ncontrol_rate_hz = 333\n", "{f}: sim.control_rate_hz: 333 Hz does not divide"),
        ('[plant]\npreset = "real"\n', "{f}: plant.preset: must be one of paper, solo"),
        ("[plant]\nwings = 2\n", "{f}: plant.wings: unknown key"),
        ('[plant]\nmotor_time_constant_s = "fast"\n', "{f}: plant.motor_time_constant_s: expected"),
        ("[plant]\nlatency_s = 0.0013\n", "{f}: plant.latency_s: 0.0013 s is not a whole number"),
        ("[plant]\nrotor_drag_n_s_m = -1\n", "{f}: plant.rotor_drag_n_s_m: must be >= 0"),
        ("[plant]\nturbulence_w20_m_s = inf\n", "{f}: plant.turbulence_w20_m_s: must be finite"),
        (
            '[plant]\nallocation = "firmware"\nthrust_expo = 1.5\n',
            "{f}: plant.thrust_expo: must be",
        ),
    ],
)
def test_bad_scenario_exits_2_with_one_line_and_leaves_nothing(tmp_path, content, starts):
    f = tmp_path / "bad.toml"
    f.write_text(content)
    out = tmp_path / "out"
    r = solo("run", f, "--out", out)
    _one_line_error(r, starts.format(f=f))
    assert not out.exists()


def test_bad_options_exit_2(tmp_path):
    out = tmp_path / "out"
    _one_line_error(
        solo("run", NOMINAL, "--controller", "lqr", "--out", out),
        "--controller: unknown controller 'lqr'",
    )
    _one_line_error(
        solo("run", tmp_path / "missing.toml", "--out", out),
        f"{tmp_path / 'missing.toml'}: no such scenario file",
    )
    _one_line_error(
        solo("run", NOMINAL, "--duration", "0.0001", "--out", out),
        f"{NOMINAL}: --duration: 0.0001 s is not a whole number of control periods",
    )
    assert not out.exists()
    blocker = tmp_path / "file"
    blocker.write_text("x")
    _one_line_error(
        solo("run", NOMINAL, "--duration", "0.1", "--out", blocker / "sub"),
        f"--out: cannot create the output folder {blocker / 'sub'}",
    )
    r = solo("run", NOMINAL, "--seed", "x")
    assert r.returncode == 2 and "invalid int value" in r.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [(["--seed", "-1"], "--seed: must be between 0 and 2^63 - 1, got -1"),
     (["--duration", "nan"], "--duration: must be finite, got nan"),
     (["--duration", "0"], "--duration: must be > 0 and <= 1000, got 0"),
     (["--duration", "1e9"], "--duration: must be > 0 and <= 1000, got 1e+09")],
)  # fmt: skip
def test_overrides_are_named_by_their_flags(tmp_path, args, message):
    # The same checks as the Python API's (which names duration_s, seed), worded with the flags.
    out = tmp_path / "out"
    r = solo("run", NOMINAL, *args, "--out", out)
    _one_line_error(r, message)
    assert r.stderr.strip() == f"solo-sim: error: {message}"
    assert not out.exists()


def test_diverged_run_exits_1_and_keeps_its_log(tmp_path):
    f = tmp_path / "unstable.toml"
    f.write_text(
        "duration_s = 2.0\n[sim]\ncontrol_rate_hz = 50\n[controller.gains]\n"
        "alpha_min = [20.0, 20.0, 20.0]\nalpha_max = [21.0, 21.0, 21.0]\n"
        "[reference]\nroll_deg = [[0.1, 10.0]]\n"
    )
    r = solo("run", f, "--out", tmp_path / "o")
    assert r.returncode == 1
    assert "diverged (roll or pitch left the paper's envelope" in r.stdout
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["status"] == "diverged" and m["reason"].startswith("roll or pitch")
    assert (tmp_path / "o" / "unstable_atsmc_seed0.mcap").stat().st_size > 0


def test_help_lists_the_commands():
    r = solo("--help")
    assert r.returncode == 0 and "run" in r.stdout and "reproduce" in r.stdout


def test_compare_and_replay_refuse_bad_options_with_one_line(tmp_path):
    _one_line_error(
        solo("compare", "--controllers", "atsmc,lqr", "--out", tmp_path / "c"),
        "--controllers: unknown controller 'lqr'",
    )
    _one_line_error(
        solo(
            "replay-log",
            REPO / "data" / "solo-flight" / "log171.bin",
            "--window",
            "300:400",
            "--out",
            tmp_path / "r",
        ),
        "--window: 300:400 is outside the log's attitude records (11.5 to 254.0 s)",
    )
    _one_line_error(
        solo("replay-log", tmp_path / "none.bin", "--out", tmp_path / "r"),
        f"{tmp_path / 'none.bin'}: no such flight log",
    )
    assert not (tmp_path / "c").exists() and not (tmp_path / "r").exists()


def test_a_run_without_video_imports_no_gl_module(tmp_path):
    code = (
        "import sys\n"
        "from solo_sim.cli import main\n"
        f"args = ['run', {str(NOMINAL)!r}, '--duration', '0.1', '--out', {str(tmp_path)!r}]\n"
        "assert main(args) == 0\n"
        "gl = sorted(m for m in sys.modules if m.split('.')[0] in ('OpenGL', 'glfw')\n"
        "            or m in ('mujoco.egl', 'mujoco.osmesa', 'mujoco.glfw'))\n"
        "print(gl)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       timeout=120)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]"


def test_run_on_the_solo_plant_says_so_and_logs_the_plant_channels(tmp_path):
    r = solo("run", NOMINAL, "--plant", "solo", "--duration", "0.5", "--out", tmp_path)
    assert r.returncode == 0, r.stderr
    assert "on the solo plant" in r.stdout
    c = solo("check", tmp_path / "nominal_atsmc_solo_seed0.mcap")
    assert c.returncode == 0 and "/solo/imu 500" in c.stdout and "/solo/wind 500" in c.stdout
    r = solo("run", NOMINAL, "--plant", "wind", "--out", tmp_path / "x")
    assert r.returncode == 2 and "invalid choice: 'wind'" in r.stderr
    assert not (tmp_path / "x").exists()


def test_runs_on_two_plants_into_one_folder_keep_both_logs_and_both_metrics(tmp_path):
    for plant in ("paper", "solo"):
        r = solo("run", "nominal", "--plant", plant, "--duration", "0.3", "--out", tmp_path)
        assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "metrics.json", "metrics_solo.json", "nominal_atsmc_seed0.mcap",
        "nominal_atsmc_solo_seed0.mcap",
    ]  # fmt: skip
    paper = json.loads((tmp_path / "metrics.json").read_text(encoding="utf-8"))
    solo_ = json.loads((tmp_path / "metrics_solo.json").read_text(encoding="utf-8"))
    assert (paper["log"], paper["plant"]) == ("nominal_atsmc_seed0.mcap", "paper")
    assert (solo_["log"], solo_["plant"]) == ("nominal_atsmc_solo_seed0.mcap", "solo")
    assert f"metrics: {tmp_path / 'metrics_solo.json'}" in r.stdout


def test_replays_on_two_plants_into_one_folder_keep_both_reports(tmp_path):
    log = REPO / "data" / "solo-flight" / "log171.bin"
    for plant in ("paper", "solo"):
        r = solo("replay-log", log, "--window", "150:152", "--controllers", "pid", "--plant", plant,
                 "--out", tmp_path)  # fmt: skip
        assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "attitude_series.csv", "attitude_series_solo.csv", "figures", "replay.md",
        "replay_rms.csv", "replay_rms_solo.csv", "replay_solo.md",
    ]  # fmt: skip
    series = (tmp_path / "attitude_series_solo.csv").read_text(encoding="utf-8").splitlines()
    assert series[0] == "t_s,who,roll_deg,pitch_deg,yaw_deg,roll_ref_deg,pitch_ref_deg,yaw_ref_deg"
    assert {row.split(",")[1] for row in series[1:]} == {"real", "pid"}
    assert "`paper` plant" in (tmp_path / "replay.md").read_text(encoding="utf-8")
    solo_md = (tmp_path / "replay_solo.md").read_text(encoding="utf-8")
    assert "`solo` plant" in solo_md and "](figures/replay_attitude_solo.png)" in solo_md
    figures = sorted(p.name for p in (tmp_path / "figures").iterdir())
    assert [f for f in figures if f.endswith(".png")] == [
        "replay_attitude.png", "replay_attitude_solo.png",
    ]  # fmt: skip


def _stdout_closed_early(*args):
    """solo-sim's exit status and stderr with its stdout a pipe whose reader has closed before
    the first write (`solo-sim ... | head` once head has its line)."""
    exe = os.path.join(os.path.dirname(sys.executable), "solo-sim")
    p = subprocess.Popen([exe, *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()  # the only reader: the child's writes now fail with EPIPE
    err = p.stderr.read().decode()
    p.stderr.close()
    return p.wait(timeout=300), err


def test_a_pipe_closed_early_ends_every_command_quietly_with_141(tmp_path):
    # 2.5 s: past the last reference step, so a run has nothing of its own to say on stderr.
    run = ("run", "nominal", "--duration", "2.5", "--out", tmp_path)
    assert _stdout_closed_early(*run) == (141, "")
    log = tmp_path / "nominal_atsmc_seed0.mcap"
    meta = json.loads((tmp_path / "metrics.json").read_text(encoding="utf-8"))
    assert meta["status"] == "ok" and meta["log"] == log.name  # the run itself was whole
    assert _stdout_closed_early("check", log) == (141, "")
    assert _stdout_closed_early("controllers") == (141, "")
    assert _stdout_closed_early("--help") == (0, "")  # argparse drops the error itself
    assert solo("check", log).returncode == 0


def test_calibrate_refuses_a_missing_or_foreign_log_with_one_line(tmp_path):
    _one_line_error(solo("calibrate", tmp_path / "no.bin", "--out", tmp_path / "c"),
                    f"{tmp_path / 'no.bin'}: no such flight log")  # fmt: skip
    text = tmp_path / "notes.bin"
    text.write_text("hello")
    _one_line_error(solo("calibrate", text, "--out", tmp_path / "c"),
                    f"{text}: not an ArduPilot DataFlash log")  # fmt: skip
    assert not (tmp_path / "c").exists()


# The faults a user met, each through `solo-sim run` of a scenario beside its calibration file.
USER_FAULTS = (
    "battery_v_max.value=0",
    "rotor_ref_thrust_n.value=0",
    "battery_open_circuit_v.value=0",
    "motor_time_constant_s.value=-0.5",
    "battery_discharge_v_per_mah.value=-0.001",
    'motor_time_constant_s.unit="ms"',
)


@pytest.mark.parametrize("case", USER_FAULTS)
def test_run_refuses_a_bad_calibration_file_with_one_line_and_writes_nothing(tmp_path, case):
    entry, key, text, tail = BAD_CALIBRATIONS[IDS.index(case)]
    folder, elsewhere = tmp_path / "scn", tmp_path / "elsewhere"
    folder.mkdir(), elsewhere.mkdir()
    cal = write_calibration(folder / "cal.toml", entry, key, text)
    out = tmp_path / "out"
    r = solo("run", scenario_beside(folder), "--out", out, cwd=elsewhere)
    _one_line_error(r, f"{cal.resolve()}: {tail}")
    assert r.stderr.strip() == f"solo-sim: error: {cal.resolve()}: {tail}"
    assert not out.exists()


def test_run_finds_the_calibration_beside_the_scenario_from_another_folder(tmp_path):
    folder, elsewhere = tmp_path / "scn", tmp_path / "elsewhere"
    folder.mkdir(), elsewhere.mkdir()
    missing = solo("run", scenario_beside(folder), "--out", tmp_path / "out", cwd=elsewhere)
    _one_line_error(missing, f"{folder / 'solo.toml'}: plant.calibration: no such calibration "
                    f"file {(folder / 'cal.toml').resolve()}")  # fmt: skip
    assert not (tmp_path / "out").exists()
    write_calibration(folder / "cal.toml", "motor_time_constant_s", "value", "0.05")
    r = solo("run", scenario_beside(folder), "--out", tmp_path / "out", cwd=elsewhere)
    assert r.returncode == 0, r.stderr
    assert "on the solo plant" in r.stdout


def test_calibrate_checks_out_before_the_fit(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("")
    for out in (afile, afile / "sub"):
        r = solo("calibrate", LOG, "--out", out)
        _one_line_error(r, f"--out: cannot create the output folder {out}: {afile} is not a folder")
        assert r.stdout == ""  # not even "reading": the fit never started
    assert afile.read_text() == ""


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write any folder")
def test_calibrate_refuses_an_unwritable_out_before_the_fit(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o555)
    r = solo("calibrate", LOG, "--out", ro / "cal")
    _one_line_error(r, f"--out: the output folder {ro / 'cal'} is not writable (its folder {ro} "
                    "is not writable)")  # fmt: skip
    assert r.stdout == "" and not list(ro.iterdir())


def test_calibrate_ends_with_the_lines_that_fly_its_output(tmp_path):
    out = tmp_path / "cal out"
    r = solo("calibrate", LOG, "--out", out)
    assert r.returncode == 0, r.stderr
    toml = (out / "calibration.toml").resolve()
    assert r.stdout.splitlines()[-4:] == [
        "to fly the solo plant with these numbers, put in a scenario file (solo-sim run it):",
        "  [plant]",
        '  preset = "solo"',
        f"  calibration = {json.dumps(str(toml))}",
    ]
    # The lines work as printed, from a scenario in another folder.
    scenario = tmp_path / "elsewhere" / "mine.toml"
    scenario.parent.mkdir()
    scenario.write_text("duration_s = 0.2\n" + "\n".join(r.stdout.splitlines()[-3:]) + "\n")
    flown = solo("run", scenario, "--out", tmp_path / "logs")
    assert flown.returncode == 0, flown.stderr
    assert "mine with atsmc on the solo plant, seed 0: ok" in flown.stdout


def test_sweep_names_its_flags(tmp_path):
    # run_sweep's own checks (which name workers, out_dir from Python), worded with the flags.
    out = tmp_path / "out"
    r = solo("sweep", REPO / "scenarios" / "sweep_payload.toml", "--workers", "0", "--out", out)
    _one_line_error(r, "--workers: expected an integer >= 1, got 0")
    assert not out.exists()
    out.mkdir()
    (out / "results.jsonl").write_text("")
    r = solo("sweep", REPO / "scenarios" / "sweep_payload.toml", "--out", out)
    _one_line_error(r, f"--out: {out} already holds a sweep (results.jsonl); pass --resume to "
                       "finish it")  # fmt: skip
