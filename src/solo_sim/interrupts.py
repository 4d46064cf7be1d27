"""Ctrl-C and SIGTERM: a stop request that always wins, honoured at the next safe point.

Python raises ``KeyboardInterrupt`` wherever the main thread happens to be. Two places lose it:
numba's compiler runs Python inside ctypes callbacks, where an exception is printed ("Exception
ignored on calling ctypes callback function") and dropped, so the run went on and exited 0; and a
stop between the last block and the rename of the finished log left only a ``.mcap.tmp``.

So the command line installs (``handling``) a handler for SIGINT and SIGTERM (what ``timeout``,
systemd, Kubernetes and Slurm send): it records the request and raises ``KeyboardInterrupt``,
except inside ``deferred()`` sections (compiling and simulating a block, finishing a run's
outputs), which raise it when they end. A request is never forgotten: ``check`` raises it at the
next safe point even if the exception itself was dropped. A second signal during a deferred
section raises at once (a user who presses Ctrl-C twice wants out now).
"""

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

_state = threading.local()
_requested: list[int] = []  # the signals received, in order (module-level: handlers are global)
_active: list[bool] = []  # non-empty while handling() is in effect


def _deferring() -> int:
    return getattr(_state, "depth", 0)


def _handler(signum: int, _frame) -> None:
    _requested.append(signum)
    if not _deferring() or len(_requested) > 1:
        raise KeyboardInterrupt


@contextmanager
def handling() -> Iterator[None]:
    """Route SIGINT and SIGTERM to the stop request for the block's duration (the command line;
    Python lets only the main thread set handlers, so elsewhere this does nothing)."""
    if threading.current_thread() is not threading.main_thread() or _active:
        yield  # not the main thread, or already handling (the console script, then cli.main)
        return
    _requested.clear()
    previous = {s: signal.signal(s, _handler) for s in (signal.SIGINT, signal.SIGTERM)}
    _active.append(True)
    try:
        yield
    finally:
        _active.pop()
        for s, h in previous.items():
            signal.signal(s, h)


def requested() -> int | None:
    """The first stop signal received under ``handling``, or None."""
    return _requested[0] if _requested else None


def exit_status() -> int:
    """The shell's convention for a process stopped by a signal: 128 + its number."""
    return 128 + (requested() or signal.SIGINT)


def signal_name() -> str:
    return signal.Signals(requested() or signal.SIGINT).name


def caused(exc: BaseException) -> bool:
    """Whether ``exc`` is what a stop request turned into: the ``KeyboardInterrupt`` itself, or
    whatever code that caught it raised instead (a C extension interrupted while it initialises
    reports "ImportError: initialization failed"; the request is recorded either way)."""
    return isinstance(exc, KeyboardInterrupt) or (
        bool(_requested) and not isinstance(exc, SystemExit)
    )


def report() -> int:
    """Say in one line on stderr that the command stopped; its exit status."""
    print(f"solo-sim: interrupted ({signal_name()})", file=sys.stderr)
    return exit_status()


def check() -> None:
    """Raise ``KeyboardInterrupt`` if a stop was requested (a safe point)."""
    if _requested:
        raise KeyboardInterrupt


@contextmanager
def deferred() -> Iterator[None]:
    """Hold a stop request made during the section until it ends (a no-op outside
    ``handling``). A request made before does not stop it: the code handling that request
    runs in such sections too; ``check`` is for the safe points."""
    before = len(_requested)
    _state.depth = _deferring() + 1
    try:
        yield
    finally:
        _state.depth -= 1
    if len(_requested) > before:
        raise KeyboardInterrupt
