"""``solo-sim calibrate`` on an ArduCopter 4.x log: its windows, the fits that can run on it,
and one line for each that cannot.

A 4.x log is read through :mod:`.compat` as 3.3's records. Its windows are ``--fit`` (the hover
window first, then the excitation windows) and ``--holdout``, else the rule of :mod:`.segments`
(from its own EV, MODE and IMU records). Which fits run is decided per fit, by what it rests on:

- the PARM values, the thrust scale and the drag and wind fit read records 4.x logs as 3.3 did
  (at other rates, which they do not assume): they run;
- the rate response runs with 4.x's own rate PID and mixer (X or +) in its loop
  (:mod:`.rate_response4x`), on the excitation windows, with the thrust fit's F_ref;
- the others rest on what 4.x logs do not hold or on 3.3's firmware, and :data:`NOT_ON_4X`
  says why, in the report and on the console.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from typing import Any

from ..errors import InputError
from ..resources import solo_dir
from .airframe import META_KEYS as AIRFRAME_KEYS
from .airframe import Airframe
from .compat import SOURCE_4X
from .drag import fit_drag
from .entries import REQUIRED_ENTRIES, Calibration, Entry, _order
from .parameters import param_entries
from .progress import stage
from .rate_response4x import SOLO, fit_rate_4x
from .thrust import ThrustModel, fit_thrust
from .windows import PathLike, Records, Windows

# The fits that do not run on a 4.x log, and why (one line each).
NOT_ON_4X: dict[str, str] = {
    "actuation lag and effectiveness": (
        "it differentiates the gyro against the motors at 50 Hz; 4.x logs RCOU at 10 Hz "
        "(Copter::ten_hz_logging_loop), whatever LOG_BITMASK says"
    ),
    "flapping and turbulence": (
        "they take the motors' torques from RCOU through the thrust model (10 Hz on 4.x) and "
        "the airspeed from EKF1's velocity, which 4.x does not log"
    ),
    "battery": (
        "it needs the current on the ground before arming, which 4.x logs only with "
        "LOG_DISARMED; and SITL's battery is its own stand-in, not the plant's"
    ),
    "sensor noise": (
        "its model of the logged gyro is log171's: 50 Hz snapshots of IMU3 after a 1 kHz "
        "Butterworth in a calm hover window, which --fit does not name"
    ),
    "navigation sensors": "it needs MAG records (LOG_BITMASK's COMPASS) and 3.3's GPS fields",
}


SOLO_CALIBRATION = solo_dir() / "calibration.toml"


def fit_all_4x(
    records: Records,
    params: Mapping[str, float],
    windows: Windows,
    path: PathLike = "log",
    frame: Airframe = SOLO,
) -> Calibration:
    """The fits that run on a 4.x log (``records`` and ``params`` already in 3.3's names), for
    the airframe ``frame`` (its mass, arm and inertia: what the log cannot give)."""
    for rtype in ("IMU", "IMU2", "IMU3", "RCOU", "CURR", "ATT", "NTUN", "RATE", "MOTB", "BARO"):
        t = records.get(rtype, {}).get("t_s", [])
        logged = SOURCE_4X.get(rtype, rtype)
        if not len(t):
            raise InputError(f"{path}: no {logged} records (calibrate needs them: see LOG_BITMASK)")
        for lo, hi in windows.fit:
            if rtype == "NTUN" and (lo, hi) != windows.loiter:
                continue  # the position controller's velocity: the hover window's drag fit only
            if not any(lo <= x <= hi for x in t):
                raise InputError(f"{path}: no {logged} records in the fit window {lo:g}-{hi:g} s")
    e = param_entries(params, path)
    model = ThrustModel.from_params(params)
    stage("thrust scale (hover window)")
    thrust = fit_thrust(records, model, frame.mass_kg, windows)
    f_ref = thrust.entries["rotor_ref_thrust_n"].value
    stage("rotor drag and wind (hover window)")
    parts = [thrust, fit_drag(records, frame.mass_kg, windows)]
    stage("rate response, 4.x's rate PID and mixer in the loop (excitation windows)")
    parts.append(fit_rate_4x(records, params, f_ref, windows, frame))
    detail: dict[str, Any] = {"model": model, "mass_kg": frame.mass_kg}
    for p in parts:
        e.update(p.entries)
        detail.update(p.detail)
    return Calibration(dict(sorted(e.items(), key=lambda kv: _order(kv[0]))), detail)


def completed(cal: Calibration, frame: Airframe) -> Calibration:
    """``cal`` with every entry the simulator needs (:data:`.entries.REQUIRED_ENTRIES`): the
    inertia from the airframe (its source named), each other entry a 4.x log does not give the
    Solo's own (models/solo/calibration.toml), its method saying so and which fits did not run,
    its quality "assumed". The twin can then fly; what it flies on is in the file."""
    solo = tomllib.loads(SOLO_CALIBRATION.read_text(encoding="utf-8"))
    why = "; ".join(NOT_ON_4X)
    out = dict(cal.entries)
    for k, axis in enumerate("xyz"):
        name = f"inertia_{axis}{axis}_kg_m2"
        if name not in out:
            out[name] = Entry(frame.inertia_kg_m2[k], "kg m^2",
                              f"input, not a fit: {frame.sources['inertia_kg_m2']}",
                              "what a log cannot give")  # fmt: skip
    for name in REQUIRED_ENTRIES:
        if name in out:
            continue
        e = solo[name]
        out[name] = Entry(e["value"], e["unit"], f"not identified from this log (not run on a "
                          f"4.x log: {why}): the Solo's, models/solo/calibration.toml",
                          "assumed")  # fmt: skip
    return Calibration(dict(sorted(out.items(), key=lambda kv: _order(kv[0]))), cal.detail)


def report_4x(cal: Calibration, meta: Mapping[str, Any], log_path: PathLike) -> str:
    """calibration.md for a 4.x log: the windows, the airframe's numbers with their sources,
    every entry, and the fits that did not run (:data:`NOT_ON_4X`)."""
    w = meta["fit_windows_s"]
    lines = [
        f"# Calibration from `{meta['log_file']}` (ArduCopter 4.x)",
        "",
        f"Produced by `solo-sim calibrate {log_path}`; firmware `{meta['firmware']}`. Read "
        "through `calibration/compat.py` (4.x records and parameter names as 3.3's).",
        "",
        f"- Hover (Loiter) window: {w[0][0]:g}-{w[0][1]:g} s; excitation (ACRO) windows: "
        + ", ".join(f"{a:g}-{b:g} s" for a, b in w[1:])
        + ". Held out (fitted by nothing, for `solo-sim validate`): "
        + (", ".join(f"{lo:g}-{hi:g} s" for lo, hi in meta["holdout_windows_s"]) or "none")
        + ".",
        "- Inputs, not fits (what a log cannot give): "
        + "; ".join(f"{k} = {meta[k]} ({meta[k + '_source']})" for k in AIRFRAME_KEYS)
        + ".",
        "",
        "| entry | value ± std | unit | quality |",
        "|---|---|---|---|",
    ]
    for name, en in cal.entries.items():
        lines.append(f"| `{name}` | {_pm(en)} | {en.unit} | {en.quality} |")
    lines += ["", "## Not run on a 4.x log", ""]
    lines += [f"- **{k}**: {why}." for k, why in NOT_ON_4X.items()]
    return "\n".join(lines) + "\n"


def _pm(en: Entry) -> str:
    return f"{en.value:.4g}" if en.std is None else f"{en.value:.4g} ± {en.std:.2g}"
