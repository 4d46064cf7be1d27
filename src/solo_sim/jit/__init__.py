"""Compiled code: numba functions that load lazily, and entry points kept as machine code.

``njit`` (``lazy.py``) is numba's, deferred: importing a solo-sim module does not import numba,
which costs most of a short run's start-up; numba is imported when compiled code is first
needed and no machine code for it is on disk. ``entry`` wraps a function Python calls: it runs
saved machine code (``machine_code.py``) when there is some for these argument types, else
numba's, and then saves machine code for the next process.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

from .lazy import CFunction, Kernel, njit

__all__ = ["CFunction", "Kernel", "c_function", "cache_dir", "entry", "mujoco_library", "njit",
           "source_digest"]  # fmt: skip


def mujoco_library() -> Path:
    """MuJoCo's C library file, whose ``mj_step`` the compiled loops call by name."""
    import importlib.util

    spec = importlib.util.find_spec("mujoco")
    here = Path(spec.submodule_search_locations[0])
    libs = (
        sorted(here.glob("libmujoco.so*"))
        + sorted(here.glob("libmujoco*.dylib"))
        + sorted(here.glob("mujoco.dll"))
    )
    if not libs:
        raise RuntimeError(f"MuJoCo's shared library was not found in {here}")
    return libs[0]


@functools.cache
def source_digest() -> str:
    """A hash of solo-sim's own source: compiled code is named after everything it calls into,
    so a changed solo-sim gets new files (numba checks only a cached function's own file)."""
    h = hashlib.sha256()
    for f in sorted(Path(__file__).parent.parent.rglob("*.py")):
        h.update(f.read_bytes())
    return h.hexdigest()


def entry(kernel: Kernel):
    """``kernel`` as Python calls it: from saved machine code when there is some
    (:class:`entry_point.Entry`)."""
    from .entry_point import Entry

    return Entry(kernel)


def c_function(name: str, signature) -> CFunction:
    """MuJoCo's C function ``name`` as compiled code calls it (see :class:`lazy.CFunction`)."""
    return CFunction(name, signature, mujoco_library)


def cache_dir() -> Path:
    """Where compiled code is kept: ``$SOLO_SIM_CACHE_DIR``, else ``$XDG_CACHE_HOME/solo-sim``,
    else ``~/.cache/solo-sim``."""
    import os

    if env := os.environ.get("SOLO_SIM_CACHE_DIR"):
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "solo-sim"
