"""``--vehicle`` on every command that flies a plant (issue 23): compare, replay-log, sweep (its
``vehicle`` key), sitl (a folder too), the Gymnasium envs and ``simulate``. Each flies the
vehicle file's own numbers, names its outputs after it, and refuses a plant beside it or a
missing file in one line."""

import csv
import os

import numpy as np
import pandas as pd
import pytest

import solo_sim
from solo_sim import envs
from solo_sim.errors import InputError, ScenarioError
from solo_sim.params import GRAVITY_M_S2, MASS_KG
from solo_sim.sim import scenario_vehicle
from solo_sim.sweep import load_sweep, run_sweep
from solo_sim.validation.flightlog import default_log_path
from solo_sim.validation.replay import log_scenario, replay, write_replay
from solo_sim.vehicle_file import load_vehicle

from .conftest import REPO
from .test_cli import solo
from .test_sitl import _fake_binary, _start

TWICE_KG = 2.0 * MASS_KG  # the Solo's Table 1 mass, doubled: a vehicle nothing else flies
NAME = "twice"
WINDOW = "100:103"  # log171, inside the development window 86-150 s (never the held-out part)


@pytest.fixture
def twin(tmp_path):
    """A folder as ``solo-sim calibrate`` writes one, holding only its ``vehicle.toml``: the
    solo plant with twice the Solo's mass."""
    folder = tmp_path / "twin"
    folder.mkdir()
    (folder / "vehicle.toml").write_text(
        f'name = "{NAME}"\n[vehicle]\nmass_kg = {TWICE_KG}\n[plant]\npreset = "solo"\n'
    )
    return folder


def _hover_n(mass_kg: float) -> float:
    return mass_kg * GRAVITY_M_S2 / 4.0  # N per rotor


def _mean_thrust_n(trace) -> float:
    """The mean of the four rotor commands' sum over a run, N."""
    return float(np.mean(sum(trace[f"rotor_cmd{i}"] for i in range(1, 5))))


# --- one line, exit 2, nothing written --------------------------------------------------------

COMMANDS = {
    "compare": ["compare", "nominal", "--duration", "0.2"],
    "replay-log": ["replay-log", str(default_log_path()), "--window", WINDOW],
    "sitl": ["sitl", "--connect-only"],
    "run": ["run", "nominal", "--duration", "0.2"],
    "reproduce": ["reproduce"],
}


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("case", ["plant", "missing", "empty folder"])
def test_a_plant_beside_the_vehicle_or_no_vehicle_file_is_one_line(command, case, twin,
                                                                   tmp_path):  # fmt: skip
    empty = tmp_path / "empty"
    empty.mkdir()
    extra, message = {
        "plant": (["--vehicle", twin, "--plant", "solo"],
                  "--vehicle: it replaces the plant; give --vehicle or --plant, not both"),
        "missing": (["--vehicle", tmp_path / "nope"],
                    f"--vehicle: {tmp_path / 'nope'}: no such vehicle file"),
        "empty folder": (["--vehicle", empty],
                         f"--vehicle: {empty / 'vehicle.toml'}: no such vehicle file"),
    }[case]  # fmt: skip
    out = tmp_path / "o"
    r = solo(*COMMANDS[command], *extra, "--out", out)
    assert (r.returncode, r.stdout) == (2, ""), r.stderr
    assert r.stderr == f"solo-sim: error: {message}\n"
    assert not out.exists()


def test_run_says_which_vehicle_flew(twin, tmp_path):
    r = solo("run", "nominal", "--controller", "pid", "--duration", "0.2", "--vehicle", twin,
             "--out", tmp_path / "o")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"nominal with pid on the vehicle {NAME} (solo plant), seed 0: ok")


# --- compare ------------------------------------------------------------------------------------


