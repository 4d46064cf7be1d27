"""The twin folder's model card, ``README.md``, in the manner of MuJoCo Menagerie's.

What the vehicle is, every number it flies on with its value, unit, standard error, source and
fit quality, the windows fitted and held out, how to fly it and the licence note. It is made
from the same entries, [meta] and airframe as calibration.toml, not from calibration.md (which
explains each fit); values are shown to 6 significant digits, calibration.toml has them whole.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..validation.flightlog import default_log_path
from .airframe import Airframe
from .entries import Entry
from .windows import PathLike

_FRAMES = {  # ArduCopter's motor order (AP_MotorsMatrix::setup_quad_matrix)
    "x": "Quad X (motor 1 front-right, 2 rear-left, 3 front-left, 4 rear-right)",
    "plus": "Quad + (motor 1 right, 2 left, 3 front, 4 back)",
}
_AIRFRAME_ROWS = (
    ("mass_kg", "mass", "kg"),
    ("arm_m", "arm (centre of mass to each rotor's axis)", "m"),
    ("inertia_kg_m2", "principal inertia Ixx, Iyy, Izz (FRD, about the centre of mass)", "kg m²"),
    ("yaw_coefficient_m", "yaw coefficient c (rotor drag torque per thrust)", "m"),
    ("rotor_inertia_kg_m2", "one rotor's inertia about its shaft (the spin-up reaction)", "kg m²"),
    ("hover_rotor_speed_rad_s", "the rotors' speed at hover", "rad/s"),
)


def model_card(entries: Mapping[str, Entry], meta: Mapping[str, Any], frame: Airframe,
               plant_frame: str, log_path: PathLike) -> str:  # fmt: skip
    """README.md's text for the folder ``calibrate`` wrote from ``log_path``."""
    name, log = Path(log_path).stem, meta["log_file"]
    fitted = {k: e for k, e in entries.items() if _kind(e) == "fitted"}
    parm = {k: e for k, e in entries.items() if _kind(e) == "parm"}
    assumed = {k: e for k, e in entries.items() if _kind(e) == "assumed"}
    # A 4.x log's held-out windows are its own (calibration/segments.py); log171's is fixed.
    held = meta.get("holdout_windows_s", [meta.get("validation_window_s") or []])
    held = [w for w in held if w]
    held_text = (
        f"{', '.join(_window(w) for w in held)}; no fit reads them: they are for "
        "`solo-sim validate`."
        if held
        else "none."
    )
    lines = [
        f"# `{name}`: solo-sim's twin of the vehicle that flew `{log}`",
        "",
        f"An ArduCopter quadrotor, frame {_FRAMES[plant_frame]}, as solo-sim's `solo` plant, "
        f"identified from its DataFlash log `{log}` (firmware `{meta['firmware']}`) by "
        f"`solo-sim calibrate {log_path}`. Generated with the files beside it: do not edit by "
        "hand, rerun the command.",
        "",
        "| file | what it is |",
        "|---|---|",
        "| `vehicle.toml` | what `--vehicle` flies: the mass and arm, and the `solo` plant with "
        "this calibration, frame and inertia |",
        "| `vehicle.xml` | the MJCF (MuJoCo ≥ 4.0): a scene with the free body `base_link` of "
        "this mass, inertia and arm, four actuators `thrust1..4` (N, each clamped to [0, "
        "`rotor_ref_thrust_n`]) and a `hover` keyframe at m g / 4 per rotor; MuJoCo writes 6 "
        "significant digits |",
        "| `calibration.toml` | every number below in full, with its method and quality |",
        "| `calibration.md` | how each number was fitted (its figures, where it has them, in "
        "`figures/`) |",
        "| `arducopter.parm` | the log's own parameters for ArduCopter SITL, in 4.x's names |",
        "",
        "## Windows (log time, s)",
        "",
        "- Fitted: " + ", ".join(_window(w) for w in meta["fit_windows_s"]) + ".",
        f"- Held out: {held_text}",
        "",
        "## The airframe (what a log cannot give)",
        "",
        "| quantity | value | unit | source |",
        "|---|---|---|---|",
    ]
    for key, what, unit in _AIRFRAME_ROWS:
        value = getattr(frame, key)
        shown = ", ".join(map(_num, value)) if isinstance(value, tuple) else _num(value)
        lines.append(f"| {what} | {shown} | {unit} | {_cell(frame.sources[key])} |")
    lines += [
        "",
        f"## Fitted from the log, or derived from the airframe ({len(fitted)})",
        "",
        "Standard errors (std) and windows as calibration.toml gives them.",
        "",
        "| entry | value | unit | std | fitted on (s) | method | quality |",
        "|---|---|---|---|---|---|---|",
    ]
    for k, e in fitted.items():
        std = "" if e.std is None else f"{e.std:.2g}"
        on = ", ".join(_window(w) for w in e.windows_s)
        lines.append(f"| `{k}` | {_num(e.value)} | {e.unit} | {std} | {on} | {_cell(e.method)} "
                     f"| {_cell(e.quality)} |")  # fmt: skip
    lines += [
        "",
        f"## Read from the log's parameters ({len(parm)})",
        "",
        "| entry | value | unit | parameter |",
        "|---|---|---|---|",
    ]
    lines += [f"| `{k}` | {_num(e.value)} | {e.unit} | {_cell(e.method.removeprefix('PARM '))} |"
              for k, e in parm.items()]  # fmt: skip
    if assumed:
        lines += ["", f"## Not identified from this log ({len(assumed)}; quality: assumed)", ""]
        for method in dict.fromkeys(e.method for e in assumed.values()):
            lines += [f"{method}:", ""]
        lines += ["| entry | value | unit |", "|---|---|---|"]
        lines += [f"| `{k}` | {_num(e.value)} | {e.unit} |" for k, e in assumed.items()]
    lines += [
        "",
        "## Use",
        "",
        "DIR is this folder.",
        "",
        "```",
        "solo-sim run nominal --vehicle DIR                  # any scenario, controller or sweep",
        f"solo-sim validate {log_path} --vehicle DIR --out DIR/validation",
        "solo-sim sitl --vehicle DIR/vehicle.toml --arducopter PATH/arducopter",
        "```",
        "",
        '`vehicle.xml` loads in MuJoCo alone: `mujoco.MjModel.from_xml_path("DIR/vehicle.xml")`.',
        "",
        "## Licence",
        "",
        f"The numbers here are derived from `{log}`, whose licence is its owner's: "
        + _log_licence(log_path)
        + " `vehicle.xml` is solo-sim's `models/scene.xml` and `solo_quad.xml` with these numbers "
        "put in (Apache License 2.0, as solo-sim).",
        "",
    ]
    return "\n".join(lines)


def _kind(e: Entry) -> str:
    """``parm`` (a logged parameter), ``assumed`` (not identified from this log) or ``fitted``
    (fitted from the log's records, or derived from an input: its method says which)."""
    if e.method.startswith("PARM "):
        return "parm"
    return "assumed" if e.quality == "assumed" else "fitted"


def _log_licence(log_path: PathLike) -> str:
    if Path(log_path).resolve() == default_log_path().resolve():
        return ("the bundled log171.bin is CC BY-SA 3.0 (`data/solo-flight/README.md`); this "
                "folder holds numbers fitted from it, not the log.")  # fmt: skip
    return "say under which licence you share them, if you share this folder."


def _window(w: Any) -> str:
    return f"{w[0]:g}-{w[1]:g}"


def _num(v: float) -> str:
    return f"{v:.6g}"


def _cell(text: str) -> str:
    """``text`` in a Markdown table cell: a ``|`` would end the cell."""
    return text.replace("|", "\\|")
