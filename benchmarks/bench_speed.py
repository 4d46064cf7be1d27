"""Speed of the closed loop, logging, sweeps and the batch mode, against bare MuJoCo.

    python benchmarks/bench_speed.py [--quick]

Prints each figure against its target and writes benchmarks/results_speed.md. ``--quick`` (the CI
smoke check) runs every measurement once on small sizes and asserts nothing about the times.
"""

import argparse
import dataclasses
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import mujoco

from solo_sim.batch import run_batch
from solo_sim.runner import run_scenario
from solo_sim.scenario import load_scenario, with_overrides
from solo_sim.sim import run, warm_up
from solo_sim.sweep import run_sweep
from solo_sim.vehicle import VehicleConfig, build_vehicle

ROOT = Path(__file__).resolve().parent.parent
NOMINAL = ROOT / "scenarios" / "nominal.toml"


NOTES = """## Reading these figures

- This virtual machine's speed drifts by up to 2x within minutes (other tenants share its cores:
  compare the bare mj_step lines between runs), and rows whose measurements are seconds apart
  move with it; a row that times its two sides in turn says so. Its own 2-core scaling (bare
  mj_step in two processes against one) measured 1.48x to 1.99x in full runs, and 0.76x to
  1.96x in single rounds, on 2026-12-17: every 2-core row is bounded by it, and swings with it.
  Four full runs that day within 40 minutes, with the machine code, gave: closed loop 1.50x to
  1.69x bare; the 2-thread batch 1.33x, 1.93x, 1.68x and 1.65x the single loop (the machine's
  own scaling 1.87x, 1.48x and 1.99x in the last three); process-pool sweep 1.59x to 1.72x
  (1.51x to 1.78x for sweeps of 96 runs, so not a fixed cost of the pool); Dask 1.38x to 2.02x.
  Logged / unlogged was then 2.05x to 2.31x, the log written between blocks on the simulating
  thread. Since the log is written on its own thread (2026-12-17, later), `bench_logging.py`
  (15 interleaved pairs) gave 1.28x, 1.38x and 1.28x wall in three runs, and 1.98x, 2.14x and
  2.04x CPU time (both threads counted); with the compiled merge of a block's streams, 1.25x
  and 1.21x wall, 2.00x and 1.91x CPU. Logging no longer lengthens a run by much where a core
  is free, and still costs about as much CPU as the run itself where none is (a sweep with a
  worker per core).

- The batch mode runs each vehicle's whole run in one call of the compiled loop, which releases
  the GIL, one `MjData` per thread: it scales with physical cores until memory bandwidth binds
  (each vehicle's state is a few kB, so about linearly to 16 cores; not measured here, where there
  are 2). Its bound is MuJoCo's own `mj_step`: `bare mj_step` above times the number of cores.
  On this machine that is below 500k vehicle-steps/s (262k/s on one core at best, times at most
  1.87x), so that target cannot be met here by any MuJoCo CPU batch; a 16-core machine would
  give about 16 times the one-thread row, less what shared memory bandwidth takes.
- Start-up: the first run after installing (or after solo-sim's source changes) compiles the
  loop for each controller with numba and saves each entry point (the loop, the log encoders,
  the wind filter) as machine code (`~/.cache/solo-sim/machine`, or `$SOLO_SIM_CACHE_DIR`); later
  runs load that with llvmlite alone and never import numba, and sweep and Dask workers load it
  once per worker process. Before, a second run loaded numba's own cache, which needs numba:
  importing it cost 0.5 to 0.8 s and initialising its CPU target 0.28 s (the row timed on
  numba's cache alone shows that path). Measured in fresh processes with the machine code,
  interpreter bytecode kept as on a user's machine: Python starts in 0.02 s, NumPy imports in
  0.13-0.20 s, MuJoCo 0.19-0.26 s, llvmlite 0.04-0.05 s, solo-sim's modules with protobuf, mcap
  and zstd 0.14-0.22 s; the run, its log and metrics take 0.12-0.18 s, of which loading the
  machine code is 0.02-0.03 s. What is left is mostly importing NumPy and MuJoCo.
- A GPU path (MJX or MuJoCo Warp, many vehicles batched on one accelerator) would plug in where
  `run_batch` runs the compiled loop per vehicle: it would take the same `Scenario` and seeds and
  return the same `BatchResult` of Traces. It needs the controllers' kernels and the plant stages
  written for JAX or Warp (the numba kernels run on the CPU only), the model moved to the device
  (`mjx.put_model`), per-vehicle random streams from the seeds, and the rows copied back per
  block; the Trace, metrics and logs would not change.
"""


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def _hovering() -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The paper's vehicle at 1 kHz, at its hover keyframe: what bare mj_step is timed on."""
    model = build_vehicle(VehicleConfig(), "ideal", 1e-3).model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    return model, data


