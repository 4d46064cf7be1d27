"""One compiled loop per controller kernel: ``loop_template.py`` instantiated for its class.

A class that a copy can import by name gets a copy of the template on disk (in solo-sim's cache
folder), which numba caches like any module, so a second process loads it (or its saved machine
code, ``loop_entry``) instead of compiling for seconds; a class no copy could import (one from a
user's file loaded by path) gets an instance compiled in memory.
"""

import hashlib
import importlib
import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path

from ..controllers.python import PythonController
from ..errors import SoloSimError
from ..files import write_text
from ..jit import c_function, cache_dir, source_digest
from ..jit.entry_point import Entry

_LOOPS: dict[object, object] = {}
_ENTRIES: dict[object, Callable] = {}


# MuJoCo's C step, called by name from compiled code (so a compiled loop can be cached).
mj_step = c_function("mj_step", lambda t: t.void(t.voidptr, t.voidptr))
_TEMPLATE = Path(__file__).with_name("loop_template.py")


def _importable(cls: type) -> Path | None:
    """The source file of ``cls``'s module if a copy can import ``cls`` by name, else None."""
    try:
        module = importlib.import_module(cls.__module__)
    except ImportError:
        return None
    found = module
    for part in cls.__qualname__.split("."):
        found = getattr(found, part, None)
    source = getattr(module, "__file__", None)
    return Path(source) if found is cls and source and Path(source).is_file() else None


def _replace_line(text: str, marker: str, new: str) -> str:
    """``text`` with its one line ending in the comment ``marker`` replaced by ``new``."""
    lines = text.splitlines(keepends=True)
    (k,) = [i for i, ln in enumerate(lines) if ln.rstrip().endswith(f"# {marker}")]
    lines[k] = new
    return "".join(lines)


def _instantiate(cls: type):
    """The template's ``loop`` for ``cls``: from a cached copy on disk when ``cls`` can be
    imported by name and the cache folder is writable, else compiled in memory."""
    text = _TEMPLATE.read_text(encoding="utf-8")
    source = _importable(cls)
    if source is not None:
        line = f"from {cls.__module__} import {cls.__qualname__.split('.')[0]} as _CONTROLLER\n"
        if "." in cls.__qualname__:
            line += f"_CONTROLLER = _CONTROLLER.{cls.__qualname__.split('.', 1)[1]}\n"
        copy = _replace_line(text, "the line a copy replaces", line)
        digest = hashlib.sha256(
            (copy + source_digest()).encode() + source.read_bytes()
        ).hexdigest()[:20]
        path = cache_dir() / "loops" / f"loop_{digest}.py"
        try:
            if not path.exists():
                path.parent.mkdir(parents=True, exist_ok=True)
                write_text(path, copy)
        except (OSError, SoloSimError):
            pass  # an unwritable cache: compile in memory
        else:
            spec = importlib.util.spec_from_file_location(f"solo_sim_loop_{digest}", path)
            module = importlib.util.module_from_spec(spec)
            sys.modules[spec.name] = module  # numba finds a cached function's module by name
            spec.loader.exec_module(module)
            return module.loop
    namespace = {"__name__": f"solo_sim_loop_{cls.__qualname__}", "_CONTROLLER": cls}
    code = _replace_line(text, "the line a copy replaces", "")
    code = _replace_line(code, "the line an in-memory instance replaces", "CACHE = False\n")
    exec(compile(code, str(_TEMPLATE), "exec"), namespace)
    return namespace["loop"]


def loop_for(cls: type):
    """The compiled loop around ``cls.kernel`` (one per kernel: every Python callback shares
    one), from the disk cache when it can be."""
    if cls.kernel not in _LOOPS:
        # The class that defines the kernel (every Python callback's is PythonController's).
        _LOOPS[cls.kernel] = _instantiate(next(c for c in cls.__mro__ if "kernel" in vars(c)))
    return _LOOPS[cls.kernel]


def loop_entry(cls: type) -> Callable:
    """``loop_for(cls)`` as Python calls it: its saved machine code when there is some. A loop
    compiled in memory, or one that calls back into Python (object mode needs numba's
    runtime), always runs on numba."""
    if cls.kernel not in _ENTRIES:
        loop = loop_for(cls)
        # A copy on disk is a module (its name carries the digest of what it was made from);
        # one compiled in memory is not. A callback's loop would only be refused when saved,
        # after seconds of compiling.
        on_disk = loop.__module__ in sys.modules
        _ENTRIES[cls.kernel] = (
            Entry(loop, name=loop.__module__)
            if on_disk and not issubclass(cls, PythonController)
            else loop
        )
    return _ENTRIES[cls.kernel]