def test_compare_flies_every_scenario_on_the_vehicle_and_says_which(twin, tmp_path):
    calm = tmp_path / "calm.toml"
    calm.write_text("duration_s = 0.3\n")
    out = tmp_path / "c"
    r = solo("compare", "nominal", calm, "--controllers", "pid", "--duration", "0.3",
             "--vehicle", twin, "--out", out)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (out / "logs").iterdir()) == [
        f"calm_pid_{NAME}_seed0.mcap",
        f"nominal_pid_{NAME}_seed0.mcap",
    ]
    report = (out / "compare.md").read_text()
    assert f"Vehicle: `{NAME}` (`{twin / 'vehicle.toml'}`)" in report
    # The study is the vehicle's: no second section on the Solo's plant.
    assert "Would it fly on a Solo?" not in report and not (out / "solo").exists()
    rows = list(csv.DictReader(open(out / "metrics.csv", encoding="utf-8")))
    assert [r["status"] for r in rows] == ["ok", "ok"]
    for row in rows:  # the rotors carry twice the Solo's weight (3.68 N each): 7.36 N
        lo, hi = float(row["rotor_cmd_min_n"]), float(row["rotor_cmd_max_n"])
        assert 1.5 * _hover_n(MASS_KG) < lo <= _hover_n(TWICE_KG) <= hi, (lo, hi)


# --- replay-log ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def replays(tmp_path_factory):
    folder = tmp_path_factory.mktemp("twin")
    (folder / "vehicle.toml").write_text(
        f'name = "{NAME}"\n[vehicle]\nmass_kg = {TWICE_KG}\n[plant]\npreset = "solo"\n'
    )
    vf = load_vehicle(folder / "vehicle.toml")
    return vf, {
        who: replay(default_log_path(), WINDOW, ["pid"], "ideal", lambda _: None, plant)
        for who, plant in (("vehicle", vf), ("solo", "solo"))
    }


def test_replay_log_flies_the_vehicles_body_and_plant(replays):
    vf, rp = replays
    assert rp["vehicle"].plant == "solo" and rp["vehicle"].vehicle == vf
    assert rp["vehicle"].status == {"pid": "ok"} and rp["solo"].status == {"pid": "ok"}
    scn = log_scenario(default_log_path(), (100.0, 103.0), None, (0.0, 0.0, 0.0), vf)
    assert scenario_vehicle(scn).model.body("base_link").mass[0] == pytest.approx(TWICE_KG)
    assert scn.thrust.altitude_hold  # the solo plant's replay holds its height, as Loiter did
    # Holding its height on the same set-points, the vehicle needs twice the Solo's thrust.
    ratio = _mean_thrust_n(rp["vehicle"].sims["pid"]) / _mean_thrust_n(rp["solo"].sims["pid"])
    assert ratio == pytest.approx(2.0, rel=0.02)


def test_a_replayed_vehicle_without_a_battery_holds_its_height_on_full_voltage(tmp_path):
    f = tmp_path / "v.toml"  # as data/sitl-quad-x-heavy's: SITL's battery reads battery_v_max
    f.write_text('[vehicle]\nmass_kg = 2.5\n[plant]\npreset = "solo"\nbattery = false\n')
    scn = log_scenario(default_log_path(), (100.0, 103.0), None, (0.0, 0.0, 0.0), load_vehicle(f))
    assert scn.plant.battery is None and scn.thrust.altitude_hold


def test_replay_logs_outputs_carry_the_vehicles_name(replays, tmp_path):
    vf, rp = replays
    report = write_replay(rp["vehicle"], default_log_path(), tmp_path)
    assert report == tmp_path / f"replay_{NAME}.md"
    for name in (f"replay_rms_{NAME}.csv", f"attitude_series_{NAME}.csv",
                 f"figures/replay_attitude_{NAME}.png"):  # fmt: skip
        assert (tmp_path / name).is_file(), name
    text = report.read_text()
    assert f"window 100-103 s, vehicle `{NAME}` (`solo` plant)" in text.splitlines()[0]
    assert f"the vehicle {NAME} (solo plant) has the numbers of `{vf.path}`" in text


# --- sweep --------------------------------------------------------------------------------------


def _sweep(tmp_path, vehicle_line='vehicle = "twin"\n', grid='"vehicle.mass_kg" = [1.5, 3.0]'):
    p = tmp_path / "s.toml"
    p.write_text(f'base = "{REPO / "scenarios" / "nominal.toml"}"\n{vehicle_line}'
                 f'controllers = ["pid"]\n[grid]\n"duration_s" = [0.3]\n{grid}\n')  # fmt: skip
    return p


