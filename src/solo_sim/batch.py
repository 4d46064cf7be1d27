"""Vectorised Monte-Carlo: many vehicles of one scenario, one seed each.

Each vehicle is the single run's own compiled loop (``sim.prepare`` and ``Prepared.loop``: the
same plant stages, the same controller kernel; one ``MjData`` per thread, reset per vehicle),
run to its end in one call,
so a batch costs what its runs cost with no Python between ticks. The loop releases the GIL, so
the vehicles run on several cores at once: by default on every core the process may use
(``cores.usable_cores``), fewer with ``threads``; every vehicle owns its data and random stream,
so the results are the same bytes whatever the number of threads.

Vehicles differ by their seed (the random part of the disturbance and, on the ``solo`` plant,
the gyro bias, IMU noise and turbulence); everything else is the scenario's. Each vehicle yields
an ordinary Trace.

Use it for large batches of one configuration; ``solo-sim sweep`` for varied configurations.
"""

import dataclasses
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import mujoco
import numpy as np

from .cores import checked_threads
from .errors import InputError, shown
from .scenario import Scenario, checked_seed
from .sim import STATUS_OK, WARNING_FLAG, MujocoWarnings, prepare, scenario_vehicle
from .trace import Trace


@dataclass
class BatchResult:
    """One trace and one status ("ok" or "diverged") per seed, in the seeds' order; ``threads``:
    how many threads ran them."""

    traces: list[Trace]
    status: list[str]
    threads: int


def run_batch(scn: Scenario, seeds: list[int], threads: int | None = None) -> BatchResult:
    """Run ``scn`` once per seed, each thread reusing one MjData.

    Parameters
    ----------
    scn : Scenario
        The scenario (:func:`solo_sim.load`); only its seed changes from run to run.
    seeds : list of int
        One run per seed, each in [0, 2^63).
    threads : int, optional
        Threads to run on (>= 1); default: every core the process may use. Never more than
        there are seeds. The results are the same bytes whatever the number.

    Returns
    -------
    BatchResult
        One trace and one status (``"ok"`` or ``"diverged"``) per seed, in the seeds' order,
        and the threads used.

    Raises
    ------
    InputError
        A wrong argument, named as this function spells it (``seeds[1]: ...``).
    """
    if not isinstance(scn, Scenario):
        raise InputError(f"scn: expected a Scenario (solo_sim.load), got {shown(scn)}")
    if isinstance(seeds, str) or not hasattr(seeds, "__len__"):
        raise InputError(f"seeds: expected a list of integers, got {shown(seeds)}")
    seeds = [checked_seed(s, f"seeds[{i}]") for i, s in enumerate(seeds)]
    threads = max(1, min(checked_threads(threads), len(seeds)))
    n = scn.n_ticks
    model = scenario_vehicle(scn).model
    ends: list[tuple[int, int]] = [(0, STATUS_OK)] * len(seeds)
    rows: list[np.ndarray] = [np.empty((0, 0))] * len(seeds)

    def worker(k: int) -> None:
        data = mujoco.MjData(model)
        WARNING_FLAG.flag = np.zeros(1)  # a MuJoCo warning stops only the vehicle that raised it
        try:
            for i in range(k, len(seeds), threads):
                WARNING_FLAG.flag[0] = 0.0
                run_ = prepare(dataclasses.replace(scn, seed=seeds[i]), data)
                ends[i] = run_.loop(0, n, WARNING_FLAG.flag)
                rows[i] = run_.rows
        finally:
            del WARNING_FLAG.flag

    with MujocoWarnings():
        if threads == 1:
            worker(0)
        else:
            with ThreadPoolExecutor(threads) as pool:
                list(pool.map(worker, range(threads)))
    traces = [
        Trace(r[:done], scn.sim.control_rate_hz) for r, (done, _) in zip(rows, ends, strict=True)
    ]
    status = ["ok" if code == STATUS_OK else "diverged" for _, code in ends]
    return BatchResult(traces, status, threads)
