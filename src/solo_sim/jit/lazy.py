"""``njit`` without importing numba until compiled code is needed.

``njit(...)`` returns a :class:`Kernel`: the Python function and numba's options. The first
use that needs numba (a call from Python, or a compiled function that calls it being compiled)
imports numba and makes ``numba.njit(**options)(py_func)``; from then on the kernel is that
dispatcher (its attributes are the dispatcher's). A kernel is typed inside compiled code as the
dispatcher it stands for, so kernels call kernels as numba functions call each other, and a
user's own ``@numba.njit`` code may call solo-sim's kernels.
"""

from __future__ import annotations

import functools
import threading
import types
from collections.abc import Callable
from typing import Any

_lock = threading.RLock()


_libraries: list[Callable] = []  # of the C functions compiled code calls by name
_loaded: list = []


def numba():
    """numba, imported, with the C libraries of every :class:`CFunction` loaded into LLVM's
    symbol table: numba's disk cache links a cached function's calls by name when it loads it,
    without typing (which is where a C function would otherwise be loaded)."""
    if not _loaded:
        with _lock:
            if not _loaded:
                _use_cache_of_this_source()
                import numba as nb

                for library in _libraries:
                    _load_library(library)
                _loaded.append(nb)
    return _loaded[0]


def _use_cache_of_this_source() -> None:
    """Point numba's disk cache at a folder of this solo-sim source (unless the user chose one).

    Numba checks only a cached function's own file, but a stage's compiled code bakes in the
    plant's slot offsets (``plant/layout.py``) and the code of the kernels it calls: a change to
    another file must not leave it loading stale machine code. Set before numba is imported
    (its configuration reads the environment once)."""
    import os

    from . import cache_dir, source_digest

    os.environ.setdefault("NUMBA_CACHE_DIR", str(cache_dir() / "numba" / source_digest()[:20]))


def _load_library(library: Callable) -> None:
    import llvmlite.binding as ll

    ll.load_library_permanently(str(library()))


class Kernel:
    """A numba function made on first use; see the module docstring."""

    def __init__(self, py_func: Callable, options: dict[str, Any]) -> None:
        functools.update_wrapper(self, py_func)
        self.py_func = py_func
        # Names of numba's that the function uses as globals (``objmode``): set in its module
        # when the dispatcher is made, so that importing the module needs no numba.
        self._from_numba = options.pop("from_numba", ())
        self._options = options
        self._dispatcher = None

    @property
    def dispatcher(self):
        """numba's dispatcher for this function (numba is imported, nothing compiled yet)."""
        if self._dispatcher is None:
            with _lock:
                if self._dispatcher is None:
                    nb = numba()
                    for name in self._from_numba:
                        self.py_func.__globals__[name] = getattr(nb, name)
                    self._dispatcher = nb.njit(**self._options)(self.py_func)
        return self._dispatcher

    @property
    def _numba_type_(self):
        # numba's typeof reads this attribute: in compiled code the kernel is its dispatcher.
        return numba().types.Dispatcher(self.dispatcher)

    def __call__(self, *args):
        d = self._dispatcher  # not the property: this is on the path of per-step calls
        return (d if d is not None else self.dispatcher)(*args)

    @functools.cached_property
    def python(self) -> Callable:
        """The function as plain Python, the kernels it calls as plain Python too: for a call
        made once per run (set-up), where importing numba would cost more than the call. For
        scalar arithmetic and ``math`` the results are numba's: both are IEEE double operations
        in the same order and the same C maths library. The module's globals are read when
        this is first made (constants and kernels; nothing solo-sim reassigns)."""
        f = self.py_func
        namespace = dict(f.__globals__)
        function = types.FunctionType(f.__code__, namespace, f.__name__, f.__defaults__,
                                      f.__closure__)  # fmt: skip
        self.__dict__["python"] = function  # before the loop: kernels that call each other
        for name, value in namespace.items():
            if isinstance(value, Kernel):
                namespace[name] = value.python
        return function

    def __getattr__(self, name: str):
        # Only names not found on the kernel itself: signatures, overloads, stats...
        if name.startswith("__") or name in ("_dispatcher", "_options", "_from_numba", "py_func"):
            raise AttributeError(name)
        return getattr(self.dispatcher, name)

    def __repr__(self) -> str:
        return f"<solo_sim kernel {self.__module__}.{self.__qualname__}>"


class CFunction:
    """A C function that compiled code calls by name (``signature`` builds its numba signature
    from ``numba.types``). Its library is loaded into LLVM's symbol table with numba."""

    def __init__(self, name: str, signature: Callable, library: Callable) -> None:
        self.name = name
        self._signature = signature
        with _lock:
            _libraries.append(library)
            if _loaded:
                _load_library(library)

    @functools.cached_property
    def _numba_type_(self):
        nb = numba()
        return nb.types.ExternalFunction(self.name, self._signature(nb.types))


def njit(*args, **options):
    """``numba.njit`` with the same arguments, deferred (see the module docstring), and
    ``from_numba``: names of numba's the function uses as globals (``("objmode",)``)."""
    if len(args) == 1 and callable(args[0]) and not options:
        return Kernel(args[0], {})
    if args:
        raise TypeError("njit takes the function, or keyword options only (no signatures)")
    return lambda f: Kernel(f, options)