def bare_step_us(steps: int, repeat: int) -> tuple[float, float]:
    model, data = _hovering()
    c_loop = best(lambda: mujoco.mj_step(model, data, nstep=steps), repeat) / steps * 1e6

    def py_loop():
        for _ in range(steps):
            mujoco.mj_step(model, data)

    return c_loop, best(py_loop, repeat) / steps * 1e6


def _bare_steps(steps: int, start, out) -> None:
    model, data = _hovering()
    mujoco.mj_step(model, data, nstep=100)
    start.wait()
    t = time.perf_counter()
    mujoco.mj_step(model, data, nstep=steps)
    out.put(time.perf_counter() - t)


def bare_core_scaling(steps: int, repeat: int) -> float:
    """This machine's own 2-core scaling: bare mj_step in two processes at once against one,
    throughput over throughput, median of ``repeat`` rounds (each round times both). No batch
    or pool of MuJoCo work can scale better than this here."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    ratios = []
    for _ in range(repeat):
        rates = []
        for n in (1, 2):
            start, out = ctx.Event(), ctx.Queue()
            procs = [ctx.Process(target=_bare_steps, args=(steps, start, out)) for _ in range(n)]
            for p in procs:
                p.start()
            time.sleep(0.5)  # both built and waiting
            start.set()
            elapsed = max(out.get() for _ in procs)
            for p in procs:
                p.join()
            rates.append(n * steps / elapsed)
        ratios.append(rates[1] / rates[0])
    return statistics.median(ratios)


def against_bare(fn, steps: int, repeat: int) -> tuple[float, float]:
    """(µs per physics step of ``fn``, its ratio to bare mj_step): bare and ``fn`` timed in turn,
    ``repeat`` times, and the median of the per-round ratios. This machine's speed drifts by
    tens of percent over seconds; a ratio of neighbours is stable where separate bests are not."""
    model, data = _hovering()
    ratios, times = [], []
    for _ in range(repeat):
        t = time.perf_counter()
        mujoco.mj_step(model, data, nstep=steps)
        bare = time.perf_counter() - t
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
        ratios.append(times[-1] / bare)
    return statistics.median(times) / steps * 1e6, statistics.median(ratios)


def interleaved_ratio(single, single_steps: int, batch, batch_steps: int, repeat: int) -> float:
    """Median over rounds of (batch steps/s) / (single steps/s), each round timing both."""
    ratios = []
    for _ in range(repeat):
        t = time.perf_counter()
        single()
        s = single_steps / (time.perf_counter() - t)
        t = time.perf_counter()
        batch()
        ratios.append(batch_steps / (time.perf_counter() - t) / s)
    return statistics.median(ratios)


def sweep_rate(workers: int | None, scheduler: str | None, runs: int, tmp: Path) -> float:
    sweep = tmp / f"s{workers}{bool(scheduler)}.toml"
    sweep.write_text(f'base = "{NOMINAL}"\n[grid]\n"seed" = {list(range(runs))}\n')
    out = tmp / f"out{workers}{bool(scheduler)}"
    t = time.perf_counter()
    run_sweep(sweep, out, workers=workers, scheduler=scheduler)
    return runs / (time.perf_counter() - t)


def dask_rate(n_workers: int, runs: int, tmp: Path) -> float:
    from distributed import LocalCluster

    with LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                      host="127.0.0.1", dashboard_address=None) as cluster:  # fmt: skip
        warm = tmp / f"warm{n_workers}"  # the workers compile the loop on their first run
        warm.mkdir()
        sweep_rate(None, cluster.scheduler_address, 2 * n_workers, warm)
        return sweep_rate(None, cluster.scheduler_address, runs, tmp)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="smoke check: small sizes, no targets")
    quick = ap.parse_args().quick
    repeat, runs, vehicles = (1, 4, 8) if quick else (9, 24, 128)
    scn = load_scenario(NOMINAL)
    steps = scn.n_ticks * scn.sim.decimation
    warm_up(["atsmc"])
    c_us, py_us = bare_step_us(steps, repeat)
    core_x = bare_core_scaling(steps * (1 if quick else 4), repeat)
    loop_us, loop_x = against_bare(lambda: run(scn), steps, repeat)
    # The same run unlogged: run_scenario without a folder (the run and its metrics).
    _, unlogged_x = against_bare(lambda: run_scenario(scn, None), steps, repeat)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        logged_us, logged_x = against_bare(lambda: run_scenario(scn, tmp / "log"), steps, repeat)
        (tmp / "sweeps").mkdir()
        (tmp / "warm").mkdir()
        sweep_rate(2, None, 2, tmp / "warm")  # first-sweep imports (pyarrow) are not throughput
        r1 = sweep_rate(1, None, runs, tmp / "sweeps")
        r2 = sweep_rate(2, None, runs, tmp / "sweeps")
        for n in (1, 2):
            (tmp / f"dask{n}").mkdir()
        d1 = dask_rate(1, runs, tmp / "dask1")
        d2 = dask_rate(2, runs, tmp / "dask2")
    cli = [str(Path(sys.executable).parent / "solo-sim"), "--help"]
    help_s = best(lambda: subprocess.run(cli, capture_output=True, check=True), repeat)
    with tempfile.TemporaryDirectory() as d:
        one_s = [str(Path(sys.executable).parent / "solo-sim"), "run", str(NOMINAL), "--duration",
                 "1", "--out", d]  # fmt: skip
        # As on a user's machine, Python keeps its bytecode (.pyc) between runs.
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        numba_env = {**env, "SOLO_SIM_NO_MACHINE_CODE": "1"}
        subprocess.run(one_s, capture_output=True, check=True, env=env)  # fills the caches
        times: dict[str, list[float]] = {"machine": [], "numba": []}
        for _ in range(max(repeat, 3)):  # in turn: the machine's speed drifts
            for kind, e in (("machine", env), ("numba", numba_env)):
                t0 = time.perf_counter()
                subprocess.run(one_s, capture_output=True, check=True, env=e)
                times[kind].append(time.perf_counter() - t0)
        start_s, start_numba_s = min(times["machine"]), min(times["numba"])
        start_median = sorted(times["machine"])[len(times["machine"]) // 2]
    batch_scn = dataclasses.replace(scn, duration_s=1.0)
    run_batch(dataclasses.replace(batch_scn, duration_s=0.01), [0])
    batch_s = best(lambda: run_batch(batch_scn, list(range(vehicles)), threads=1),
                   max(1, repeat // 2))  # fmt: skip
    batch_rate = vehicles * batch_scn.n_ticks * batch_scn.sim.decimation / batch_s
    batch2_s = best(lambda: run_batch(batch_scn, list(range(vehicles)), threads=2),
                    max(1, repeat // 2))  # fmt: skip
    batch2_rate = vehicles * batch_scn.n_ticks * batch_scn.sim.decimation / batch2_s
    # The ratio from neighbours (this machine's speed drifts by tens of percent between the
    # measurements above): the single loop and the 2-thread batch timed in turn.
    batch2_x = interleaved_ratio(lambda: run(scn), steps,
                                 lambda: run_batch(batch_scn, list(range(vehicles)), threads=2),
                                 vehicles * batch_scn.n_ticks * batch_scn.sim.decimation,
                                 max(1, repeat // 2))  # fmt: skip
    bare_rate = 1e6 / c_us

    # The solo plant with every element on (X frame, firmware mixer, lag, battery, IMU,
    # estimator, wind and turbulence, drag, flapping), same scenario and physics rate.
    solo = with_overrides(scn, plant="solo")
    run(dataclasses.replace(solo, duration_s=0.01))
    solo_us, solo_x = against_bare(lambda: run(solo), steps, repeat)
    with tempfile.TemporaryDirectory() as d:
        solo_logged_us, solo_logged_x = against_bare(
            lambda: run_scenario(solo, Path(d)), steps, repeat
        )
    solo_batch = dataclasses.replace(solo, duration_s=1.0)
    seeds = list(range(vehicles))
    solo_batch_s = best(lambda: run_batch(solo_batch, seeds, threads=1), max(1, repeat // 2))
    solo_batch2_s = best(lambda: run_batch(solo_batch, seeds, threads=2), max(1, repeat // 2))
    solo_rate = vehicles * solo_batch.n_ticks * solo_batch.sim.decimation / solo_batch_s
    solo_rate2 = vehicles * solo_batch.n_ticks * solo_batch.sim.decimation / solo_batch2_s

    rows = [
        ("bare mj_step (C loop, nstep)", f"{c_us:.2f} µs/step", "reference", ""),
        ("bare mj_step (Python loop)", f"{py_us:.2f} µs/step", "reference", ""),
        ("bare mj_step in 2 processes at once against 1 (this machine's 2-core scaling)",
         f"{core_x:.2f}x", "reference: the bound of every 2-core row", ""),
        ("closed loop, ATSMC (run)", f"{loop_us:.2f} µs/step = {loop_x:.2f}x bare",
         "<= 1.5x", "met" if loop_x <= 1.5 else "missed"),
        ("logged 5 s nominal (MCAP, /scene)", f"{logged_us * steps * 1e-3:.0f} ms = "
         f"{logged_x:.1f}x its bare physics", "<= 10x", "met" if logged_x <= 10 else "missed"),
        ("sweep, process pool", f"1 worker {r1:.2f} runs/s, 2 workers {r2:.2f} runs/s = "
         f"{r2 / r1:.2f}x", ">= 1.8x", "met" if r2 / r1 >= 1.8 else "missed"),
        ("sweep, Dask LocalCluster", f"1 worker {d1:.2f} runs/s, 2 workers {d2:.2f} runs/s = "
         f"{d2 / d1:.2f}x", ">= 1.5x", "met" if d2 / d1 >= 1.5 else "missed"),
        ("logged / unlogged, same run (paper plant; each against bare mj_step in turn)",
         f"{logged_x / unlogged_x:.2f}x (breakdown: results_logging.md)", "<= 2x",
         "met" if logged_x / unlogged_x <= 2 else "missed"),
        ("`solo-sim --help`", f"{help_s * 1e3:.0f} ms", "< 500 ms",
         "met" if help_s < 0.5 else "missed"),
        ("`solo-sim run nominal --duration 1`, a second run (saved machine code, no numba)",
         f"{start_s:.2f} s wall (median {start_median:.2f} s)", "<= 1.0 s",
         "met" if start_s <= 1.0 else "missed"),
        ("the same on numba's disk cache alone (`SOLO_SIM_NO_MACHINE_CODE=1`), timed in turn",
         f"{start_numba_s:.2f} s wall", "reference", ""),
        (f"batch mode, {vehicles} vehicles", f"{batch_rate / 1e3:.0f}k vehicle-steps/s = "
         f"{batch_rate / bare_rate:.2f} of bare mj_step's {bare_rate / 1e3:.0f}k/s",
         ">= 0.5 per core", "met" if batch_rate / bare_rate >= 0.5 else "missed"),
        (f"batch mode, {vehicles} vehicles, 2 threads", f"{batch2_rate / 1e3:.0f}k "
         f"vehicle-steps/s; {batch2_x:.2f}x the single closed loop timed in turn",
         ">= 1.8x and >= 500k",
         "met" if batch2_x >= 1.8 and batch2_rate >= 5e5 else "missed"),
        ("solo plant: closed loop, ATSMC", f"{solo_us:.2f} µs/step = {solo_x:.2f}x bare",
         "<= 2x", "met" if solo_x <= 2 else "missed"),
        ("solo plant: logged 5 s nominal", f"{solo_logged_us * steps * 1e-3:.0f} ms = "
         f"{solo_logged_x:.1f}x its bare physics", "<= 12x",
         "met" if solo_logged_x <= 12 else "missed"),
        (f"solo plant: batch, {vehicles} vehicles, 1 thread", f"{solo_rate / 1e3:.0f}k "
         f"vehicle-steps/s = {solo_rate / bare_rate:.2f} of bare", ">= 0.5",
         "met" if solo_rate / bare_rate >= 0.5 else "missed"),
        (f"solo plant: batch, {vehicles} vehicles, 2 threads", f"{solo_rate2 / 1e3:.0f}k "
         f"vehicle-steps/s = {solo_rate2 / bare_rate:.2f} of bare, {solo_rate2 / solo_rate:.2f}x "
         "1 thread", ">= 0.5", "met" if solo_rate2 / bare_rate >= 0.5 else "missed"),
    ]  # fmt: skip
    lines = [
        "# Speed benchmarks",
        "",
        f"`python benchmarks/bench_speed.py{' --quick' if quick else ''}` on {platform.machine()},"
        f" {os.cpu_count()} cores, Python {platform.python_version()}, MuJoCo "
        f"{mujoco.__version__}; best of {repeat} (ratios to bare: median of {repeat} interleaved "
        f"pairs); the 5 s nominal scenario at 1 kHz "
        f"({steps} steps); sweeps of {runs} such runs.",
        "",
        "| measurement | result | target | |",
        "|---|---|---|---|",
        *(f"| {a} | {b} | {c} | {e} |" for a, b, c, e in rows),
        "",
        NOTES,
    ]
    text = "\n".join(lines)
    print(text)
    if not quick:
        (ROOT / "benchmarks" / "results_speed.md").write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
