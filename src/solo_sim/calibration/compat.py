"""ArduCopter 4.x logs read as the 3.3 records and parameters the fits were written for.

The fits read ArduCopter 3.3's record and field names (log171.bin); 4.x logs differ, and this is
the one place that knows how:

- time: TimeUS (µs) for TimeMS; ``flightlog.read_records`` already gives both as ``t_s``;
- IMU: one record type with an instance field ``I`` for 3.3's IMU, IMU2, IMU3. Instance 0 is
  4.x's primary gyro, the one its rate loop uses (AP_InertialSensor::get_gyro), so it stands for
  IMU3 (3.3's rate-loop IMU, :data:`.signals.RATE_IMU`) and for IMU; instance 1 is IMU2;
- RCOU: C1..C14 for Ch1..Ch14;
- CURR: BAT, in volts, amperes and mAh, for CURR's centivolts, centiamperes and mAh;
- NTUN (VelX, VelY, cm/s): the position controller's velocity estimate, PSCN.VN and PSCE.VE
  (m/s, 10 Hz in the modes with a position controller, as 3.3's NTUN);
- ATT and RATE keep their names and units (degrees, degrees per second);
- PARM: 4.x names back to 3.3's through ``sitl/params.py``'s renames (the inverse of the map that
  wrote ``solo.parm``), e.g. MOT_PWM_MIN for RC3_MIN, MOT_SPIN_MIN x 1000 for THR_MIN.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..sitl.params import TRANSLATION
from .windows import Records

# The record types a 4.x log is read from.
RECORD_TYPES_4X = ("IMU", "RCOU", "BAT", "ATT", "RATE", "PSCN", "PSCE", "GPS", "MODE", "MOTB",
                   "BARO")  # fmt: skip
IMU_INSTANCES = {"IMU": 0, "IMU2": 1, "IMU3": 0}  # 3.3's name: 4.x instance
# What a 3.3 record type is read from in a 4.x log, for messages that name what the log lacks.
SOURCE_4X = {"IMU": "IMU (instance 0)", "IMU2": "IMU (instance 1)", "IMU3": "IMU (instance 0)",
             "CURR": "BAT", "NTUN": "PSCN and PSCE"}  # fmt: skip


def is_4x(version: str) -> bool:
    """True for ArduCopter 4.x's version message ("ArduCopter V4.7.0-dev (...)"); 3.3 wrote
    "APM:Copter V3.3-dev (...)"."""
    return version.startswith("ArduCopter V4")


def records_as_33(r4: Records) -> dict[str, dict[str, np.ndarray]]:
    """The 4.x ``records`` (``flightlog.read_records`` of :data:`RECORD_TYPES_4X`) under 3.3's
    record and field names and units."""
    out: dict[str, dict[str, np.ndarray]] = {}
    imu = r4.get("IMU", {})
    for name, inst in IMU_INSTANCES.items():
        keep = np.asarray(imu.get("I", []), dtype=float) == inst
        out[name] = {c: np.asarray(v)[keep] for c, v in imu.items() if c != "I"}
    rc = r4.get("RCOU", {})
    out["RCOU"] = {(f"Ch{c[1:]}" if c[:1] == "C" and c[1:].isdigit() else c): v
                   for c, v in rc.items()}  # fmt: skip
    bat = r4.get("BAT", {})
    if bat:
        # One battery monitor (BAT.Inst 0) is what 3.3's CURR held.
        keep = np.asarray(bat.get("Inst", np.zeros(len(bat["t_s"])))) == 0
        out["CURR"] = {"t_s": bat["t_s"][keep], "Volt": bat["Volt"][keep] * 100.0,
                       "Curr": bat["Curr"][keep] * 100.0,
                       "CurrTot": bat["CurrTot"][keep]}  # fmt: skip
    else:
        out["CURR"] = {}
    out["ATT"] = dict(r4.get("ATT", {}))
    out["RATE"] = dict(r4.get("RATE", {}))
    out["NTUN"] = _ntun(r4.get("PSCN", {}), r4.get("PSCE", {}))
    out["GPS"] = dict(r4.get("GPS", {}))
    # 4.x's own: the mixer's state (MOTB) and the primary barometer (BARO instance 0), which
    # 3.3's logs do not have; the 4.x rate fit (rate_response4x.py) reads them.
    out["MOTB"] = dict(r4.get("MOTB", {}))
    baro = r4.get("BARO", {})
    keep = np.asarray(baro.get("I", []), dtype=float) == 0
    out["BARO"] = {c: np.asarray(v)[keep] for c, v in baro.items() if c != "I"}
    return out


def _ntun(pscn: Mapping[str, np.ndarray], psce: Mapping[str, np.ndarray]) -> dict:
    if not pscn or not psce:
        return {}
    # PSCN and PSCE are written one after the other in the same loop: the same TimeUS.
    t = pscn["t_s"]
    return {"t_s": t, "VelX": pscn["VN"] * 100.0,
            "VelY": np.interp(t, psce["t_s"], psce["VE"]) * 100.0}  # fmt: skip


def params_as_33(p4: Mapping[str, float]) -> dict[str, float]:
    """The 4.x parameters with 3.3's names added for the renamed ones (value / scale of
    ``TRANSLATION``); a 4.x name that keeps its 3.3 name is already there. Where two 4.x
    parameters came from one 3.3 name (RC3_MIN gave MOT_PWM_MIN and the stick's RC3_MIN), the
    motors' wins: the fits read RC3_MIN as the motors' PWM range, as 3.3 used it."""
    out = dict(p4)
    for new, old, scale in TRANSLATION:
        if new != old and new in p4:
            out[old] = p4[new] / scale
    return out