def test_a_sweeps_vehicle_flies_every_run_and_its_keys_vary_the_vehicle(twin, tmp_path):
    table, counts = run_sweep(_sweep(tmp_path), tmp_path / "out", workers=1, logs=True)
    assert counts == {"ok": 2}
    rows = pd.read_parquet(table).sort_values("run")
    assert list(rows["vehicle"]) == [NAME, NAME]
    assert list(rows["param.vehicle.mass_kg"]) == [1.5, 3.0]
    # Each run's hover thrust is its own mass's: the swept key edits the vehicle file's table.
    for (_, row), mass in zip(rows.iterrows(), (1.5, 3.0), strict=True):
        assert row["rotor_cmd_min_n"] <= _hover_n(mass) <= row["rotor_cmd_max_n"]
    mid = (rows["rotor_cmd_min_n"] + rows["rotor_cmd_max_n"]).to_numpy()
    assert mid[1] / mid[0] == pytest.approx(2.0, rel=0.1)
    logs = sorted(p.name for p in (tmp_path / "out" / "logs").iterdir())
    assert len(logs) == 2 and all(f"_pid_{NAME}_seed" in n for n in logs), logs


def test_a_sweeps_vehicle_is_in_its_runs_keys(twin, tmp_path):
    grid = '"seed" = [1, 2]'
    with_vehicle = load_sweep(_sweep(tmp_path, grid=grid))
    without = load_sweep(_sweep(tmp_path, vehicle_line="", grid=grid))
    assert all(r.vehicle is None for r in without.runs)
    assert [r.vehicle.name for r in with_vehicle.runs] == [NAME, NAME]
    assert {r.key for r in with_vehicle.runs}.isdisjoint(r.key for r in without.runs)
    (twin / "vehicle.toml").write_text((twin / "vehicle.toml").read_text().replace("3.0", "2.0"))
    lighter = load_sweep(_sweep(tmp_path, grid=grid))  # another vehicle: other runs
    assert {r.key for r in lighter.runs}.isdisjoint(r.key for r in with_vehicle.runs)


@pytest.mark.parametrize(
    ("vehicle_line", "grid", "message"),
    [('vehicle = "nope"\n', "", "{s}: vehicle: {t}/nope: no such vehicle file"),
     ("vehicle = 3\n", "", "{s}: vehicle: expected the path of a vehicle file or folder"),
     ('vehicle = "a\\u0000b"\n', "", "{s}: vehicle: {t}/a\\x00b: cannot read the vehicle file: "
      "embedded null byte"),
     ('vehicle = "twin"\n', '"vehicle.mass_kg" = [-1.0]',
      "{s} (run 0): {t}/twin/vehicle.toml: vehicle.mass_kg: must be"),
     ('vehicle = "twin"\n', '"plant.wings" = [4]',
      "{s} (run 0): {t}/twin/vehicle.toml: plant.wings: unknown key")],
)  # fmt: skip
def test_a_bad_sweep_vehicle_names_the_sweep_file_and_key(twin, tmp_path, vehicle_line, grid,
                                                           message):  # fmt: skip
    s = _sweep(tmp_path, vehicle_line, grid)
    with pytest.raises(ScenarioError) as e:
        load_sweep(s)
    assert str(e.value).startswith(message.format(s=s, t=tmp_path)), str(e.value)


def test_the_sweep_command_refuses_a_missing_vehicle_in_one_line(tmp_path):
    s = _sweep(tmp_path)
    r = solo("sweep", s, "--out", tmp_path / "o")
    assert r.returncode == 2
    assert r.stderr == f"solo-sim: error: {s}: vehicle: {tmp_path}/twin: no such vehicle file\n"
    assert not (tmp_path / "o").exists()


# --- the Gymnasium envs ---------------------------------------------------------------------------


def test_the_env_flies_the_vehicles_body(twin):
    env = envs.SoloAttitudeEnv(vehicle=twin, action_mode="rotors", episode_s=0.2)
    task = env.task
    assert task.base.vehicle_name == NAME and task.base.plant.preset == "solo"
    assert task.vehicle.model.body("base_link").mass[0] == pytest.approx(TWICE_KG)
    # The action before the first step: each rotor at the vehicle's own hover thrust.
    np.testing.assert_allclose(task.neutral * task.rotor_max_thrust_n, _hover_n(TWICE_KG))
    vec = envs.make_vec(2, vehicle=str(twin), action_mode="rotors", episode_s=0.2)
    assert vec.task.vehicle.model.body("base_link").mass[0] == pytest.approx(TWICE_KG)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"plant": "solo"}, "SoloAttitude: vehicle: it replaces the plant; give vehicle or plant, "
      "not both"),
     ({"vehicle": 3}, "SoloAttitude: vehicle: expected a path (str or pathlib.Path), got 3"),
     ({"vehicle": "/nonexistent"}, "SoloAttitude: vehicle: /nonexistent: no such vehicle file")],
)  # fmt: skip
def test_a_bad_env_vehicle_is_one_line_naming_the_keyword(twin, kwargs, message):
    with pytest.raises(InputError) as e:
        envs.SoloAttitudeEnv(**({"vehicle": twin} | kwargs))
    assert str(e.value) == message


