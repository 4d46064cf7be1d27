"""Every example runs, on short horizons, as a user would start it (from another folder)."""

import os
import subprocess
import sys

import pytest

from .conftest import REPO

EXAMPLES = REPO / "examples"
# Arguments that keep each example short; an example missing here fails the test below.
SHORT_ARGS = {
    "pd_controller.py": None,  # a controller module, run through the CLI below
    "compiled_pd.py": None,
    "sitl_guided.py": None,  # needs a real arducopter: tests/test_sitl.py runs it with one
    "sitl_known_truth.py": None,  # needs a real arducopter; data/sitl-solo/ is its output
    "run_from_python.py": ["--duration", "1"],
    "monte_carlo.py": ["--vehicles", "4", "--duration", "0.5", "--out", "{tmp}/mc.png"],
    "read_log.py": ["{tmp}/log/nominal_atsmc_seed0.mcap"],
    "gym_random_policy.py": ["--seed", "1"],
    "train_ppo.py": ["--timesteps", "256", "--episode-s", "0.5", "--save", "{tmp}/ppo"],
}


def test_every_example_is_listed():
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted(
        n for n in SHORT_ARGS if (EXAMPLES / n).exists()
    )


@pytest.mark.parametrize("name", [n for n, a in SHORT_ARGS.items() if a is not None])
def test_example_runs(name, tmp_path):
    if not (EXAMPLES / name).exists():
        pytest.skip(f"{name} is not in this checkout")
    if name == "read_log.py":
        exe = os.path.join(os.path.dirname(sys.executable), "solo-sim")
        nominal = str(REPO / "scenarios" / "nominal.toml")
        subprocess.run([exe, "run", nominal, "--duration", "0.2", "--out", str(tmp_path / "log")],
                       check=True, capture_output=True)  # fmt: skip
    args = [a.format(tmp=tmp_path) for a in SHORT_ARGS[name]]
    r = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True,
                       text=True, cwd=tmp_path, timeout=600)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip(), "an example says what it did"


@pytest.mark.parametrize("spec", ["pd_controller.py:PD", "compiled_pd.py:CompiledPD"])
def test_example_controllers_fly_from_the_command_line(spec, tmp_path):
    exe = os.path.join(os.path.dirname(sys.executable), "solo-sim")
    r = subprocess.run([exe, "run", str(REPO / "scenarios" / "nominal.toml"), "--controller",
                        str(EXAMPLES / spec), "--duration", "2", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=300)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "nominal with " + spec in r.stdout
