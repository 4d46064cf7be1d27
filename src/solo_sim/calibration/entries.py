"""Calibration entries, calibration.toml (written and read back), atomic writes."""

from __future__ import annotations

import difflib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn

from ..errors import InputError, cut, load_toml, number_problem, range_problem, shown
from .airframe import META_KEYS as AIRFRAME_KEYS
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
    "ahrs_trim_x_rad",
    "ahrs_trim_y_rad",
    "ahrs_trim_z_rad",
    "hover_throttle",
    "motor_time_constant_s",
    "delay_total_s",
    "motor_time_constant_roll_s",
    "motor_time_constant_pitch_s",
    "thrust_slope_roll",
    "thrust_slope_pitch",
    "thrust_slope_yaw",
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
    "flapping_n_m_s_m",
    "turbulence_w20_m_s",
    "battery_open_circuit_v",
    "battery_internal_resistance_ohm",
    "battery_discharge_v_per_mah",
    "battery_current_idle_a",
    "battery_current_coefficient_a_per_n1p5",
    "ekf_accel_bias_x_m_s2",
    "ekf_accel_bias_y_m_s2",
    "gnss_velocity_noise_m_s",
    "gnss_rate_hz",
    "compass_heading_noise_rad",
    "compass_rate_hz",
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
        "# Do not edit by hand: rerun it.",
        "# Each [entry]: value, unit, std (standard error; absent for PARM values), windows_s",
        "# (the log-time windows fitted), method, quality. calibration.md explains every fit.",
        "# The bundled Solo (models/solo/, whose calibration.toml the simulator's solo plant",
        "# reads) is this command's output on data/solo-flight/log171.bin.",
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


_ENTRY_KEYS = ("value", "unit", "std", "windows_s", "method", "quality")
_META_TEXT = ("log_file", "firmware", "generator", *(f"{k}_source" for k in AIRFRAME_KEYS))
_META_KEYS = (*_META_TEXT, "fit_windows_s", "validation_window_s", "holdout_windows_s",
              *AIRFRAME_KEYS)  # fmt: skip


def load_calibration(path: PathLike) -> dict[str, float]:
    """``{entry: value}`` for every entry of a calibration TOML file.

    Every key is checked, with the units and ranges a scenario's ``[plant]`` table has
    (:data:`solo_sim.plant.config.QUANTITIES`): a missing or unreadable file, invalid TOML, an
    unknown entry or key, a missing required entry (:data:`REQUIRED_ENTRIES`), a value of the
    wrong type, not finite, outside its physical range or in another unit, or values that cannot
    go together raise :class:`InputError` naming the file and the key.
    """
    from ..plant.config import QUANTITIES, calibration_problem

    entries = {name: q for name, q in QUANTITIES.items() if q.calibrated}

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: no such calibration file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read calibration file ({exc})") from None
    doc = load_toml(text, str(path))

    def fail(key: str, why: str) -> NoReturn:
        raise InputError(f"{path}: {key}: {why}")

    out: dict[str, float] = {}
    for name, table in doc.items():
        if not isinstance(table, dict):
            fail(cut(name), f"expected a table, got {shown(table)}")
        if name == "meta":
            _check_meta(table, fail)
            continue
        q = entries.get(name)
        if q is None:
            close = difflib.get_close_matches(name, sorted(set(entries) - set(doc)), 1)
            fail(cut(name), "unknown entry" + (f" (did you mean {close[0]!r}?)" if close else ""))
        _check_keys(table, _ENTRY_KEYS, name, fail)
        if "value" not in table:
            fail(f"{name}.value", "missing")
        if (problem := range_problem(table["value"], q.lo, q.hi, q.lo_open)) is not None:
            fail(f"{name}.value", problem)
        if "unit" in table and table["unit"] != q.unit:
            fail(f"{name}.unit", f"must be {q.unit!r} (the unit the simulator reads), got "
                 f"{shown(table['unit'])}")  # fmt: skip
        if "std" in table and (problem := _non_negative_problem(table["std"])):
            fail(f"{name}.std", problem)
        _check_windows(table.get("windows_s", []), f"{name}.windows_s", fail)
        for key in ("method", "quality"):
            if key in table and not isinstance(table[key], str):
                fail(f"{name}.{key}", f"expected a string, got {shown(table[key])}")
        out[name] = float(table["value"])
    for name in REQUIRED_ENTRIES:
        if name not in out:
            fail(name, "missing entry")
    if (clash := calibration_problem(out)) is not None:
        fail(f"{clash[0]}.value", clash[1])
    return out


def _check_keys(table: dict[str, Any], known: tuple[str, ...], name: str, fail) -> None:
    for key in table:
        if key not in known:
            close = difflib.get_close_matches(key, known, 1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            fail(f"{name}.{cut(key)}", f"unknown key{hint}")


def _check_meta(meta: dict[str, Any], fail) -> None:
    _check_keys(meta, _META_KEYS, "meta", fail)
    for key in _META_TEXT:
        if key in meta and not isinstance(meta[key], str):
            fail(f"meta.{key}", f"expected a string, got {shown(meta[key])}")
    _check_windows(meta.get("fit_windows_s", []), "meta.fit_windows_s", fail)
    if meta.get("validation_window_s", []) != []:  # [] or absent: nothing held out
        _check_windows([meta["validation_window_s"]], "meta.validation_window_s", fail)
    _check_windows(meta.get("holdout_windows_s", []), "meta.holdout_windows_s", fail)
    for key, hi in (("mass_kg", 100.0), ("arm_m", 5.0), ("yaw_coefficient_m", 1.0),
                    ("rotor_inertia_kg_m2", 1.0), ("hover_rotor_speed_rad_s", 1e5)):  # fmt: skip
        if key in meta and (problem := range_problem(meta[key], 0.0, hi, True)):
            fail(f"meta.{key}", problem)
    moments = meta.get("inertia_kg_m2", [1.0, 1.0, 1.0])
    if not (isinstance(moments, list) and len(moments) == 3
            and all(range_problem(x, 0.0, 100.0, True) is None for x in moments)):  # fmt: skip
        fail("meta.inertia_kg_m2", f"expected three moments in kg m^2, got {shown(moments)}")


def _check_windows(windows: Any, key: str, fail) -> None:
    """Log-time windows: a list of [start_s, end_s], finite, 0 <= start < end."""
    if not isinstance(windows, list):
        fail(key, f"expected a list of [start_s, end_s], got {shown(windows)}")
    for w in windows:
        if not isinstance(w, list) or len(w) != 2:
            fail(key, f"expected [start_s, end_s], got {shown(w)}")
        for t in w:
            if (problem := _non_negative_problem(t)) is not None:
                fail(key, problem)
        if w[0] >= w[1]:
            fail(key, f"a window's start must be before its end, got {shown(w)}")


def _non_negative_problem(value: Any) -> str | None:
    if (problem := number_problem(value)) is not None:
        return problem
    return f"must be >= 0, got {value:g}" if value < 0 else None
