"""Sweeps: process pool and Dask give the same table; resume; failures are rows, not crashes."""

import json
import os
import time

import pandas as pd
import pytest

from solo_sim import runner
from solo_sim.errors import InputError, ScenarioError
from solo_sim.sweep import JOURNAL, TABLE, load_sweep, run_sweep

from .conftest import REPO

SWEEP = f"""
base = "{REPO / "scenarios" / "nominal.toml"}"
seed = 3
controllers = ["atsmc", "smc"]
[grid]
"duration_s" = [0.5]
"vehicle.payload_mass_kg" = [0.0, 0.8]
[random]
samples = 2
"disturbance.start_s" = {{ uniform = [0.0, 0.1] }}
"seed" = {{ integers = [0, 100] }}
"""


def _write(tmp_path, text=SWEEP, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _table(path):
    return pd.read_parquet(path).drop(columns=["wall_s"]).sort_values("run").reset_index(drop=True)


def test_expansion_is_grid_times_samples_times_controllers(tmp_path):
    sw = load_sweep(
        _write(
            tmp_path,
            SWEEP.replace('"disturbance.torque_mean_n_m" = { uniform = [0.0, 0.0] }\n', ""),
        )
    )
    assert len(sw.runs) == 2 * 2 * 2
    assert [r.params["controller.name"] for r in sw.runs[:2]] == ["atsmc", "smc"]
    assert len({r.key for r in sw.runs}) == 8


def test_bad_sweep_values_name_the_file_and_key(tmp_path):
    bad = SWEEP.replace("[0.0, 0.8]", "[0.0, -0.8]")
    with pytest.raises(
        ScenarioError, match=r"s.toml \(run \d+\): vehicle.payload_mass_kg: must be"
    ):
        load_sweep(_write(tmp_path, bad))
    with pytest.raises(ScenarioError, match=r"s.toml: colour: unknown key"):
        load_sweep(_write(tmp_path, 'colour = "red"\n' + SWEEP))
    with pytest.raises(ScenarioError, match=r"random.seed: unknown distribution 'normal'"):
        load_sweep(_write(tmp_path, SWEEP.replace("integers = [0, 100]", "normal = [0, 1]")))


def test_process_pool_and_dask_give_the_same_table(tmp_path):
    from distributed import LocalCluster

    path = _write(tmp_path)
    table1, counts = run_sweep(path, tmp_path / "pool", workers=2)
    assert counts == {"ok": 8}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:  # fmt: skip
        table2, _ = run_sweep(path, tmp_path / "dask", scheduler=cluster.scheduler_address)
    a, b = _table(table1), _table(table2)
    pd.testing.assert_frame_equal(a, b)
    assert list(a["status"]) == ["ok"] * 8
    assert a["roll.iae_rad_s"].notna().all()
    one, _ = run_sweep(path, tmp_path / "one", workers=1)
    pd.testing.assert_frame_equal(a, _table(one))


def test_resume_completes_an_interrupted_sweep_without_duplicates(tmp_path):
    path = _write(tmp_path)
    out = tmp_path / "out"
    run_sweep(path, out, workers=2)
    lines = (out / JOURNAL).read_text().splitlines()
    # As a kill would leave it: three rows, and a fourth cut off mid-line.
    (out / JOURNAL).write_text("\n".join(lines[:3]) + "\n" + lines[3][:25])
    (out / TABLE).unlink()
    with pytest.raises(InputError, match="already holds a sweep"):
        run_sweep(path, out, workers=2)
    table, counts = run_sweep(path, out, workers=2, resume=True)
    df = pd.read_parquet(table)
    assert len(df) == 8 and df["key"].is_unique and counts == {"ok": 8}
    rows = [json.loads(x) for x in (out / JOURNAL).read_text().splitlines() if x.endswith("}")]
    assert sorted(r["run"] for r in rows) == list(range(8))


def test_failing_hanging_and_dying_runs_are_recorded_and_the_sweep_finishes(tmp_path, monkeypatch):
    real = runner.run_scenario

    def flaky(scn, *args, **kwargs):
        if scn.seed == 13:
            raise RuntimeError("boom")
        if scn.seed == 14:
            time.sleep(3600)  # stuck outside the simulation: only the supervisor can stop it
        if scn.seed == 15:
            os._exit(3)  # the worker process dies
        return real(scn, *args, **kwargs)

    monkeypatch.setattr(runner, "run_scenario", flaky)  # forked workers inherit the patch
    text = (
        f'base = "{REPO / "scenarios" / "nominal.toml"}"\ntimeout_s = 2.0\n'
        '[grid]\n"duration_s" = [0.3]\n"seed" = [12, 13, 14, 15, 16]\n'
    )
    start = time.monotonic()
    table, counts = run_sweep(_write(tmp_path, text), tmp_path / "out", workers=2)
    assert time.monotonic() - start < 60
    df = pd.read_parquet(table).set_index("param.seed")
    assert df.loc[12, "status"] == "ok" and df.loc[16, "status"] == "ok"
    assert df.loc[13, "status"] == "failed" and df.loc[13, "reason"] == "RuntimeError: boom"
    assert df.loc[14, "status"] == "timeout"
    assert df.loc[15, "status"] == "crashed" and "exit code 3" in df.loc[15, "reason"]
    assert counts == {"ok": 2, "failed": 1, "timeout": 1, "crashed": 1}


def test_a_long_run_past_its_timeout_stops_itself(tmp_path):
    text = (
        f'base = "{REPO / "scenarios" / "nominal.toml"}"\ntimeout_s = 1.0\n'
        '[grid]\n"duration_s" = [900.0, 0.2]\n'
    )
    table, _ = run_sweep(_write(tmp_path, text), tmp_path / "out", workers=1)
    df = pd.read_parquet(table).set_index("param.duration_s")
    assert df.loc[900.0, "status"] == "timeout" and df.loc[900.0, "wall_s"] < 10
    assert df.loc[0.2, "status"] == "ok"
