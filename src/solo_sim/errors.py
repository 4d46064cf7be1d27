"""The exception hierarchy; the command line maps each class to an exit status.

``InputError`` and its subclasses are the user's mistakes (exit 2): their message is one line
that names the file and the key. ``RunFailed`` is a simulation that diverged or failed (exit 1).
The helpers below keep that line one short printable line whatever the input holds.

Every exception solo-sim raises on purpose is reachable from here (and from ``solo_sim``), as mink
gathers its own: the four base classes are defined here, the others where they are raised and
re-exported by name (``FOLDER_ERRORS``), loaded on first use so that importing this module stays
free of MuJoCo and numba. A test walks the package and fails on a ``SoloSimError`` subclass that
is missing from this list.
"""

import math
import os
import reprlib
import sys
import tomllib
from pathlib import Path
from typing import Any

MAX_NESTING = 64  # arrays and tables; no scenario or sweep key needs more than a few levels
_NESTS = (dict, list)  # what tomllib makes tables and arrays of


class SoloSimError(Exception):
    """Base class of every error solo-sim raises on purpose."""

    exit_code = 1

    def __init__(self, message: str) -> None:
        # Keys, values, names and paths from the user are interpolated into messages: escaping
        # here keeps every message one printable line, whichever code raised it.
        super().__init__(printable(message))


class InputError(SoloSimError):
    """Bad input from the user: a file, a key, a value or a command-line option."""

    exit_code = 2


class ScenarioError(InputError):
    """A scenario file that is missing, unreadable, or holds an unknown key or a bad value."""


class UnphysicalVehicleError(InputError):
    """A vehicle perturbation that would leave a body no real object could be."""


class ActionError(InputError, ValueError):
    """An action a Gymnasium environment cannot take: not numbers, the wrong shape, or not
    finite (a ValueError too, as Gymnasium's own checks raise)."""


class RunFailed(SoloSimError):
    """A run that diverged or could not finish."""

    exit_code = 1


# Each folder's own exceptions, by the module that defines them (``from solo_sim.errors import
# ControllerError`` imports ``solo_sim.controllers.python`` then, not before).
FOLDER_ERRORS = {
    "ControllerError": "controllers.python",  # RunFailed: a controller raised or returned junk
    "RenderUnavailable": "render",  # InputError: no offscreen OpenGL for --video
    "Interrupted": "runner",  # Ctrl-C or SIGTERM during a run; the partial log is kept
    "SweepInterrupted": "sweep",  # the same during a sweep; --resume finishes it
    "OutputError": "files",  # an output file could not be written
    "LogWriteError": "logging.mcap_log",  # the MCAP log could not be written
    "LogBusyError": "logging.mcap_log",  # another writer holds the log's name
    "SitlError": "sitl.bridge",  # the SITL flight could not go on
}


def __getattr__(name: str):
    import importlib

    if name in FOLDER_ERRORS:
        value = getattr(importlib.import_module(f"solo_sim.{FOLDER_ERRORS[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'solo_sim.errors' has no attribute {name!r}")


def printable(s: str) -> str:
    """``s`` with each non-printable character (newlines, tabs, escape codes, other control and
    format characters) written as repr writes it (``\\n``, ``\\x1b``, ``\\u2028``), so a key or
    value from a file cannot break a one-line message or drive the terminal; printable Unicode
    (飞行器) is kept as it is."""
    if s.isprintable():
        return s
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in s)


def cut(s: str, limit: int = 40) -> str:
    """``s``, or its start and end around ``...`` when it is longer than ``limit`` characters
    (a key from a file is named in a message, and a key can be any length)."""
    if len(s) <= limit:
        return s
    half = (limit - 3) // 2
    return f"{s[:half]}...{s[-half:]}"


_SHORT = reprlib.Repr()
_SHORT.maxlevel, _SHORT.maxlist, _SHORT.maxdict = 3, 6, 4
_SHORT.maxstring, _SHORT.maxlong, _SHORT.maxother = 40, 24, 40


def shown(value: Any) -> str:
    """A value from a file as a message shows it: its repr, cut short (reprlib's ``...``) so a
    400,000-element list, a 4,000-digit integer or an array nested 300 deep stays one short
    line, and printable (strings and keys are repr'd)."""
    try:
        return _SHORT.repr(value)
    except ValueError:  # an integer past Python's int max-str-digits has no decimal repr
        return f"an integer of more than {sys.get_int_max_str_digits()} digits"


