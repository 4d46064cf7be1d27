"""Calibration entries, calibration.toml (written and read back), atomic writes."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import InputError, load_toml, number_problem
from .windows import PathLike, Window

# The entries the simulator reads: load_calibration requires every one of them.
REQUIRED_ENTRIES = (
    "rotor_ref_thrust_n",
    "hover_thrust_per_rotor_n",
    "hover_pwm_us",
    "max_thrust_per_rotor_n",
    "pwm_min_us",
    "pwm_max_us",
    "thrust_expo",
    "thrust_max_fraction",
    "battery_v_max",
    "battery_v_min",
    "hover_throttle",
    "motor_time_constant_s",
    "delay_total_s",
    "effectiveness_roll_rad_s2_per_n_m",
    "effectiveness_pitch_rad_s2_per_n_m",
    "effectiveness_yaw_rad_s2_per_n_m",
    "inertia_xx_kg_m2",
    "inertia_yy_kg_m2",
    "inertia_zz_kg_m2",
    "gyro_noise_density_rad_s_rthz",
    "accel_noise_density_m_s2_rthz",
    "rotor_drag_n_s_m",
    "wind_mean_n_m_s",
    "wind_mean_e_m_s",
    "accel_bias_x_m_s2",
    "accel_bias_y_m_s2",
    "wind_residual_accel_m_s2",
    "battery_open_circuit_v",
    "battery_internal_resistance_ohm",
    "battery_discharge_v_per_mah",
    "battery_current_idle_a",
    "battery_current_coefficient_a_per_n1p5",
)


@dataclass(frozen=True)
class Entry:
    """One number of calibration.toml. ``std`` is its standard error (None: a PARM value)."""

    value: float
    unit: str
    method: str
    quality: str
    std: float | None = None
    windows_s: tuple[Window, ...] = ()

    def __post_init__(self) -> None:  # plain floats, whatever numpy scalar was passed
        object.__setattr__(self, "value", float(self.value))
        if self.std is not None:
            object.__setattr__(self, "std", float(self.std))


@dataclass
class Calibration:
    """All entries, plus what the report and its figures need (arrays; not compared)."""

    entries: dict[str, Entry]
    detail: dict[str, Any] = field(default_factory=dict)


def _order(name: str) -> int:
    return REQUIRED_ENTRIES.index(name) if name in REQUIRED_ENTRIES else len(REQUIRED_ENTRIES)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float | int):
        v = float(v)
        if not math.isfinite(v):
            raise ValueError(f"non-finite value {v} cannot be written")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def to_toml(entries: Mapping[str, Entry], meta: Mapping[str, Any], log_path: PathLike) -> str:
    """calibration.toml's text: a header comment, [meta], then one table per entry."""
    lines = [
        f"# Produced by `solo-sim calibrate {log_path}` (solo_sim.calibration.calibrate).",
        "# Do not edit by hand: rerun it and copy its calibration.toml over this file.",
        "# Each [entry]: value, unit, std (standard error; absent for PARM values), windows_s",
        "# (the log-time windows fitted), method, quality. calibration.md explains every fit.",
        "# models/solo_calibration.toml is a copy of this file; the simulator's solo plant",
        "# reads it.",
        "",
        "[meta]",
    ]
    lines += [f"{k} = {_toml_value(v)}" for k, v in meta.items()]
    for name, en in entries.items():
        lines += [
            "",
            f"[{name}]",
            f"value = {_toml_value(en.value)}",
            f"unit = {_toml_value(en.unit)}",
        ]
        if en.std is not None:
            lines.append(f"std = {_toml_value(en.std)}")
        lines.append(f"windows_s = {_toml_value([list(w) for w in en.windows_s])}")
        lines.append(f"method = {_toml_value(en.method)}")
        lines.append(f"quality = {_toml_value(en.quality)}")
    return "\n".join(lines) + "\n"


def load_calibration(path: PathLike) -> dict[str, float]:
    """``{entry: value}`` for every entry of a calibration TOML file.

    A missing or unreadable file, invalid TOML, a missing required entry (:data:`REQUIRED_ENTRIES`)
    or a value that is not a finite number raises :class:`InputError` naming the file and key.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: no such calibration file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read calibration file ({exc})") from None
    doc = load_toml(text, str(path))
    out: dict[str, float] = {}
    for name, table in doc.items():
        if name == "meta":
            continue
        if not isinstance(table, dict) or "value" not in table:
            raise InputError(f"{path}: [{name}] has no value")
        v = table["value"]
        if (problem := number_problem(v)) is not None:
            raise InputError(f"{path}: [{name}] value: {problem}")
        out[name] = float(v)
    for name in REQUIRED_ENTRIES:
        if name not in out:
            raise InputError(f"{path}: missing entry [{name}]")
    return out
