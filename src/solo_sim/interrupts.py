"""Ctrl-C and SIGTERM: a stop request that always wins, honoured within a second (compiling on
a cold numba cache excepted).

Python raises ``KeyboardInterrupt`` wherever the main thread happens to be. Two places lose it:
numba's compiler runs Python inside ctypes callbacks, where an exception is printed ("Exception
ignored on calling ctypes callback function") and dropped, so the run went on and exited 0; and a
stop between the last block and the rename of the finished log left only a ``.mcap.tmp``.

So the command line installs (``handling``) a handler for SIGINT and SIGTERM (what ``timeout``,
systemd, Kubernetes and Slurm send): it records the request and raises ``KeyboardInterrupt``,
except inside ``deferred()`` sections (compiling and simulating a block, finishing a run's
outputs), which raise it when they end. A request is never forgotten: ``check`` raises it at the
next safe point even if the exception itself was dropped. A second signal during a deferred
section raises at once (a user who presses Ctrl-C twice wants out now), except inside ``held()``
sections: handing a block on and closing a log take milliseconds and must end whole, or the
ticks they carry are lost. Once a stop has been raised, further signals raise nothing outside
``at_once`` sections: the stop is under way (milliseconds: closing the logs), and cutting it short
would lose what it keeps.

A compiled block takes milliseconds, so its end comes soon enough; a plain-Python controller's
block can take minutes (a callback of 1 s a tick, 250 ticks), so its callback runs ``at_once()``:
a stop raises there at once, even inside the block's deferred section, and the loop ends at that
tick with every tick before it kept.
"""

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager

_state = threading.local()  # .sections: the kinds of section this thread is in, innermost last
_requested: list[int] = []  # the signals received, in order (module-level: handlers are global)
_active: list[bool] = []  # non-empty while handling() is in effect
_raised: list[bool] = []  # non-empty once a request was raised as KeyboardInterrupt
_DEFERRED, _HELD, _AT_ONCE = "deferred", "held", "at once"


def _sections() -> list[str]:
    try:
        return _state.sections
    except AttributeError:
        _state.sections = []
        return _state.sections


def _stop() -> None:
    _raised.append(True)
    raise KeyboardInterrupt


def _handler(signum: int, _frame) -> None:
    _requested.append(signum)
    sections = _sections()  # Python runs handlers on the main thread: its sections
    if sections and sections[-1] == _AT_ONCE:  # each time: the code may have caught the last
        _stop()
    if _raised:
        return
    if not sections or (sections[-1] == _DEFERRED and len(_requested) > 1):
        _stop()


@contextmanager
def handling() -> Iterator[None]:
    """Route SIGINT and SIGTERM to the stop request for the block's duration (the command line;
    Python lets only the main thread set handlers, so elsewhere this does nothing)."""
    if threading.current_thread() is not threading.main_thread() or _active:
        yield  # not the main thread, or already handling (the console script, then cli.main)
        return
    _requested.clear()
    _raised.clear()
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
        _stop()


@contextmanager
def _section(kind: str) -> Iterator[None]:
    sections = _sections()
    depth = len(sections)
    try:
        sections.append(kind)
        yield
    finally:
        # Back to the depth it began at: a signal can cut an inner section's exit short.
        del sections[depth:]


@contextmanager
def deferred() -> Iterator[None]:
    """Hold a stop request made during the section until it ends (a no-op outside
    ``handling``). A request made before does not stop it: the code handling that request
    runs in such sections too; ``check`` is for the safe points."""
    before = len(_requested)
    with _section(_DEFERRED):
        yield
    if len(_requested) > before:
        _stop()


def held() -> AbstractContextManager[None]:
    """A short section that no signal cuts, not even a second one, and that raises nothing when
    it ends: the deferred section around it, or the code it belongs to, acts on the request."""
    return _section(_HELD)


class _AtOnce:
    # A class, not a contextmanager: it is entered once per tick of a Python controller, and a
    # generator's would cost three times as much (over 1 us on top of the call's 9 us).
    def __enter__(self) -> None:
        sections = _sections()
        depth = len(sections)
        try:
            sections.append(_AT_ONCE)
            if _requested:
                _stop()
        except BaseException:
            del sections[depth:]
            raise

    def __exit__(self, *exc) -> None:
        sections = _sections()
        if sections and sections[-1] == _AT_ONCE:
            sections.pop()


_AT_ONCE_SECTION = _AtOnce()


def at_once() -> _AtOnce:
    """A section where a stop raises ``KeyboardInterrupt`` at once, even inside a deferred
    section, as it does for one requested before it began: the user's code, where an exception
    is safe and that may run long (a Python controller's callback, ``__init__`` and ``reset``).
    Every signal raises there, even after a stop was raised: the code may have caught it."""
    return _AT_ONCE_SECTION
