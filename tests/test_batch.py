"""Batch mode: many vehicles stepped together give what single runs give."""

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest

from solo_sim.batch import run_batch
from solo_sim.sim import run

from .conftest import scenario_from


def test_batch_matches_single_runs(paper_scenarios):
    scn = paper_scenarios["disturbance"]
    scn = dataclasses.replace(scn, duration_s=1.0,
                              disturbance=dataclasses.replace(scn.disturbance,
                                                              std_n_m=(0.2, 0.2, 0.2)))  # fmt: skip
    seeds = [5, 9, 5]
    batch = run_batch(scn, seeds)
    assert batch.status == ["ok"] * 3
    for seed, trace in zip(seeds, batch.traces, strict=True):
        single = run(dataclasses.replace(scn, seed=seed)).trace
        np.testing.assert_allclose(trace.data, single.data, rtol=0, atol=1e-9)
    # Different seeds, different disturbances and responses; the same seed, the same response.
    assert not np.allclose(batch.traces[0]["roll"], batch.traces[1]["roll"])
    np.testing.assert_array_equal(batch.traces[0].data, batch.traces[2].data)


def test_batch_marks_each_diverged_vehicle(paper_scenarios):
    from solo_sim.controllers.atsmc import ATSMCGains
    from solo_sim.scenario import ControllerConfig, SimConfig

    unstable = ControllerConfig("atsmc", ATSMCGains(alpha_min=(20.0,) * 3, alpha_max=(21.0,) * 3))
    scn = dataclasses.replace(paper_scenarios["nominal"], duration_s=2.0, controller=unstable,
                              sim=SimConfig(1000, 50, "ideal"))  # fmt: skip
    batch = run_batch(scn, [0, 1])
    assert batch.status == ["diverged", "diverged"]
    assert all(len(t) < 100 for t in batch.traces)


def test_batch_on_threads_gives_the_same_bytes_as_one_thread(paper_scenarios):
    from solo_sim.scenario import with_overrides

    scn = with_overrides(dataclasses.replace(paper_scenarios["nominal"], duration_s=0.3),
                         plant="solo")  # fmt: skip
    one = run_batch(scn, [1, 2, 3], threads=1)
    two = run_batch(scn, [1, 2, 3], threads=2)
    for a, b in zip(one.traces, two.traces, strict=True):
        np.testing.assert_array_equal(a.data, b.data)
    assert not np.array_equal(one.traces[0]["gyro_x"], one.traces[1]["gyro_x"])


def test_a_diverging_batch_reports_mujocos_warning_itself(tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)  # MuJoCo's default handler would write MUJOCO_LOG.TXT here
    scn = scenario_from(
        "duration_s = 2.2\n[controller]\nname = 'atsm'\n[controller.gains]\n"
        "gamma = [10.0, 10.0, 10.0]\n[reference]\nyaw_deg = [[2.0, 45.0]]\n"
    )
    res = run_batch(scn, [0, 1, 2], threads=2)
    assert res.status == ["diverged"] * 3
    assert all(t["t_s"][-1] < 2.1 for t in res.traces)  # each stopped at its warning
    assert list(tmp_path.iterdir()) == []
    out, err = capfd.readouterr()
    assert "WARNING" not in out + err


def test_batch_runs_on_every_usable_core_unless_told(paper_scenarios):
    scn = dataclasses.replace(paper_scenarios["nominal"], duration_s=0.05)
    cores = len(os.sched_getaffinity(0))
    assert run_batch(scn, list(range(8))).threads == min(cores, 8)
    assert run_batch(scn, [0]).threads == 1  # no more threads than seeds
    assert run_batch(scn, list(range(8)), threads=1).threads == 1


PINNED = """
import dataclasses, os
os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
import solo_sim
scn = dataclasses.replace(solo_sim.load("nominal"), duration_s=0.05)
print(solo_sim.run_batch(scn, list(range(4))).threads, os.cpu_count())
"""


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs a process with 2 cores")
def test_batch_default_is_the_process_affinity_not_the_machines_core_count():
    # A real process pinned to one core (as taskset or a container's cpuset pins it).
    r = subprocess.run([sys.executable, "-c", PINNED], capture_output=True, text=True,
                       timeout=300)  # fmt: skip
    assert r.returncode == 0, r.stderr
    threads, machine = map(int, r.stdout.split())
    assert threads == 1 and machine >= 2
