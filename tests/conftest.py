import dataclasses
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
