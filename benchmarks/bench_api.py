"""What a plain-Python controller costs: the closed loop with a trivial callback against the
compiled loop with a trivial compiled controller, per control tick.

    python benchmarks/bench_api.py [--quick]

Target (issue "your own controller"): a Python callback adds at most 10 µs per control tick
beyond the callback's own cost. Both controllers return zero torque, so the difference is the
object-mode call: boxing the arrays, building ``state`` and ``ref``, checking the return.
Writes benchmarks/results_api.md unless ``--quick``.
"""

import argparse
import os
import platform
import statistics
import time
import timeit
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import mujoco
import numpy as np
from numba import njit

import solo_sim
from solo_sim.controllers.base import Controller
from solo_sim.controllers.python import Reference, State

ROOT = Path(__file__).resolve().parent.parent


def zero_callback(t, state, ref):
    return (0.0, 0.0, 0.0)


@njit(cache=True)
def _zero_kernel(x, ref, prm, st, out):
    out[0], out[1], out[2] = 0.0, 0.0, 0.0


class ZeroCompiled(Controller):
    """Zero torque, compiled: the loop's cost with no controller work."""

    name = "zero_compiled"
    kernel = _zero_kernel

    class Gains:
        def problems(self):
            return []

    def parameter_vector(self):
        return np.array([self.control_period_s])

    def initial_state(self):
        return np.zeros(0)


def per_tick_us(controller, scn, repeat: int) -> float:
    from solo_sim.sim import run

    scn = solo_sim.api.with_overrides(scn, controller=solo_sim.api.controller_name(controller))
    run(scn)
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        run(scn)
        times.append(time.perf_counter() - t)
    return statistics.median(times) / scn.n_ticks * 1e6


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    quick = ap.parse_args().quick
    repeat = 1 if quick else 9
    scn = solo_sim.load("nominal")
    compiled, python = [], []
    for _ in range(repeat):  # interleaved: this machine's speed drifts over seconds
        compiled.append(per_tick_us(ZeroCompiled, scn, 1))
        python.append(per_tick_us(zero_callback, scn, 1))
    c, p = statistics.median(compiled), statistics.median(python)
    s = State(*range(9))
    r = Reference(*range(9))
    cb_us = timeit.timeit(lambda: zero_callback(0.0, s, r), number=20000) / 20000 * 1e6
    added = p - c - cb_us
    rows = [
        ("closed loop, trivial compiled controller", f"{c:.2f} µs/tick", "reference", ""),
        ("closed loop, trivial Python callback", f"{p:.2f} µs/tick", "", ""),
        ("the callback itself, called from Python", f"{cb_us:.2f} µs", "", ""),
        ("added by the Python call", f"{added:.2f} µs/tick", "<= 10 µs",
         "met" if added <= 10 else "missed"),
    ]  # fmt: skip
    text = "\n".join([
        "# Python controller overhead",
        "",
        f"`python benchmarks/bench_api.py{' --quick' if quick else ''}` on {platform.machine()}, "
        f"{os.cpu_count()} cores, Python {platform.python_version()}, MuJoCo "
        f"{mujoco.__version__}; the 5 s nominal scenario at 1 kHz, medians of {repeat} "
        "interleaved runs of each.",
        "",
        "| measurement | result | target | |",
        "|---|---|---|---|",
        *(f"| {a} | {b} | {t} | {m} |" for a, b, t, m in rows),
        "",
    ])  # fmt: skip
    print(text)
    if not quick:
        (ROOT / "benchmarks" / "results_api.md").write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
