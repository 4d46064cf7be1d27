"""Which airframe a log flew, and whether ``calibrate`` can make a plant of it.

Supported: Quad X and Quad + in ArduCopter's own motor order (libraries/AP_Motors/
AP_MotorsMatrix.cpp, setup_quad_matrix). ArduCopter 4.x names the frame with FRAME_CLASS (1 quad)
and FRAME_TYPE (0 plus, 1 X; AP_Motors_Class.h's motor_frame_class and motor_frame_type);
Copter 3.x built one firmware per frame class and named the layout with FRAME (0 plus, 1 X,
2 V, 3 H, 4 V-tail, 5 A-tail, 10 Y6B).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from ..errors import InputError

SUPPORTED = (
    "Quad X (FRAME_CLASS 1, FRAME_TYPE 1; Copter 3.x FRAME 1) and Quad + (FRAME_TYPE 0; FRAME 0)"
)
_CLASSES = {0: "undefined", 1: "quad", 2: "hexa", 3: "octa", 4: "octaquad", 5: "Y6", 6: "heli",
            7: "tri", 8: "single", 9: "coax", 10: "tailsitter", 11: "dual heli",
            12: "dodecahexa", 13: "heli quad", 14: "deca"}  # fmt: skip
_TYPES = {0: "plus", 1: "X", 2: "V", 3: "H", 4: "V-tail", 5: "A-tail", 6: "plus reversed",
          10: "Y6B", 11: "Y6F", 12: "betaflight X", 13: "DJI X", 14: "clockwise X",
          16: "plus without yaw torque", 17: "X without yaw torque", 18: "betaflight X reversed",
          19: "Y4"}  # fmt: skip
_PLANT_FRAME = {0: "plus", 1: "x"}  # the plant's names


def frame_of(params: Mapping[str, float], log_path: Path | str) -> str:
    """The plant's frame (``"x"`` or ``"plus"``) of a log's PARM values; one line naming the
    parameter, what it says and what is supported, for any other airframe."""
    if "FRAME_CLASS" in params or "FRAME_TYPE" in params:
        cls = int(params.get("FRAME_CLASS", 1))
        if cls != 1:
            raise InputError(f"{log_path}: FRAME_CLASS {cls} ({_CLASSES.get(cls, 'unknown')}) "
                             f"is not a quad; calibrate supports {SUPPORTED}")  # fmt: skip
        key = "FRAME_TYPE"
    elif "FRAME" in params:
        key = "FRAME"
    else:
        raise InputError(f"{log_path}: no FRAME_CLASS/FRAME_TYPE or FRAME parameter (is it an "
                         "ArduCopter log with its PARM records?)")  # fmt: skip
    kind = int(params.get(key, 1))
    if kind not in _PLANT_FRAME:
        raise InputError(f"{log_path}: {key} {kind} ({_TYPES.get(kind, 'unknown')}) is not "
                         f"supported; calibrate supports {SUPPORTED}")  # fmt: skip
    return _PLANT_FRAME[kind]
