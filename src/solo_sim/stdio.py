"""Output closed early (``solo-sim ... | head``): the command stops quietly, as Unix tools do.

Python ignores SIGPIPE, so a write to a pipe whose reader has gone raises ``BrokenPipeError``,
which the command line would report as "error: Broken pipe"; and what is still buffered fails
again in Python's flush at exit ("Exception ignored ... BrokenPipeError"). Restoring SIGPIPE's
default instead would let any closed socket kill the process (a Foxglove client hanging up on
``--live``), so the error is caught here, and only where a standard stream's reader has gone.
"""

import os
import select
import sys
from collections.abc import Callable

# 128 + SIGPIPE (13): what the shell reports for a tool that SIGPIPE stopped (`yes | head`), so
# `set -o pipefail` still tells a cut-short output from a whole one.
EXIT_STATUS = 141


def closed_pipes() -> list[int]:
    """The file descriptors of stdout and stderr that are pipes with no reader left."""
    closed = []
    for stream in (sys.stdout, sys.stderr):
        try:
            fd = stream.fileno()
        except (AttributeError, OSError, ValueError):  # None, closed, or in memory (pytest)
            continue
        poll = select.poll()
        poll.register(fd, select.POLLOUT)
        # A pipe's write end polls POLLERR once its last reader has closed (Linux; POLLHUP
        # where a system reports it so).
        if any(events & (select.POLLERR | select.POLLHUP) for _, events in poll.poll(0)):
            closed.append(fd)
    return closed


def lost_reader(exc: BaseException) -> bool:
    """Whether ``exc`` is a write to stdout or stderr after its reader went away."""
    return isinstance(exc, BrokenPipeError) and bool(closed_pipes())


def guarded(main: Callable[[], int]) -> int:
    """``main()``'s exit status, with stdout flushed before it is returned; if stdout or stderr
    lost its reader, exit status 141 and nothing more written."""
    try:
        try:
            return main()
        finally:
            if sys.stdout is not None:  # None: started with stdout closed
                sys.stdout.flush()  # here, where a closed pipe is caught, not at exit
    except BrokenPipeError:
        closed = closed_pipes()
        if not closed:
            raise
        # What stays buffered goes nowhere when Python flushes it at exit, silently.
        devnull = os.open(os.devnull, os.O_WRONLY)
        for fd in closed:
            os.dup2(devnull, fd)
        os.close(devnull)
        return EXIT_STATUS
