"""Progress lines from inside ``calibrate``'s long stages, without a callable in every fit.

``calibrate`` installs its ``progress`` callable for the run (:func:`reporting`). A stage says
it starts with :func:`stage` (one line); a loop inside it calls :func:`tick` (a line at most
every :data:`TICK_S` wall seconds, so thousands of steps do not flood the console); a stage
that is one long call which cannot tick (pymavlink's parse of a log, a fit without a loop of
its own) runs inside :func:`busy`, whose timer thread says "still ..." whenever
:data:`HEARTBEAT_S` passes without a line. Every line ends with the seconds since the run
started; outside a run they do nothing, so each fit stays callable, and testable, on its own.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from typing import Any

TICK_S = 1.0  # wall seconds between two lines of one stage: about a line a second
HEARTBEAT_S = 2.0  # wall seconds without a line before busy() says the stage is still running


@dataclass
class _Run:
    emit: Callable[[str], Any]
    clock: Callable[[], float]
    start_s: float
    last_s: float  # when the last line went out (clock seconds)

    def line(self, text: str) -> None:
        now = self.clock()
        self.emit(f"{text} [{now - self.start_s:.1f} s]")
        self.last_s = now


_RUN: ContextVar[_Run | None] = ContextVar("calibration_progress", default=None)


@contextmanager
def reporting(
    emit: Callable[[str], Any], start_s: float | None = None,
    clock: Callable[[], float] = time.perf_counter,
) -> Iterator[None]:  # fmt: skip
    """Within the block, :func:`stage` and :func:`tick` go to ``emit``; ``start_s`` (``clock``
    seconds, default now) is the run's start, which their lines count from."""
    now = clock()
    token = _RUN.set(_Run(emit, clock, now if start_s is None else start_s, now))
    try:
        yield
    finally:
        _RUN.reset(token)


def stage(text: str) -> None:
    """One line: a stage starts."""
    run = _RUN.get()
    if run is not None:
        run.line(text)


def tick(text: str) -> None:
    """A line from a loop, when :data:`TICK_S` has passed since the run's last line."""
    run = _RUN.get()
    if run is not None and run.clock() - run.last_s >= TICK_S:
        run.line("  " + text)


@contextmanager
def busy(text: str, doing: str) -> Iterator[None]:
    """:func:`stage`'s line, then "still ``doing``" whenever :data:`HEARTBEAT_S` passes without
    a line, until the block ends."""
    run = _RUN.get()
    if run is None:
        yield
        return
    run.line(text)
    done = threading.Event()

    def beat() -> None:
        # Polled at a tenth of the interval: a tick from the block (which moves last_s) puts
        # the next heartbeat off, so the two never crowd each other.
        while not done.wait(HEARTBEAT_S / 10):
            if run.clock() - run.last_s >= HEARTBEAT_S:
                run.line(f"  still {doing}")

    thread = threading.Thread(target=beat, name="calibrate-progress", daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()
