"""calibrate's progress: a line per stage, throttled lines from inside the long ones
(calibration/progress.py), in order on the committed SITL log."""

import itertools
import re
import threading
import time
from pathlib import Path

import pytest

from solo_sim.calibration import calibrate, progress
from solo_sim.calibration.compat import RECORD_TYPES_4X

REPO = Path(__file__).resolve().parents[1]
LOG = REPO / "data" / "sitl-solo" / "solo_sitl_seed22.bin"
STAMP = re.compile(r"^(?P<text>.*) \[(?P<t>\d+\.\d) s\]$")


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_tick_at_most_once_per_tick_s_and_stage_always():
    clock, said = Clock(), []
    with progress.reporting(said.append, clock=clock):
        for t, call, text in [
            (100.5, progress.tick, "a"),  # 0.5 s after the run's start: held back
            (101.2, progress.tick, "b"),
            (101.9, progress.tick, "c"),  # 0.7 s after b
            (102.0, progress.stage, "stage"),  # a stage's line is never held back
            (102.5, progress.tick, "d"),
            (103.0, progress.tick, "e"),
        ]:
            clock.now = t
            call(text)
    assert said == ["  b [1.2 s]", "stage [2.0 s]", "  e [3.0 s]"]


def test_elapsed_counts_from_the_given_start():
    clock, said = Clock(), []
    with progress.reporting(said.append, start_s=90.0, clock=clock):
        progress.stage("x")
    assert said == ["x [10.0 s]"]


def test_nothing_outside_a_run(capsys):
    said = []
    with progress.reporting(said.append):
        pass
    progress.stage("stage")
    progress.tick("tick")
    with progress.busy("busy", "working"):
        pass
    assert said == []
    assert capsys.readouterr() == ("", "")


def test_busy_says_still_while_the_block_runs_and_stops_after(monkeypatch):
    monkeypatch.setattr(progress, "HEARTBEAT_S", 0.05)
    said: list[str] = []
    lock = threading.Lock()

    def emit(line: str) -> None:
        with lock:
            said.append(line)

    with progress.reporting(emit), progress.busy("parsing the log", "parsing"):
        deadline = time.monotonic() + 10.0
        while sum(s.startswith("  still parsing [") for s in said) < 2:
            assert time.monotonic() < deadline, said
            time.sleep(0.01)
    n = len(said)
    time.sleep(0.2)  # four heartbeats' time: none may come once the block is done
    assert len(said) == n
    assert STAMP.match(said[0])["text"] == "parsing the log"
    assert all(STAMP.match(s)["text"] == "  still parsing" for s in said[1:])


@pytest.fixture(scope="module")
def said(tmp_path_factory) -> list[str]:
    lines: list[str] = []
    calibrate(LOG, tmp_path_factory.mktemp("progress"), progress=lines.append)
    return lines


def test_stages_in_order_on_the_sitl_log(said):
    firsts = [
        f"reading {LOG}",
        "finding the windows from the log's EV, ARM, IMU and MODE records",
        "airborne ",
        f"parsing the {', '.join(RECORD_TYPES_4X)} records",
        "fitting on ",
        "not run on a 4.x log: ",
        "wrote ",
    ]
    at = [next(i for i, s in enumerate(said) if s.startswith(f)) for f in firsts]
    assert at == sorted(at), said
    assert said[-1].startswith("wrote ") and said[-1].endswith(" s")


def test_timed_lines_run_forward_and_do_not_crowd(said):
    timed = [(m["text"], float(m["t"])) for s in said if (m := STAMP.match(s))]
    assert len(timed) >= 3  # the windows, the parse, the fits
    times = [t for _, t in timed]
    assert times == sorted(times)
    for (_, before), (text, t) in itertools.pairwise(timed):
        if text.startswith("  "):  # a tick or a heartbeat: TICK_S after the last line at least
            assert t - before >= progress.TICK_S - 0.1, timed
