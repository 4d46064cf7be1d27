"""examples/sitl_known_truth.py --cycles: the long flight (a 10-minute log for
benchmarks/bench_calibrate.py) is the committed flight's program, repeated."""

import importlib.util
from pathlib import Path

import numpy as np

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "sitl_known_truth.py"


def _example():
    spec = importlib.util.spec_from_file_location("sitl_known_truth_cycles", EXAMPLE)
    ex = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ex)
    return ex


def test_one_cycle_is_the_committed_flight_and_six_last_ten_minutes():
    ex = _example()
    _, us1, modes1 = ex.stick_excitation(22)
    _, us6, modes6 = ex.stick_excitation(22, cycles=6)
    # The first cycle is the committed log's program, stick for stick and mode for mode.
    assert np.array_equal(us6[: len(us1) - round(120 * ex.RC_RATE_HZ)],
                          us1[: -round(120 * ex.RC_RATE_HZ)])  # fmt: skip
    assert modes6[: len(modes1) - 1] == modes1[:-1]
    names = [m for _, m in modes6]
    assert names == ["LOITER", *["ACRO", "LOITER"] * 18, "LAND"]
    assert modes6[-1][0] > 600.0  # s of the recording before LAND: a 10-minute flight
    # Each later cycle's Loiter first sinks: the throttle below Loiter's dead band for DESCENT.
    seconds, moves = ex.DESCENT
    loiters = [at for at, m in modes6[1:] if m == "LOITER"]  # one after each burst
    for at in loiters[2::3][:-1]:  # after a cycle's yaw burst, before the next cycle
        k = round((at + ex.GAP_LOITER_S) * ex.RC_RATE_HZ)
        assert us6[k, 2] == ex.MID_US[2] + moves[2] < ex.MID_US[2]
        assert us6[k + round(seconds * ex.RC_RATE_HZ), 2] == ex.MID_US[2]
    # Fresh doublets each cycle: the second cycle's roll burst is not the first's.
    acro = [at for at, m in modes6 if m == "ACRO"]
    n = round(5.0 * ex.RC_RATE_HZ)
    first, second = (round(a * ex.RC_RATE_HZ) for a in (acro[0], acro[3]))
    assert not np.array_equal(us6[first : first + n], us6[second : second + n])
