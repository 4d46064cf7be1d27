"""A compiled function that Python calls, run from saved machine code when there is some."""

from __future__ import annotations

import threading

import numpy as np

from . import machine_code
from .lazy import Kernel, numba


def _type_key(a) -> str:
    """The argument's type as the machine code is compiled for it (no numba needed)."""
    if isinstance(a, np.ndarray):
        return f"{a.dtype.str}{a.ndim}{'C' if a.flags.c_contiguous else 'A'}"
    if isinstance(a, bool):
        return "b"
    if isinstance(a, int):
        return "<i8"
    if isinstance(a, float):
        return "<f8"
    if isinstance(a, np.generic):
        return a.dtype.str
    return type(a).__qualname__


class Entry:
    """Calls ``kernel`` with machine code saved for the arguments' types, else through numba
    (compiling or loading numba's cache) and then saves machine code for later processes.

    ``name`` names the files: a loop copy's module name carries the digest of what it was made
    from; a module-level function's is its qualified name, combined with solo-sim's source
    digest."""

    def __init__(self, kernel: Kernel, name: str | None = None) -> None:
        self.kernel = kernel
        self.name = name or f"{kernel.__module__}.{kernel.__qualname__}"
        self._by_types: dict[tuple, object] = {}
        self._lock = threading.Lock()
        self.not_saved: str | None = None  # why the last try to save machine code failed

    def __call__(self, *args):
        types = tuple(map(_type_key, args))
        fn = self._by_types.get(types)
        if fn is None:
            with self._lock:
                fn = self._by_types.get(types)
                if fn is None:
                    fn = self._find(types)
                    if fn is None:
                        # numba runs this call; machine code is saved after it, for next time
                        return self._run_and_save(types, args)
                    self._by_types[types] = fn
        return fn(*args)

    def _path(self, types: tuple):
        from . import cache_dir, source_digest

        key = machine_code.key(self.name, ",".join(types), source_digest())
        return cache_dir() / "machine" / f"{self.name.rsplit('.', 1)[-1]}-{key}"

    def _find(self, types: tuple):
        if not machine_code.enabled():
            return self.kernel.dispatcher
        try:
            return machine_code.load(self._path(types))
        except (OSError, machine_code.Unsupported):
            return None

    def _run_and_save(self, types: tuple, args: tuple):
        dispatcher = self.kernel.dispatcher
        result = dispatcher(*args)
        nb = numba()
        try:
            machine_code.save(dispatcher, tuple(nb.typeof(a) for a in args), self._path(types))
        except Exception as e:  # any failure only costs later processes numba's start-up
            self.not_saved = f"{type(e).__name__}: {e}"
        self._by_types[types] = dispatcher
        return result
