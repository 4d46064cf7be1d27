"""The closed loop: the paper's scenarios, determinism, seeds, actuation modes, divergence."""

import math
import os

import numpy as np
import pytest

from solo_sim.metrics import compute_metrics
from solo_sim.scenario import with_overrides
from solo_sim.sim import run
from solo_sim.trace import AXES, INDEX

from .conftest import REPO, scenario_from


@pytest.mark.parametrize("name", ["nominal", "disturbance", "parametric"])
def test_paper_scenarios_track_the_steps(paper_runs, name):
    out = paper_runs[name]
    assert out.result.status == "ok"
    tr = out.result.trace
    assert len(tr) == 5000
    final = {a: math.degrees(tr[a][-1]) for a in AXES}
    # Within 2 deg of the commanded steps at the end (the measured errors are in the report).
    assert final["roll"] == pytest.approx(-10.0, abs=2.0)
    assert final["pitch"] == pytest.approx(10.0, abs=2.0)
    assert final["yaw"] == pytest.approx(45.0, abs=2.0)
    # Before the first step the vehicle hovers level.
    assert np.abs(tr["roll"][:500]).max() < math.radians(0.01) or name == "disturbance"


def test_alpha_stays_within_table_2_bounds(paper_runs):
    for out in paper_runs.values():
        for a in AXES:
            alpha = out.result.trace[f"alpha_{a}"]
            assert alpha.min() >= 2.001 and alpha.max() <= 2.12


def test_thrust_balances_gravity_so_altitude_holds(paper_runs):
    for name, out in paper_runs.items():
        z = out.result.trace["z_m"]
        assert abs(z[-1] - 2.0) < 0.05, name


def test_same_seed_gives_identical_traces_and_different_seeds_differ():
    text = (
        "duration_s = 0.5\n[disturbance]\ntorque_mean_n_m = [0.1, 0, 0]\n"
        "torque_std_n_m = [0.2, 0.2, 0.2]\n"
    )
    a = run(scenario_from(text)).trace.data
    b = run(scenario_from(text)).trace.data
    c = run(with_overrides(scenario_from(text), seed=1)).trace.data
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.std(a[:, INDEX["dist_roll"]]) == pytest.approx(0.2, rel=0.15)  # carries the noise


def test_disturbance_is_applied_in_the_body_frame_from_its_start_time():
    text = (
        "duration_s = 1.0\n[reference]\nyaw_deg = [[0.0, 90.0]]\n[disturbance]\n"
        "torque_mean_n_m = [0.3, 0.0, 0.0]\nstart_s = 0.5\n"
    )
    tr = run(scenario_from(text)).trace
    t = tr["t_s"]
    assert np.all(tr["dist_roll"][t < 0.5] == 0.0) and np.all(tr["dist_roll"][t >= 0.5] == 0.3)
    # With the nose turned 90 deg, a world-frame mistake would push pitch, not roll.
    e = tr["roll"][t > 0.55]
    assert np.abs(tr["pitch"][t > 0.55]).max() < np.abs(e).max()


def test_duration_override_holds_the_last_reference(paper_scenarios):
    res = run(with_overrides(paper_scenarios["nominal"], duration_s=6.0))
    tr = res.trace
    assert len(tr) == 6000
    assert tr["yaw_ref"][-1] == pytest.approx(math.radians(45.0))


def test_rotor_mode_clamps_every_rotor_and_reports_saturation(paper_scenarios):
    scn = paper_scenarios["nominal"]
    import dataclasses

    scn = dataclasses.replace(
        scn, sim=dataclasses.replace(scn.sim, actuation="rotor"), duration_s=1.0
    )
    res = run(scn)
    rotors = np.stack([res.trace[f"rotor_thrust{i}"] for i in range(1, 5)], axis=1)
    assert rotors.min() >= 0.0 and rotors.max() <= res.vehicle.rotor_max_thrust_n
    m = compute_metrics(res.trace, res.vehicle.rotor_max_thrust_n)
    assert 0.0 < m["saturation_fraction"] <= 1.0
    # Saturated ticks are exactly those whose commands left the range.
    assert m["saturation_fraction"] == m["out_of_range_fraction"]


def test_ideal_mode_delivers_commands_unclamped(paper_runs):
    tr = paper_runs["nominal"].result.trace
    cmd = np.stack([tr[f"rotor_cmd{i}"] for i in range(1, 5)], axis=1)
    applied = np.stack([tr[f"rotor_thrust{i}"] for i in range(1, 5)], axis=1)
    np.testing.assert_array_equal(cmd, applied)
    assert cmd.min() < 0.0  # the paper's torques need negative thrust: reported, not hidden
    assert paper_runs["nominal"].metrics["saturation_fraction"] == 0.0


def test_altitude_hold_recovers_height():
    text = (
        "duration_s = 3.0\n[thrust]\naltitude_hold = true\n[disturbance]\n"
        "torque_mean_n_m = [0.5, 0.5, 0.5]\n[reference]\nroll_deg = [[0.2, 20.0]]\n"
    )
    held = run(scenario_from(text)).trace
    free = run(scenario_from(text.replace("true", "false"))).trace
    assert abs(held["z_m"][-1] - 2.0) < 0.02
    assert abs(held["z_m"][-1] - 2.0) <= abs(free["z_m"][-1] - 2.0)


def test_control_rate_below_physics_rate_holds_the_output():
    text = "duration_s = 1.0\n[sim]\ncontrol_rate_hz = 250\n[reference]\nroll_deg = [[0.1, 5.0]]\n"
    res = run(scenario_from(text))
    assert res.status == "ok" and len(res.trace) == 250
    assert res.trace["t_s"][1] == pytest.approx(0.004)
    assert abs(math.degrees(res.trace["roll"][-1]) - 5.0) < 2.0