def number_problem(value: Any) -> str | None:
    """Why ``value`` is not a finite number, as the tail of a message; None when it is one.

    An integer is a number only where a float can hold it: TOML integers have no size limit,
    and ``float(10**400)`` raises OverflowError."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return f"expected a number, got {shown(value)}"
    if isinstance(value, int):
        try:
            float(value)
        except OverflowError:
            sign = "-" if value < 0 else ""
            size = f"about {sign}1e{int(math.log10(abs(value)))}"
            return f"must be a finite number, got an integer past the float range ({size})"
        return None
    if not math.isfinite(value):
        return f"must be finite, got {shown(value)}"
    return None


def range_problem(value: Any, lo: float, hi: float, lo_open: bool = False) -> str | None:
    """Why ``value`` is not a finite number in [lo, hi] ((lo, hi] with ``lo_open``), as the tail
    of a message; None when it is one."""
    if (problem := number_problem(value)) is not None:
        return problem
    v = float(value)
    if not (lo < v if lo_open else lo <= v) or v > hi:
        lo_s = f"> {lo:g}" if lo_open else f">= {lo:g}"
        return f"must be {lo_s} and <= {hi:g}, got {v:g}"
    return None


def checked_path(value: Any, name: str) -> Path:
    """``value`` as a Path; anything but a string or a path-like is one ``InputError`` line
    naming ``name`` (an API argument: ``out_dir``)."""
    if not isinstance(value, str | os.PathLike):
        raise InputError(f"{name}: expected a path (str or pathlib.Path), got {shown(value)}")
    return Path(value)


def read_input_text(path: Path, kind: str, error: type[InputError] = InputError,
                    where: str | None = None, encoding: str = "utf-8-sig") -> str:  # fmt: skip
    """The text of a user's ``kind`` file (``"scenario"``, ``"sweep"``, ...), or one line:
    ``WHERE: no such KIND file`` / ``WHERE: cannot read the KIND file: WHY`` (``where``: the
    path unless given, e.g. with the option that named it)."""
    where = str(path) if where is None else where
    try:
        return path.read_text(encoding=encoding)
    except FileNotFoundError:
        raise error(f"{where}: no such {kind} file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{where}: cannot read the {kind} file: {exc}") from None
    except ValueError as exc:  # a path from a file's string: "embedded null byte"
        raise error(f"{where}: cannot read the {kind} file: {exc}") from None


def load_toml(text: str, where: str, error: type[InputError] = InputError) -> dict[str, Any]:
    """``tomllib.loads(text)``, every way it can fail raised as one ``error`` line starting with
    ``where``; the data it returns is nested at most ``MAX_NESTING`` deep, so code that walks it
    (``copy.deepcopy``, repr) cannot exhaust the stack."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{where}: not valid TOML: {exc}") from None
    except ValueError:  # past int max-str-digits: tomllib lets int()'s ValueError through
        digits = sys.get_int_max_str_digits()
        raise error(f"{where}: not valid TOML: an integer has more than {digits} digits") from None
    except RecursionError:
        raise error(f"{where}: not valid TOML: arrays or inline tables nested too deeply") from None
    if (path := _too_deep(data)) is not None:
        raise error(f"{where}: {path}: nested more than {MAX_NESTING} levels deep")
    return data


def _too_deep(data: dict[str, Any]) -> str | None:
    """The tables down to a value nested more than ``MAX_NESTING`` deep, as a dotted key (at
    most three, then "..."); None when there is none."""
    # Level by level, not recursively (the check must not need the stack it protects), and in
    # comprehensions: a file can hold 400,000 step pairs. Keys are collected only on failure.
    level: list[Any] = [data]
    for _ in range(MAX_NESTING + 1):
        level = [v for n in level for v in (n.values() if type(n) is dict else n)
                 if type(v) in _NESTS]  # fmt: skip
        if not level:
            return None
    paths: list[tuple[Any, tuple[str, ...]]] = [(data, ())]
    for _ in range(MAX_NESTING + 1):
        paths = [(v, (*keys, k) if type(n) is dict else keys) for n, keys in paths
                 for k, v in (n.items() if type(n) is dict else enumerate(n))
                 if type(v) in _NESTS]  # fmt: skip
    keys = paths[0][1]
    return ".".join([*keys[:3], "..."] if len(keys) > 3 else keys)
