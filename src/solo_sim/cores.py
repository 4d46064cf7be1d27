"""How many threads a batch or a vectorised environment runs on unless told: every usable core."""

import os
from typing import Any

from .errors import InputError, shown


def usable_cores() -> int:
    """The cores this process may run on: its CPU affinity, which ``taskset``, a container's
    cpuset or a cluster's scheduler narrow below the machine's count; the machine's count where
    the platform has no affinity (macOS, Windows)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def checked_threads(threads: Any, name: str = "threads") -> int:
    """``threads`` as a thread count: None is every usable core; else an integer >= 1, or one
    ``InputError`` line naming ``name``."""
    if threads is None:
        return usable_cores()
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise InputError(f"{name}: expected an integer >= 1, got {shown(threads)}")
    return threads