# --- simulate -----------------------------------------------------------------------------------


def test_simulate_flies_the_vehicle_and_names_its_outputs(twin, tmp_path):
    out = tmp_path / "o"
    r = solo_sim.simulate("nominal", "pid", duration_s=0.3, vehicle=twin, out_dir=out)
    assert r.status == "ok" and r.scenario.vehicle_name == NAME
    assert sorted(os.listdir(out)) == [f"metrics_{NAME}.json",
                                            f"nominal_pid_{NAME}_seed0.mcap"]  # fmt: skip
    assert _mean_thrust_n(r.output.result.trace) == pytest.approx(TWICE_KG * GRAVITY_M_S2,
                                                                  rel=0.05)  # fmt: skip


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"plant": "solo"}, "vehicle: it replaces the plant; give vehicle or plant, not both"),
     ({"vehicle": 3.5}, "vehicle: expected a path (str or pathlib.Path), got 3.5")],
)  # fmt: skip
def test_simulate_names_a_bad_vehicle_as_python_spells_it(twin, kwargs, message, tmp_path):
    with pytest.raises(InputError) as e:
        solo_sim.simulate("nominal", duration_s=0.1, out_dir=tmp_path / "o",
                          **({"vehicle": twin} | kwargs))  # fmt: skip
    assert str(e.value) == message
    assert not (tmp_path / "o").exists()


# --- sitl -----------------------------------------------------------------------------------------


def test_sitl_takes_a_calibrate_folder_and_names_its_log_after_the_vehicle(tmp_path):
    plus = REPO / "data" / "sitl-quad-plus"
    out_dir = tmp_path / "out"
    env = {**os.environ, "FAKE_FRAMES": "100000"}
    proc, _ = _start(out_dir, "--vehicle", str(plus), "--arducopter", str(_fake_binary(tmp_path)),
                     "--duration", "0.2", env=env)  # fmt: skip
    _, err = proc.communicate(timeout=90)
    assert proc.returncode == 0, err
    assert f"{plus / 'quad_plus.parm'}," in (out_dir / "arducopter.log").read_text()
    assert [p.name for p in out_dir.glob("*.mcap")] == ["sitl_quad-plus_flight1.mcap"]


def test_a_vehicle_keeps_the_scenarios_payload_and_inertia_change(twin):
    """The parametric scenario (the paper's study C: a 0.8 kg payload and a ΔI) on a vehicle: its
    body is the file's (twice the Solo's mass) and the payload and ΔI are the scenario's, so the
    compiled model weighs the file's mass plus the payload."""
    from solo_sim.resources import resolve_file
    from solo_sim.scenario import load_scenario
    from solo_sim.vehicle_file import with_vehicle

    base = load_scenario(resolve_file("parametric"))
    scn = with_vehicle(base, load_vehicle(twin / "vehicle.toml"))
    assert scn.vehicle.mass_kg == TWICE_KG
    assert scn.vehicle.payload_mass_kg == base.vehicle.payload_mass_kg == 0.8
    assert scn.vehicle.inertia_delta_kg_m2 == base.vehicle.inertia_delta_kg_m2
    v = scenario_vehicle(scn)
    assert v.mass_kg == pytest.approx(TWICE_KG + 0.8, rel=1e-9)


def test_reproduce_flies_the_papers_scenarios_on_the_vehicle(twin, tmp_path):
    """``reproduce --vehicle``: the three scenarios on the vehicle (logs named after it; the
    report's set-up says so and its study C has the payload), the solo plant's section after."""
    from solo_sim.paper.reproduce import reproduce

    report, _ = reproduce(tmp_path / "r", progress=lambda _: None,
                          plant=load_vehicle(twin / "vehicle.toml"))  # fmt: skip
    text = report.read_text()
    assert f"Set-up: the vehicle `{NAME}`" in text
    assert (tmp_path / "r" / "parametric" / f"parametric_atsmc_{NAME}_seed0.mcap").exists()
    assert "overshoot change: roll +0.00 pp, pitch +0.00 pp, yaw +0.00 pp" not in text
