"""Finding a controller by name: built-in, installed plugin, a module, or a file of your own.

A controller name is one of

* a built-in name (``atsmc``, ``smc``, ``atsm``, ``aqcsm``, ``pid``);
* the name of an entry point in the group ``solo_sim.controllers`` of an installed package
  (``[project.entry-points."solo_sim.controllers"] mine = "my_pkg.ctrl:Mine"``);
* ``package.module:Name``, imported;
* ``path/to/file.py:Name``, loaded from that file. A relative path is relative to the current
  folder on the command line and to the scenario file's folder in ``[controller] name``; it is
  made absolute when the scenario is read, so sweep and Dask workers load the same file.

``Name`` is either a compiled controller (a ``Controller`` subclass with a numba kernel) or a
plain Python callback (``controllers/python.py``). Loading is cached per name and process.
"""

import functools
import hashlib
import importlib
import importlib.util
import inspect
import sys
from importlib import metadata
from pathlib import Path

from ..errors import InputError
from .base import Controller
from .python import python_controller

ENTRY_POINT_GROUP = "solo_sim.controllers"


def canonical_name(name: str, base_dir: Path | None = None) -> str:
    """``name`` with a file path made absolute (against ``base_dir`` or the current folder)."""
    path, sep, attr = name.rpartition(":")
    if not sep or not path.endswith(".py"):
        return name
    p = Path(path).expanduser()
    if not p.is_absolute():
        p = (base_dir or Path.cwd()) / p
    return f"{p.resolve()}:{attr}"


# The names of callbacks handed over in memory (solo_sim.simulate): "python:pd_func", then
# "python:pd_func#2" for a second callback of that name.
IN_MEMORY_PREFIX = "python:"


def display_name(name: str) -> str:
    """The name as logs and tables show it: a file's name without its folder; a callback handed
    over in memory by the name the user gave it (``pd_func``; ``pd_func#2`` for a second one)."""
    if name.startswith(IN_MEMORY_PREFIX):
        return name.removeprefix(IN_MEMORY_PREFIX)
    path, sep, attr = name.rpartition(":")
    return f"{Path(path).name}:{attr}" if sep and path.endswith(".py") else name


def entry_points() -> dict[str, metadata.EntryPoint]:
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def load(name: str, builtins: dict[str, type[Controller]], where: str) -> type[Controller]:
    """The controller class called ``name``; any failure is one ``InputError`` line."""
    if name in builtins:
        return builtins[name]
    return _load(name, tuple(sorted(builtins)), where)


@functools.lru_cache(maxsize=64)
def _load(name: str, known: tuple[str, ...], where: str) -> type[Controller]:
    eps = entry_points()
    if name in eps:
        try:
            obj = eps[name].load()
        except Exception as exc:
            raise InputError(
                f"{where}: entry point {name!r} ({eps[name].value}) failed to load: "
                f"{type(exc).__name__}: {_first_line(exc)}"
            ) from None
        return _as_controller(obj, name, f"entry point {eps[name].value}", where)
    module_part, sep, attr = name.rpartition(":")
    if not sep or not attr.isidentifier():
        listed = ", ".join([*known, *sorted(eps)])
        raise InputError(
            f"{where}: unknown controller {name!r} (known: {listed}; or FILE.py:NAME, "
            "package.module:NAME)"
        )
    if module_part.endswith(".py"):
        module, source = _from_file(Path(module_part), where), module_part
    else:
        try:
            module = importlib.import_module(module_part)
        except Exception as exc:
            raise InputError(f"{where}: cannot import {module_part!r}: {type(exc).__name__}: "
                             f"{_first_line(exc)}") from None  # fmt: skip
        source = f"module {module_part}"
    if not hasattr(module, attr):
        raise InputError(f"{where}: {module_part} has no {attr!r}")
    return _as_controller(getattr(module, attr), display_name(name), source, where)


def _from_file(path: Path, where: str):
    if not path.is_file():
        raise InputError(f"{where}: {path}: no such controller file")
    # A name unique to the file, so two files with the same name do not collide.
    digest = hashlib.sha1(str(path.resolve()).encode()).hexdigest()[:12]
    mod_name = f"solo_sim_user_{path.stem}_{digest}"
    if mod_name in sys.modules:
        return sys.modules[mod_name]
    spec = importlib.util.spec_from_file_location(mod_name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[mod_name]
        line = _error_line(exc, path)
        raise InputError(
            f"{where}: {path}{line}: {type(exc).__name__}: {_first_line(exc)}"
        ) from None
    return module


def _as_controller(obj, name: str, source: str, where: str) -> type[Controller]:
    if inspect.isclass(obj) and issubclass(obj, Controller):
        return obj
    if callable(obj):
        try:
            return python_controller(obj, name, source)
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from None
    raise InputError(f"{where}: {name} is a {type(obj).__name__}, not a controller (a "
                     "Controller subclass, a function or a class of callables)")  # fmt: skip


def raised(exc: BaseException, cls: type[Controller]) -> str:
    """``exc``, raised by the controller ``cls``'s own code, as one line: its type, its message's
    first line and, when it came from the file that defines the controller, where
    (``RuntimeError: no table (mine.py line 3)``): the line stands in for the traceback."""
    try:
        source = inspect.getsourcefile(getattr(cls, "target", cls))
    except TypeError:  # an object without a source file (a C extension's)
        source = None
    line = _error_line(exc, Path(source)) if source else ""
    where = f" ({Path(source).name}{line})" if line else ""
    return f"{type(exc).__name__}: {_first_line(exc)}{where}"


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else ""


def _error_line(exc: BaseException, path: Path) -> str:
    """`` line N`` of ``path`` where ``exc`` was raised, if it was raised there."""
    if isinstance(exc, SyntaxError) and exc.lineno:
        return f" line {exc.lineno}"
    tb = exc.__traceback__
    line = ""
    while tb is not None:
        if Path(tb.tb_frame.f_code.co_filename) == path.resolve():
            line = f" line {tb.tb_lineno}"
        tb = tb.tb_next
    return line
