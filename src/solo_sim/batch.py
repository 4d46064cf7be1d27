"""Vectorised Monte-Carlo: many vehicles of one scenario, one seed each.

Each vehicle is the single run's own compiled loop (``sim.prepare`` and ``Prepared.loop``: the
same plant stages, the same controller kernel, its own ``MjData``), run to its end in one call,
so a batch costs what its runs cost with no Python between ticks. The loop releases the GIL, so
``threads > 1`` runs vehicles on several cores at once; every vehicle owns its data and random
stream, so the results are the same bytes whatever the number of threads.

Vehicles differ by their seed (the random part of the disturbance and, on the ``solo`` plant,
the gyro bias, IMU noise and turbulence); everything else is the scenario's. Each vehicle yields
an ordinary Trace.

Use it for large batches of one configuration; ``solo-sim sweep`` for varied configurations.
"""

import dataclasses
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from .scenario import Scenario
from .sim import STATUS_OK, WARNING_FLAG, _captured_mujoco_warnings, prepare
from .trace import Trace


@dataclass
class BatchResult:
    traces: list[Trace]
    status: list[str]


def run_batch(scn: Scenario, seeds: list[int], threads: int = 1) -> BatchResult:
    """Run ``scn`` once per seed on ``threads`` threads."""
    runs = [prepare(dataclasses.replace(scn, seed=s)) for s in seeds]
    n = scn.n_ticks

    def one(run_) -> tuple[int, int]:
        WARNING_FLAG.flag = np.zeros(1)  # a MuJoCo warning stops only the vehicle that raised it
        try:
            return run_.loop(0, n, WARNING_FLAG.flag)
        finally:
            del WARNING_FLAG.flag

    with _captured_mujoco_warnings():
        if threads <= 1:
            ends = [one(r) for r in runs]
        else:
            with ThreadPoolExecutor(threads) as pool:
                ends = list(pool.map(one, runs))
    traces = [
        Trace(r.rows[:done], scn.sim.control_rate_hz)
        for r, (done, _) in zip(runs, ends, strict=True)
    ]
    return BatchResult(traces, ["ok" if code == STATUS_OK else "diverged" for _, code in ends])
