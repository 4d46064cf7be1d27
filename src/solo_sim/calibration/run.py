"""Everything together: every fit, the validation (for the report only), and the files."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..files import check_out_dir, write_text
from ..params import INERTIA_KG_M2, MASS_KG
from ..validation import flightlog
from . import segments
from .actuation import AXES, _highpass, _lagged_rate_regressor, fit_actuation
from .airframe import ROTOR_KEYS, Airframe
from .battery import _battery_rows, fit_battery
from .compat import RECORD_TYPES_4X, is_4x, params_as_33, records_as_33
from .drag import _drag_rows, fit_drag
from .entries import Calibration, _order, to_toml
from .figures import all_figures
from .flapping import fit_flapping
from .frame import frame_of
from .model_card import model_card
from .navigation import fit_navigation
from .noise import fit_noise
from .parameters import param_entries
from .progress import busy, reporting, stage
from .rate_response import fit_rate
from .rate_response4x import SOLO
from .report import calibration_report
from .run4x import NOT_ON_4X, completed, fit_all_4x, report_4x
from .signals import RATE_IMU, RECORD_TYPES, _accel, _interp_pwm, _pwm, _volt
from .stats import _r2, _rms
from .thrust import ThrustModel, body_torques, fit_thrust
from .turbulence import fit_turbulence
from .twin_xml import vehicle_xml
from .windows import (
    ACRO_WINDOW_S,
    FIT_WINDOWS_S,
    VALIDATION_WINDOW_S,
    PathLike,
    Records,
    Windows,
    validation_samples,
)

GENERATOR = "solo-sim calibrate"


def fit_all(
    records: Records, params: Mapping[str, float], mass_kg: float = MASS_KG, path: PathLike = "log"
) -> Calibration:
    """Every fit on ``records`` (structured as :func:`flightlog.read_records` returns)."""
    e = param_entries(params, path)
    model = ThrustModel.from_params(params)
    for rtype in RECORD_TYPES:
        for w in FIT_WINDOWS_S:
            if rtype == "NTUN" and w == ACRO_WINDOW_S:
                continue  # NTUN is logged in Loiter only; the drag fit uses Loiter only
            cols = records.get(rtype, {})
            t = np.asarray(cols.get("t_s", []))
            if not np.any((t >= w[0]) & (t <= w[1])):
                raise InputError(f"{path}: no {rtype} records in the fit window {w[0]}-{w[1]} s")
    thrust = fit_thrust(records, model, mass_kg)
    f_ref = thrust.entries["rotor_ref_thrust_n"].value
    battery = fit_battery(records, model, f_ref, path)
    # The rate fit's mixer compensates for the battery as the firmware does, with V + I R.
    r_ohm = battery.entries["battery_internal_resistance_ohm"].value
    parts = [
        thrust,
        fit_actuation(records, model, f_ref, params["INS_GYRO_FILTER"]),
        fit_rate(records, params, f_ref, r_ohm),
        fit_noise(records, params["INS_GYRO_FILTER"], params["INS_ACCEL_FILTER"]),
        (drag := fit_drag(records, mass_kg)),
        battery,
        fit_navigation(records),
    ]
    wind_ne = (drag.entries["wind_mean_n_m_s"].value, drag.entries["wind_mean_e_m_s"].value)
    # The moments in the plant's units: its roll and pitch thrust slopes and lags (fit 5) on
    # Table 1's inertia, which is what the solo preset flies.
    rate = parts[2].entries
    slopes = (rate["thrust_slope_roll"].value, rate["thrust_slope_pitch"].value)
    lags = (rate["motor_time_constant_roll_s"].value, rate["motor_time_constant_pitch_s"].value)
    flapping = fit_flapping(records, model, f_ref, wind_ne, mass_kg, torque_scale=slopes)
    k_flap = flapping.entries["flapping_n_m_s_m"].value
    turbulence = fit_turbulence(records, model, f_ref, wind_ne, k_flap, INERTIA_KG_M2[:2],
                                lags, mass_kg, torque_scale=slopes)  # fmt: skip
    parts += [flapping, turbulence]
    detail: dict[str, Any] = {
        "model": model,
        "mass_kg": mass_kg,
        "gyro_filter_hz": params["INS_GYRO_FILTER"],
    }
    for p in parts:
        e.update(p.entries)
        detail.update(p.detail)
    entries = dict(sorted(e.items(), key=lambda kv: _order(kv[0])))
    return Calibration(entries, detail)


def validate(records: Records, cal: Calibration) -> dict[str, dict[str, float]]:
    """R² and RMS of the fitted models on the validation window (data no fit has seen)."""
    seg = validation_samples(records)
    e = {k: v.value for k, v in cal.entries.items()}
    model: ThrustModel = cal.detail["model"]
    m = cal.detail["mass_kg"]
    out: dict[str, dict[str, float]] = {}
    t, acc = _accel(seg)
    shape = model.shape(_interp_pwm(seg, t), _volt(seg, t)[:, None]).sum(axis=-1)
    y = m * -acc[:, 2] * e["accel_z_gravity_scale"]
    fit = e["rotor_ref_thrust_n"] * shape
    out["thrust"] = {"r2": _r2(y, fit), "rms": _rms(y - fit), "bias": float(np.mean(y - fit))}
    cal.detail.setdefault("validation", {})["thrust"] = {"t": t, "y": y, "fit": fit}

    g = seg[RATE_IMU]
    tg = g["t_s"]
    omega = np.stack([g["GyrX"], g["GyrY"], g["GyrZ"]], axis=-1)
    wdot = _highpass((omega[2:] - omega[:-2]) / (tg[2:] - tg[:-2])[:, None], 0)
    tr = seg["RCOU"]["t_s"]
    torque = body_torques(e["rotor_ref_thrust_n"] * model.shape(_pwm(seg), _volt(seg, tr)[:, None]))
    tau_m = np.array([e["motor_time_constant_s"]])
    u = _highpass(_lagged_rate_regressor(tr, torque, tg, tau_m, cal.detail["gyro_filter_hz"]), 1)
    for a, axis in enumerate(AXES):
        pred = e[f"effectiveness_{axis}_rad_s2_per_n_m"] * u[0, :, a]
        out[f"angular_accel_{axis}"] = {"r2": _r2(wdot[:, a], pred), "rms": _rms(wdot[:, a] - pred)}

    td, xd, yd = _drag_rows(seg)
    p = cal.detail["drag"]["p"]
    fd = xd @ p
    out["drag"] = {"r2": _r2(yd, fd), "rms": _rms(yd - fd)}
    cal.detail["validation"]["drag"] = {"t": td, "y": yd.reshape(-1, 2), "fit": fd.reshape(-1, 2)}

    tb, volt, curr, used, t15 = _battery_rows(
        seg, model, e["rotor_ref_thrust_n"], np.array([e["battery_current_sensor_lag_s"]])
    )
    fv = (
        e["battery_open_circuit_v"]
        - e["battery_internal_resistance_ohm"] * curr
        - e["battery_discharge_v_per_mah"] * used
    )
    fi = e["battery_current_idle_a"] + e["battery_current_coefficient_a_per_n1p5"] * t15[0]
    out["battery_voltage"] = {"r2": _r2(volt, fv), "rms": _rms(volt - fv)}
    out["battery_current"] = {"r2": _r2(curr, fi), "rms": _rms(curr - fi)}
    cal.detail["validation"]["battery"] = {
        "t": tb,
        "volt": volt,
        "curr": curr,
        "fit_v": fv,
        "fit_i": fi,
    }
    return out


def calibrate(
    log_path: PathLike,
    out_dir: PathLike,
    progress: Callable[[str], Any] = print,
    out_option: str = "out_dir",
    fit: str | None = None,
    holdout: str | None = None,
    frame: Airframe | None = None,
) -> tuple[Path, Path]:
    """Fit the Solo's plant numbers from ``log_path``; write calibration.toml and .md.

    Returns (toml path, markdown path). Figures go to ``out_dir/figures`` (PNG and SVG). Every
    file is written to a temporary name and renamed, the TOML last. An unreadable or foreign log,
    or an ``out_dir`` that cannot be a writable folder (named as ``out_option`` in the message),
    raises :class:`InputError` with one line naming it, before the fit.

    An ArduCopter 4.x log goes to :mod:`.run4x` (the fits that can run on it; its windows from
    ``fit``, ``--fit START:END,START:END[,...]``, and ``holdout``, ``--holdout START:END``, else
    by the rule of :mod:`.segments`, printed); a 3.3 log is log171's, whose windows are fixed
    (:mod:`.windows`), and ``fit`` and ``holdout`` are refused for it. A log of an airframe the
    plant cannot be (:mod:`.frame`) is refused first. ``frame``: what the log cannot give
    (:mod:`.airframe`: mass, arm, inertia; None: the Solo's Table 1), on 4.x logs only.
    """
    check_out_dir(out_dir, out_option)  # before the fit's 20 s, not after
    start = time.perf_counter()
    with reporting(progress, start):  # the long stages' own lines (.progress), counted from start
        return _calibrate(log_path, Path(out_dir), progress, fit, holdout, frame, start)


def _calibrate(log_path: PathLike, out_dir: Path, progress: Callable[[str], Any],
               fit: str | None, holdout: str | None, frame: Airframe | None,
               start: float) -> tuple[Path, Path]:  # fmt: skip
    progress(f"reading {log_path}")
    version = flightlog.read_version(log_path)
    plant_frame = frame_of(flightlog.read_params(log_path), log_path)
    if is_4x(version):
        return _calibrate_4x(log_path, out_dir, version, fit, holdout, progress, start,
                             frame or SOLO, plant_frame)  # fmt: skip
    if frame is not None and not frame.is_solo:
        given_by = sorted({v for v in frame.sources.values() if v.startswith("--")})
        raise InputError(f"{given_by[0] if given_by else '--mass'}: {log_path} is an ArduCopter "
                         f"3.3 log ({version}), calibrated as log171's Solo (Table 1's "
                         "airframe); --mass, --arm, --inertia, --rotor-inertia and "
                         "--hover-rotor-speed are for 4.x logs")  # fmt: skip
    for option, given in (("--fit", fit), ("--holdout", holdout)):
        if given is not None:
            raise InputError(f"{option}: {log_path} is an ArduCopter 3.3 log ({version}), whose "
                             "fits use log171's windows (calibration/windows.py); "
                             f"{option} is for 4.x logs")  # fmt: skip
    with busy(_reading(RECORD_TYPES), "parsing"):
        records = flightlog.read_records(log_path, RECORD_TYPES)
    params = flightlog.read_params(log_path)
    for rtype in RECORD_TYPES:
        if not records[rtype]:
            raise InputError(f"{log_path}: no {rtype} records (not a Solo flight log?)")
    with busy("fitting on " + ", ".join(f"{a:g}-{b:g} s" for a, b in FIT_WINDOWS_S), "fitting"):
        cal = fit_all(records, params, path=log_path)
    stage(f"validating on {VALIDATION_WINDOW_S[0]:g}-{VALIDATION_WINDOW_S[1]:g} s")
    checks = validate(records, cal)
    out = _prepare(out_dir)
    with busy(f"writing figures to {out / 'figures'}", "drawing"):
        figures = all_figures(cal, out / "figures")
    meta = _meta(log_path, version)
    report = calibration_report(cal, checks, meta, figures, log_path)
    return _write(out, log_path, report, cal, meta, SOLO, plant_frame, progress, start)


def _calibrate_4x(log_path: PathLike, out: Path, version: str, fit: str | None,
                  holdout: str | None, progress: Callable[[str], Any], start: float,
                  frame: Airframe, plant_frame: str) -> tuple[Path, Path]:  # fmt: skip
    windows = _windows_4x(log_path, fit, holdout, progress)
    with busy(_reading(RECORD_TYPES_4X), "parsing"):
        records4 = flightlog.read_records(log_path, RECORD_TYPES_4X)
    params = params_as_33(flightlog.read_params(log_path))
    for key, source in frame.sources.items():
        progress(f"{key} = {getattr(frame, key)} ({source})")
    fitting = ("fitting on " + ", ".join(f"{a:g}-{b:g} s" for a, b in windows.fit)
               + " (ArduCopter 4.x: read as 3.3's records, calibration/compat.py)")  # fmt: skip
    with busy(fitting, "fitting"):
        cal = fit_all_4x(records_as_33(records4), params, windows, log_path, frame)
    for name, why in NOT_ON_4X.items():
        progress(f"not run on a 4.x log: {name}: {why}")
    fitted = set(cal.entries)
    cal = completed(cal, frame)
    progress(f"{len(cal.entries) - len(fitted)} entries a 4.x log does not give are the Solo's "
             "(their method says so), the inertia the airframe's")  # fmt: skip
    meta = {**_meta(log_path, version, windows.fit),
            "holdout_windows_s": [list(w) for w in windows.holdout], **frame.meta()}  # fmt: skip
    del meta["validation_window_s"]  # log171's; a 4.x log's held-out windows are its own
    report = report_4x(cal, meta, log_path)
    return _write(_prepare(out), log_path, report, cal, meta, frame, plant_frame, progress, start)


def _write(out: Path, log_path: PathLike, report: str, cal: Calibration, meta: dict[str, Any],
           frame: Airframe, plant_frame: str, progress: Callable[[str], Any],
           start: float) -> tuple[Path, Path]:  # fmt: skip
    """The folder, either firmware's: calibration.md, calibration.toml, the twin's files
    (vehicle.toml, arducopter.parm, vehicle.xml) and its model card README.md."""
    md = out / "calibration.md"
    write_text(md, report)
    toml = out / "calibration.toml"
    write_text(toml, to_toml(cal.entries, meta, log_path))
    _write_vehicle(out, log_path, frame, plant_frame)
    write_text(out / "vehicle.xml", vehicle_xml(out / "vehicle.toml", Path(log_path).name))
    write_text(out / "README.md", model_card(cal.entries, meta, frame, plant_frame, log_path))
    progress(f"wrote {toml}, {md}, vehicle.toml, vehicle.xml, arducopter.parm and README.md in "
             f"{time.perf_counter() - start:.1f} s")  # fmt: skip
    return toml, md


def _write_vehicle(out: Path, log_path: PathLike, frame: Airframe, plant_frame: str) -> None:
    """``vehicle.toml`` (the twin: the airframe and this calibration, for ``solo-sim sitl
    --vehicle`` and ``run --vehicle``) and ``arducopter.parm`` (the log's own tune for SITL, in
    4.x's names: a 3.3 log's renamed as ``solo.parm`` is) beside the calibration."""
    from ..sitl.params import render, render_4x

    name = Path(log_path).stem
    params = flightlog.read_params(log_path)
    four = is_4x(flightlog.read_version(log_path))
    write_text(out / "arducopter.parm", render_4x(params, name) if four else render(params, name))
    moments = ", ".join(repr(float(x)) for x in frame.inertia_kg_m2)
    write_text(out / "vehicle.toml", "\n".join([
        f"# The twin of the vehicle that flew {Path(log_path).name}: solo-sim calibrate's output.",
        f"# Mass, arm and inertia: {frame.sources['mass_kg']}; {frame.sources['arm_m']}; "
        f"{frame.sources['inertia_kg_m2']}.",
        "# The rotors' inertia and hover speed (the spin-up reaction on yaw): "
        + "; ".join(src if src.startswith("--") else "the Solo's (plant.config.SOLO_ASSUMED)"
                    for src in (frame.sources[k] for k in ROTOR_KEYS)) + ".",
        f'name = "{name}"',
        'arducopter_params = "arducopter.parm"',
        "",
        "[vehicle]",
        f"mass_kg = {frame.mass_kg!r}",
        f"arm_length_m = {frame.arm_m!r}",
        "",
        "[plant]",
        'preset = "solo"',
        'calibration = "calibration.toml"',
        f'frame = "{plant_frame}"',
        f"inertia_kg_m2 = [{moments}]",
        f"rotor_inertia_kg_m2 = {frame.rotor_inertia_kg_m2!r}",
        f"hover_rotor_speed_rad_s = {frame.hover_rotor_speed_rad_s!r}",
        "",
    ]))  # fmt: skip


def _windows_4x(log_path: PathLike, fit: str | None, holdout: str | None,
                progress: Callable[[str], Any]) -> Windows:  # fmt: skip
    """``--fit`` (the hover window first, then one or more excitation windows) and
    ``--holdout`` (the windows no fit reads), else the rule's (:mod:`.segments`), printed."""
    if fit is None:
        with busy("finding the windows from the log's EV, ARM, IMU and MODE records", "parsing"):
            split = segments.split(Path(log_path))
        for line in split.lines():
            progress(line)
        hover, excitation, held = split.hover, split.excitation, split.holdout
    else:
        w = segments.parse_windows(fit, "--fit")
        if len(w) < 2:
            raise InputError("--fit: give the hover window first, then one or more excitation "
                             "windows (START:END,START:END[,...])")  # fmt: skip
        hover, excitation, held = w[0], w[1:], ()
    if holdout is not None:
        held = tuple(sorted(segments.parse_windows(holdout, "--holdout")))
    for lo, hi in held:
        for a, b in (hover, *excitation):
            if a < hi and b > lo:
                raise InputError(f"--holdout: {lo:g}:{hi:g} overlaps the fit window {a:g}:{b:g}; "
                                 "held-out data must not be fitted")  # fmt: skip
    return Windows(hover, excitation, holdout=held)


def _reading(types: tuple[str, ...]) -> str:
    # One parse of every type (flightlog caches it whole): its line comes before, not during.
    return f"parsing the {', '.join(types)} records"


def _meta(log_path: PathLike, version: str, fit_windows: tuple = FIT_WINDOWS_S) -> dict[str, Any]:
    return {
        "log_file": Path(log_path).name,
        "firmware": version,
        "fit_windows_s": [list(w) for w in fit_windows],
        "validation_window_s": list(VALIDATION_WINDOW_S),
        "mass_kg": MASS_KG,
        "generator": GENERATOR,
    }


def _prepare(out: Path) -> Path:
    try:
        (out / "figures").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{out}: cannot create the output folder ({exc.strerror})") from None
    return out
