"""Where the packaged model and scenario files are, in a source checkout or an installed wheel."""

import difflib
import os
import tomllib
from pathlib import Path

from .errors import ScenarioError

_PACKAGE = Path(__file__).resolve().parent


def _data_dir(name: str) -> Path:
    # A wheel carries models/ and scenarios/ inside the package; a source checkout (editable
    # install) has them at the repository root.
    inside = _PACKAGE / name
    return inside if inside.is_dir() else _PACKAGE.parent.parent / name


def models_dir() -> Path:
    return _data_dir("models")


def scenarios_dir() -> Path:
    return _data_dir("scenarios")


def data_dir() -> Path:
    """The bundled data files (``data/`` in a checkout, ``solo_sim/data`` in a wheel)."""
    return _data_dir("data")


def scene_path() -> Path:
    return models_dir() / "scene.xml"


def solo_dir() -> Path:
    """The bundled Solo's twin folder, ``models/solo/``: ``solo-sim calibrate``'s output on
    log171.bin; the ``solo`` plant reads its ``calibration.toml``."""
    return models_dir() / "solo"


def bundled(kind: str) -> list[str]:
    """The names of the bundled ``scenario`` or ``sweep`` files (a sweep file names a ``base``)."""
    names = []
    for f in sorted(scenarios_dir().glob("*.toml")):
        try:
            is_sweep = "base" in tomllib.loads(f.read_text(encoding="utf-8-sig"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            continue
        if is_sweep == (kind == "sweep"):
            names.append(f.stem)
    return names


def resolve_file(arg: str, kind: str = "scenario") -> Path:
    """The file ``arg`` names: an existing file as given; else, when ``arg`` looks like a name
    (no ``.toml`` suffix, no folder), the bundled scenario or sweep of that name (``nominal``:
    ``scenarios/nominal.toml`` wherever solo-sim is installed). A name that is neither is an
    input error listing the bundled names."""
    path = Path(arg)
    seps = {os.sep, os.altsep} - {None}
    if path.is_file() or arg.endswith(".toml") or any(c in arg for c in seps) or not arg:
        return path
    names = bundled(kind)
    if arg in names:
        return scenarios_dir() / f"{arg}.toml"
    close = difflib.get_close_matches(arg, names, 1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise ScenarioError(
        f"{arg}: no such {kind} file, nor a bundled {kind} "
        f"(bundled: {', '.join(names) or 'none'}){hint}"
    )
