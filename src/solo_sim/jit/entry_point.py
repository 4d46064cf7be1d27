"""A compiled function that Python calls, run from saved machine code when there is some."""

from __future__ import annotations

import threading

import numpy as np

from . import machine_code
from .lazy import Kernel, numba

_ndarray = np.ndarray


def _type(a):
    """The argument's type as machine code is compiled for it (no numba needed)."""
    if isinstance(a, _ndarray):
        d = a.dtype
        return (d.char if d.isnative else d.str), a.ndim, a.flags.c_contiguous
    if isinstance(a, bool):
        return "b"
    if isinstance(a, int):
        return "i8"
    if isinstance(a, float):
        return "f8"
    if isinstance(a, np.generic):
        return a.dtype.str
    return type(a).__qualname__


class Entry:
    """Calls ``kernel`` with machine code saved for the arguments' types, else through numba
    (compiling or loading numba's cache) and then saves machine code for later processes.

    ``name`` names the files: a loop copy's module name carries the digest of what it was made
    from; a module-level function's is its qualified name, combined with solo-sim's source
    digest. Machine code gets each array as its ``id`` and reads the data pointer and shape
    itself: ``ndarray.ctypes`` would cost microseconds per array, more than numba's whole call.
    """

    def __init__(self, kernel: Kernel, name: str | None = None) -> None:
        self.kernel = kernel
        self.name = name or f"{kernel.__module__}.{kernel.__qualname__}"
        self._by_types: dict[tuple, object] = {}
        self._lock = threading.Lock()
        self.not_saved: str | None = None  # why the last try to save machine code failed

    def __call__(self, *args):
        key = tuple(map(_type, args))
        fn = self._by_types.get(key)
        if fn is None:
            with self._lock:
                fn = self._by_types.get(key)
                if fn is None:
                    fn = self._find(key)
                    if fn is None:
                        # numba runs this call; machine code is saved after it, for next time
                        return self._run_and_save(key, args)
                    self._by_types[key] = fn
        if type(fn) is machine_code.Compiled:
            return fn.invoke([id(a) if isinstance(a, _ndarray) else a for a in args])
        return fn(*args)

    def _path(self, types: tuple):
        from . import cache_dir, source_digest

        key = machine_code.key(self.name, repr(types), source_digest())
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
