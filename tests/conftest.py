import dataclasses
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from hypothesis import settings

from solo_sim.resources import scenarios_dir
from solo_sim.scenario import load_scenario, parse_scenario

# The first call of a numba function compiles it; hypothesis' deadline would count that.
settings.register_profile("solo", deadline=None)
settings.load_profile("solo")

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(autouse=True)
def _no_mujoco_log_txt():
    """MuJoCo's default warning handler appends to MUJOCO_LOG.TXT in the working directory;
    solo-sim reports MuJoCo's warnings itself, so no test may leave that file behind."""
    log = Path.cwd() / "MUJOCO_LOG.TXT"
    before = log.exists()
    yield
    assert before or not log.exists(), f"this test made MuJoCo write {log}"


@pytest.fixture(scope="session")
def paper_scenarios():
    return {
        n: load_scenario(scenarios_dir() / f"{n}.toml")
        for n in ("nominal", "disturbance", "parametric")
    }


@pytest.fixture(scope="session")
def paper_runs(paper_scenarios):
    from solo_sim.runner import run_scenario

    return {n: run_scenario(s, None) for n, s in paper_scenarios.items()}


def scenario_from(text: str, name: str = "t.toml", **changes):
    scn = parse_scenario(text, name)
    return dataclasses.replace(scn, **changes) if changes else scn


SOLO_SIM = os.path.join(os.path.dirname(sys.executable), "solo-sim")
# The committed known-truth ArduCopter 4.x logs of other vehicles: (folder, log, FRAME_TYPE).
SITL_VEHICLE_LOGS = [
    (REPO / "data" / "sitl-quad-plus", "quad_plus_sitl_seed23.bin", 0),
    (REPO / "data" / "sitl-quad-x-heavy", "quad_x_heavy_sitl_seed23.bin", 1),
]


@pytest.fixture(scope="session")
def sitl_twins(tmp_path_factory):
    """Each known-truth vehicle log calibrated by the rule, told its airframe (what a log cannot
    give: ``--mass``, ``--arm``, ``--inertia`` from its vehicle file), once per session:
    {folder name: (calibration, console, twin folder)}."""
    out = {}
    for folder, name, _ in SITL_VEHICLE_LOGS:
        with open(folder / "vehicle.toml", "rb") as f:
            truth = tomllib.load(f)
        inertia = ",".join(f"{x:g}" for x in truth["plant"]["inertia_kg_m2"])
        dest = tmp_path_factory.mktemp(folder.name)
        r = subprocess.run([SOLO_SIM, "calibrate", str(folder / name), "--out", str(dest),
                            "--mass", f"{truth['vehicle']['mass_kg']:g}", "--arm",
                            f"{truth['vehicle']['arm_length_m']:g}", "--inertia", inertia],
                           capture_output=True, text=True)  # fmt: skip
        assert r.returncode == 0, r.stderr
        with open(dest / "calibration.toml", "rb") as f:
            out[folder.name] = (tomllib.load(f), r.stdout, dest)
    return out
