"""The vectorised environment's worker crew: every step done once, by real threads, which sleep
when idle, end with the crew, and hand their errors to the caller."""

import threading
import time

import numpy as np
import pytest
from numba import njit

from solo_sim.envs.crew import SLEEPING, Crew


@njit(nogil=True)
def _count(out, k, divisor):
    out[k] += 1
    return 10 // divisor  # divisor 0: ZeroDivisionError inside compiled code


def _crew(n: int, divisor: int = 1):
    out = np.zeros(n, np.int64)
    return Crew(_count, [(out, k, divisor) for k in range(n)]), out


def _crew_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name.startswith("solo-sim-vec-")]


def test_each_worker_does_each_step_once_and_the_results_are_summed():
    crew, out = _crew(3)
    try:
        for step in range(1, 2001):
            crew.start()
            assert crew.finish() == 30
            assert out.tolist() == [step] * 3
    finally:
        crew.close()


def test_an_idle_worker_goes_to_sleep_and_wakes_for_the_next_step():
    crew, out = _crew(1)
    try:
        crew.start()
        crew.finish()
        deadline = time.monotonic() + 10
        while crew._ctrl[0][SLEEPING] != 1:  # it spins about 0.5 ms first
            assert time.monotonic() < deadline, "the worker never went to sleep"
            time.sleep(0.01)
        crew.start()
        assert crew.finish() == 10
        assert out.tolist() == [2]
    finally:
        crew.close()


def test_close_ends_the_threads():
    before = len(_crew_threads())
    crew, _ = _crew(2)
    assert len(_crew_threads()) == before + 2
    crew.start()
    crew.finish()
    crew.close()
    assert len(_crew_threads()) == before


def test_an_error_in_a_worker_reaches_the_caller():
    crew, _ = _crew(1, divisor=0)
    try:
        crew.start()
        with pytest.raises(RuntimeError, match="a step worker failed") as info:
            crew.finish()
        assert isinstance(info.value.__cause__, ZeroDivisionError)
    finally:
        crew.close()
