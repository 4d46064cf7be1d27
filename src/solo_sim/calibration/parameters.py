"""Fit 2: the thrust-curve and battery parameters, straight from the log's PARM records."""

from __future__ import annotations

from collections.abc import Mapping

from ..errors import InputError
from .entries import Entry, _order
from .thrust import ThrustModel
from .windows import PathLike

_PARM_ENTRIES = (
    # name, unit, parameter(s), how
    ("pwm_max_us", "us", "RC3_MAX", "RC3_MAX"),
    ("thrust_expo", "1", "MOT_THST_EXPO", "MOT_THST_EXPO"),
    ("thrust_max_fraction", "1", "MOT_THST_MAX", "MOT_THST_MAX"),
    ("battery_v_max", "V", "MOT_THST_BAT_MAX", "MOT_THST_BAT_MAX"),
    ("battery_v_min", "V", "MOT_THST_BAT_MIN", "MOT_THST_BAT_MIN"),
    # Subtracted from the EKF's Euler angles before the controller and ATT see them
    # (NavEKF::getEulerAngles): plant/estimator.py.
    ("ahrs_trim_x_rad", "rad", "AHRS_TRIM_X", "AHRS_TRIM_X"),
    ("ahrs_trim_y_rad", "rad", "AHRS_TRIM_Y", "AHRS_TRIM_Y"),
    ("ahrs_trim_z_rad", "rad", "AHRS_TRIM_Z", "AHRS_TRIM_Z"),
)


def param_entries(params: Mapping[str, float], path: PathLike = "log") -> dict[str, Entry]:
    """The thrust-curve and battery parameters, straight from the log's PARM records."""
    need = (
        "RC3_MIN",
        "RC3_MAX",
        "THR_MIN",
        "THR_MID",
        "MOT_THST_EXPO",
        "MOT_THST_MAX",
        "MOT_THST_BAT_MAX",
        "MOT_THST_BAT_MIN",
        "INS_GYRO_FILTER",
        "INS_ACCEL_FILTER",
        "AHRS_TRIM_X",
        "AHRS_TRIM_Y",
        "AHRS_TRIM_Z",
    )
    missing = [p for p in need if p not in params]
    if missing:
        raise InputError(f"{path}: no PARM record for {', '.join(missing)}")
    model = ThrustModel.from_params(params)
    q = "logged parameter"
    e = {
        "pwm_min_us": Entry(
            model.pwm_min_us,
            "us",
            "PARM RC3_MIN + THR_MIN (RC3_MAX - RC3_MIN) / 1000",
            f"{q}s RC3_MIN {params['RC3_MIN']:g}, THR_MIN {params['THR_MIN']:g}",
        )
    }
    for name, unit, parm, _ in _PARM_ENTRIES:
        e[name] = Entry(params[parm], unit, f"PARM {parm}", q)
    e["hover_throttle"] = Entry(params["THR_MID"] / 1000.0, "1", "PARM THR_MID / 1000", q)
    return dict(sorted(e.items(), key=lambda kv: _order(kv[0])))