@pytest.mark.parametrize(
    ("rate_hz", "duration_s", "blocks"),
    [(1000, 0.6, [250, 250, 100]), (100_000, 0.06, [2500, 2500, 1000])],
)
def test_a_block_is_a_quarter_second_or_at_most_2500_ticks(rate_hz, duration_s, blocks):
    """A stop waits for the block being simulated: at 100 kHz a quarter second was 25,000 ticks,
    0.6 to 0.9 s of wall time with the solo plant's log on a busy machine."""
    text = (f"duration_s = {duration_s}\n[sim]\nphysics_rate_hz = {rate_hz}\n"
            f"control_rate_hz = {rate_hz}\n")  # fmt: skip
    got = []
    res = run(scenario_from(text), on_block=lambda b: got.append((b.first_tick, len(b))))
    assert res.status == "ok"
    assert got == [(sum(blocks[:k]), n) for k, n in enumerate(blocks)]


def test_a_divergent_run_stops_and_is_reported():
    # Ten times Table 2's switching gain, held for 20 ms at a time, overturns the vehicle.
    text = (
        "duration_s = 2.0\n[sim]\ncontrol_rate_hz = 50\n[controller.gains]\n"
        "alpha_min = [20.0, 20.0, 20.0]\nalpha_max = [21.0, 21.0, 21.0]\n"
        "[reference]\nroll_deg = [[0.1, 10.0]]\n"
    )
    res = run(scenario_from(text))
    assert res.status == "diverged"
    assert res.reason.startswith(
        "roll or pitch left the paper's envelope A.4 (|angle| > 90 deg) at t"
    )
    assert abs(res.trace["roll"][-1]) > math.pi / 2
    assert len(res.trace) < 40


def test_mujoco_instability_stops_the_run_with_mujocos_words(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo's default handler would write MUJOCO_LOG.TXT here
    text = (
        "duration_s = 2.2\n[controller]\nname = 'atsm'\n[controller.gains]\n"
        "gamma = [10.0, 10.0, 10.0]\n[reference]\nyaw_deg = [[2.0, 45.0]]\n"
    )
    res = run(scenario_from(text))
    assert res.status == "diverged"
    assert res.reason.startswith("MuJoCo: Nan, Inf or huge value in ")
    assert res.trace["t_s"][-1] < 2.1  # stopped at the step, before any reset state was recorded
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


LOOP_STATS = """
import sys
from solo_sim.scenario import load_scenario, with_overrides
from solo_sim.sim import loop_for, run
from solo_sim.controllers import controller_class
scn = with_overrides(load_scenario(sys.argv[1]), duration_s=0.01)
run(scn)
stats = loop_for(controller_class(scn.controller.name, "test")).stats
print(len(stats.cache_hits), len(stats.cache_misses))
"""


def test_a_second_process_loads_the_compiled_loop_from_the_disk_cache(tmp_path):
    """Numba cannot cache a loop built from a closure; the loop is a per-controller copy of
    loop_template.py in the cache folder, which it caches like any module-level function.
    (Numba's cache itself: saved machine code, tested in test_jit.py, is turned off.)"""
    import subprocess
    import sys

    env = {**os.environ, "SOLO_SIM_CACHE_DIR": str(tmp_path), "MUJOCO_GL": "disable",
           "SOLO_SIM_NO_MACHINE_CODE": "1"}  # fmt: skip
    env.pop("NUMBA_CACHE_DIR", None)
    nominal = str(REPO / "scenarios" / "nominal.toml")
    seen = []
    for _ in range(2):
        r = subprocess.run([sys.executable, "-c", LOOP_STATS, nominal], env=env,
                           capture_output=True, text=True, timeout=600)  # fmt: skip
        assert r.returncode == 0, r.stderr
        seen.append(tuple(int(v) for v in r.stdout.split()))
    assert seen == [(0, 1), (1, 0)]  # compiled once, then loaded
    (copy,) = (tmp_path / "loops").glob("loop_*.py")
    assert "from solo_sim.controllers.atsmc import ATSMC as _CONTROLLER" in copy.read_text()


FINAL_ANGLES = """
import sys
from solo_sim.scenario import load_scenario, with_overrides
from solo_sim.sim import run
for name in sys.argv[2:]:
    r = run(with_overrides(load_scenario(sys.argv[1]), controller=name, duration_s=2.5))
    print(name, *(repr(float(r.trace[a][-1])) for a in ("roll", "pitch", "yaw")))
"""


def test_a_loop_loaded_from_the_cache_runs_its_own_controller(tmp_path):
    """Loaded after another law's loop was compiled in the same process, a cached loop once
    linked to that law's kernel (the sliding-mode kernels shared one compiled name): ATSM then
    flew with ATSMC's symbols and never left hover."""
    import subprocess
    import sys

    env = {**os.environ, "SOLO_SIM_CACHE_DIR": str(tmp_path), "MUJOCO_GL": "disable"}
    env.pop("NUMBA_CACHE_DIR", None)
    nominal = str(REPO / "scenarios" / "nominal.toml")

    def angles(*names):
        r = subprocess.run([sys.executable, "-c", FINAL_ANGLES, nominal, *names], env=env,
                           capture_output=True, text=True, timeout=600)  # fmt: skip
        assert r.returncode == 0, r.stderr
        return dict(line.split(" ", 1) for line in r.stdout.strip().splitlines())

    alone = angles("atsm")  # compiles atsm's loop and caches it
    mixed = angles("atsmc", "atsm")  # compiles atsmc's, then loads atsm's from the cache
    assert mixed["atsm"] == alone["atsm"]
    assert mixed["atsmc"] != alone["atsm"]
