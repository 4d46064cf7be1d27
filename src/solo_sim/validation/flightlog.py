"""Read a real 3DR Solo flight from an ArduPilot DataFlash (``.bin``) log.

The bundled log, ``data/solo-flight/log171.bin``, is a real flight of a 3DR Solo: firmware
"APM:Copter V3.3-dev (ae3192b8)" on a PX4v2 (Pixhawk 2) board, FRAME = 1 (X), flown with the
stock Solo tune (STB_RLL_P 9.5, STB_PIT_P 8.0, STB_YAW_P 7.0, RATE_RLL_P/I/D 0.1288/0.1288/0.0072,
...). ATT is logged at 10 Hz (2383 samples over about 242 s). Timeline on the log's clock: on the
ground, disarmed, until 72.6 s; takeoff 83.1-84 s; airborne Loiter 84-217.2 s; ACRO from 217.2 s
until a ground strike at 239.09 s; nothing after that is flight. Its licence is CC BY-SA 3.0:
see ``data/solo-flight/README.md``, which must travel with any copy.

Time base: every ``t_s`` here is the record's own ``TimeMS`` (milliseconds since the flight
controller booted) / 1000, as logged, so ATT and MODE times compare directly. The first ATT
sample is at 11.478 s, and there is one 2.1 s gap in all records about 61 s after it.

Angles: ArduPilot logs roll, pitch and yaw in degrees, as ZYX Euler angles of the FRD body frame
relative to NED: positive roll = right side down, positive pitch = nose up, yaw = heading
clockwise from (true) north, 0..360 (it wraps at 360; see :func:`unwrap_deg`). That is the same
z-down convention as the paper (``solo_sim.frames``), only in degrees. This was checked on the
log itself: the rates of logged roll, pitch and yaw match the Euler rates computed from the IMU's
FRD gyro (correlation 0.83, 0.99, 0.98, gain 0.7-1.0, positive), and yaw matches the
tilt-compensated magnetometer heading plus about 10 deg (Canberra's eastward declination); the
mirrored yaw sense does not match. Roll is logged in -180..180 but reaches -181.2 while inverted.

Parsed results are cached per (resolved path, mtime, size), so repeated calls in one process do
not re-parse; the arrays of a cached :class:`AttitudeLog` and of :func:`read_records` are
read-only for that reason.

Other record types (IMU, RCOU, CURR, NTUN, ...) are read column by column with
:func:`read_records`, the firmware's version string with :func:`read_version`.
"""

from __future__ import annotations

import functools
import math
import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink import DFReader, mavutil

from solo_sim.errors import InputError
from solo_sim.resources import data_dir

PathLike = str | os.PathLike[str]

# Every DataFlash log opens with the FMT record that describes FMT itself (type 0x80).
_LOG_HEAD = b"\xa3\x95\x80"


@dataclass(frozen=True)
class AttitudeLog:
    """ATT records: the measured and the desired attitude (degrees) against log time (s)."""

    t_s: np.ndarray
    roll_deg: np.ndarray
    pitch_deg: np.ndarray
    yaw_deg: np.ndarray
    des_roll_deg: np.ndarray
    des_pitch_deg: np.ndarray
    des_yaw_deg: np.ndarray

    def __len__(self) -> int:
        return len(self.t_s)

    def window(self, start_s: float, end_s: float) -> AttitudeLog:
        """The samples with ``start_s <= t_s <= end_s``, in log time (seconds since boot, the
        clock the log's README and its MODE records use: ACRO starts at 217.2 s)."""
        if start_s > end_s:
            raise ValueError(f"window start {start_s} s is after its end {end_s} s")
        keep = (self.t_s >= start_s) & (self.t_s <= end_s)
        return AttitudeLog(*(_frozen(getattr(self, f)[keep]) for f in _ATT_FIELDS))


# AttitudeLog field -> ATT column, in the dataclass' field order.
_ATT_COLUMNS = {
    "roll_deg": "Roll",
    "pitch_deg": "Pitch",
    "yaw_deg": "Yaw",
    "des_roll_deg": "DesRoll",
    "des_pitch_deg": "DesPitch",
    "des_yaw_deg": "DesYaw",
}
_ATT_FIELDS = ("t_s", *_ATT_COLUMNS)


def default_log_path() -> Path:
    """The bundled Solo flight log: inside the package (a wheel), else at the repository root."""
    return data_dir() / "solo-flight" / "log171.bin"


def read_params(path: PathLike) -> dict[str, float]:
    """All PARM records as ``{Name: Value}``; a parameter logged twice keeps its last value.

    Values are the log's float32 values widened to float (0.1288 reads as 0.12880000472...).
    """
    key = _cache_key(path)
    try:
        return dict(_params_cached(*key))
    except _NotALog as e:
        raise InputError(f"{path}: not an ArduPilot DataFlash log ({e})") from None


def read_attitude(path: PathLike) -> AttitudeLog:
    """The ATT records of a log; raises :class:`InputError` when it has none."""
    att = _flight(path)[0]
    if att is None:
        raise InputError(f"{path}: no ATT records")
    return att


def read_modes(path: PathLike) -> list[tuple[float, str]]:
    """``(t_s, mode name)`` for every MODE record, as logged, on the same time base as ATT.

    A mode re-selected while already active is logged (and returned) again. Mode numbers are
    named with ArduCopter's table (5 = ``"LOITER"``, 1 = ``"ACRO"``, ...).
    """
    return list(_flight(path)[1])


def read_records(path: PathLike, types: tuple[str, ...]) -> dict[str, dict[str, np.ndarray]]:
    """Every record of ``types`` as ``{type: {column: float array}}``, each with ``"t_s"``.

    ``t_s`` is the record's TimeMS / 1000 (or TimeUS / 1e6), the clock of :func:`read_attitude`.
    Numeric columns only (names and text are left out), scaled as pymavlink scales them (ATT
    angles in degrees; CURR's ``Volt`` and ``Curr`` are integers in centivolts and centiamps).
    A type the log defines no records of maps to ``{}``; a type without a time column has no
    ``"t_s"``. The arrays are shared with the cache and read-only; the dicts are fresh copies.
    One parse per set of types: ask for every type needed in one call.
    """
    key = _cache_key(path)
    wanted = tuple(sorted(set(types)))
    try:
        cached = _records_cached(*key, wanted)
    except _NotALog as e:
        raise InputError(f"{path}: not an ArduPilot DataFlash log ({e})") from None
    return {t: dict(cached[t]) for t in types}


def read_events(path: PathLike) -> list[tuple[float, int]]:
    """``(t_s, Id)`` of every EV record (ARMED 10, DISARMED 11, NOT_LANDED 28, ...), in log
    order. Copter 3.3's EV records carry no time: each takes the time of the CTUN record before
    it (10 Hz, so at most 0.1 s early; NaN before the first CTUN); 4.x's have their own."""
    key = _cache_key(path)
    try:
        return list(_events_cached(*key))
    except _NotALog as e:
        raise InputError(f"{path}: not an ArduPilot DataFlash log ({e})") from None


# The version message of another ArduPilot vehicle's firmware (AP_Vehicle's banner).
_OTHER_VEHICLE = re.compile(r"(ArduPlane|ArduRover|Rover|ArduSub|Blimp|AntennaTracker|APM:\w+) V\d")


def read_version(path: PathLike) -> str:
    """The firmware's version message, e.g. ``"APM:Copter V3.3-dev (ae3192b8)"`` (Copter 3.x)
    or ``"ArduCopter V4.7.0-dev (2598e9d4)"`` (4.x).

    That is the first MSG record starting with either; a log without one (not a Copter log)
    raises :class:`InputError`.
    """
    key = _cache_key(path)
    try:
        messages = _messages_cached(*key)
    except _NotALog as e:
        raise InputError(f"{path}: not an ArduPilot DataFlash log ({e})") from None
    version = next((m for m in messages if m.startswith(("APM:Copter", "ArduCopter V"))), None)
    if version is None:
        other = next((m for m in messages if _OTHER_VEHICLE.match(m)), None)
        if other is not None:  # ArduPlane, Rover, ArduSub, Blimp, AntennaTracker, a QuadPlane
            raise InputError(f"{path}: {other!r} is not ArduCopter: solo-sim reads multicopter "
                             "(ArduCopter) logs only")  # fmt: skip
        raise InputError(f"{path}: no APM:Copter version message (not an ArduCopter log?)")
    return version


def firmware_major(path: PathLike) -> int:
    """The major version of the log's ArduCopter (3 for the bundled Solo log)."""
    version = read_version(path)
    try:
        return int(version.split(" V", 1)[1].split(".", 1)[0])
    except (IndexError, ValueError):
        raise InputError(f"{path}: cannot read a version number from {version!r}") from None


def unwrap_deg(a: np.ndarray) -> np.ndarray:
    """A degree series with its ±360 jumps removed (numpy's unwrap, period 360).

    Works for 0..360 and ±180 series alike: any step larger than 180 deg between neighbours is
    taken as a wrap. A real rotation faster than 180 deg per sample cannot be told from one.
    """
    return np.unwrap(np.asarray(a, dtype=float), period=360.0)


class _NotALog(Exception):
    """Raised inside the cached parsers; the public functions add the user's path."""


class _Reader(DFReader.DFReader_binary):
    """``DFReader_binary`` that skips pymavlink's search for a GPS-based clock.

    That search parses records one by one until the GPS has a fix (about 14 000 records, 90 % of
    the 0.25 s open time for log171.bin); the times here come from each record's own TimeMS.
    """

    def init_clock(self) -> None:
        self._rewind(keep_messages=True)


def _cache_key(path: PathLike) -> tuple[Path, int, int]:
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise InputError(f"{path}: no such flight log") from None
    except OSError as e:
        raise InputError(f"{path}: cannot read flight log ({e.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"{path}: not an ArduPilot DataFlash log (not a regular file)")
    # Size as well as mtime: a log rewritten within the filesystem's mtime resolution.
    return p.resolve(), st.st_mtime_ns, st.st_size


def _open(resolved: Path) -> _Reader:
    try:
        with resolved.open("rb") as f:
            head = f.read(len(_LOG_HEAD))
    except OSError as e:
        raise _NotALog(f"cannot read it: {e.strerror}") from None
    if len(head) < len(_LOG_HEAD):
        raise _NotALog("file is empty" if not head else "file is too short")
    # Checked before pymavlink sees it: given text, DFReader_binary finds no records and says
    # nothing (or, with its pure-Python indexer, prints a line per byte).
    if head != _LOG_HEAD:
        raise _NotALog("no DataFlash FMT record at its start")
    try:
        reader = _Reader(str(resolved))
    except Exception as e:  # pymavlink raises anything from struct.error to IndexError
        raise _NotALog(f"pymavlink could not index it: {_short(e)}") from None
    if not reader.name_to_id:  # the header bytes were there, but no record type was defined
        reader.close()
        raise _NotALog("no readable FMT record")
    return reader


def _records(resolved: Path, types: list[str]) -> list[Any]:
    """Every record of ``types``, in log order."""
    reader = _open(resolved)
    try:
        # strict: without it pymavlink also yields MODE, MSG, PARM, ... records.
        out = []
        while (m := reader.recv_match(type=types, strict=True)) is not None:
            out.append(m)
        return out
    except Exception as e:
        raise _NotALog(f"pymavlink could not parse it: {_short(e)}") from None
    finally:
        reader.close()


@functools.lru_cache(maxsize=8)
def _params_cached(resolved: Path, mtime_ns: int, size: int) -> dict[str, float]:
    # The index jumps straight from one PARM record to the next (all 491 lie in the first 18 kB
    # of log171.bin), so this touches no other record: it is done when the PARM records are.
    return {str(m.Name): float(m.Value) for m in _records(resolved, ["PARM"])}


# DataFlash format characters of text and array fields; every other field is a number.
_NON_NUMERIC = frozenset("nNZa")


@functools.lru_cache(maxsize=8)
def _records_cached(
    resolved: Path, mtime_ns: int, size: int, types: tuple[str, ...]
) -> dict[str, dict[str, np.ndarray]]:
    rows: dict[str, list[list[float]]] = {t: [] for t in types}
    columns: dict[str, tuple[str, ...]] = {}
    timed: dict[str, bool] = {}
    for m in _records(resolved, list(types)):
        t = m.get_type()
        if t not in columns:
            fmt = m.fmt
            columns[t] = tuple(
                c for c, f in zip(fmt.columns, fmt.format, strict=False) if f not in _NON_NUMERIC
            )
            timed[t] = "TimeMS" in fmt.columns or "TimeUS" in fmt.columns
        d = m.to_dict()  # one call: faster than a getattr per column
        row = [float(d[c]) for c in columns[t]]
        if timed[t]:
            row.append(_time_s(m))
        rows[t].append(row)
    out: dict[str, dict[str, np.ndarray]] = {}
    for t in types:
        if not rows[t]:
            out[t] = {}
            continue
        names = (*columns[t], "t_s") if timed[t] else columns[t]
        table = np.array(rows[t], dtype=float).T
        out[t] = {n: _frozen(c) for n, c in zip(names, table, strict=True)}
    return out


@functools.lru_cache(maxsize=8)
def _events_cached(resolved: Path, mtime_ns: int, size: int) -> tuple[tuple[float, int], ...]:
    out, last = [], math.nan
    for m in _records(resolved, ["EV", "CTUN"]):
        fields = m.get_fieldnames()
        if m.get_type() == "CTUN":
            last = _time_s(m)
        else:
            out.append((_time_s(m) if "TimeUS" in fields or "TimeMS" in fields else last,
                        int(m.Id)))  # fmt: skip
    return tuple(out)


@functools.lru_cache(maxsize=8)
def _messages_cached(resolved: Path, mtime_ns: int, size: int) -> tuple[str, ...]:
    return tuple(str(m.Message) for m in _records(resolved, ["MSG"]))


def _flight(path: PathLike) -> tuple[AttitudeLog | None, tuple[tuple[float, str], ...]]:
    key = _cache_key(path)
    try:
        return _flight_cached(*key)
    except _NotALog as e:
        raise InputError(f"{path}: not an ArduPilot DataFlash log ({e})") from None


@functools.lru_cache(maxsize=8)
def _flight_cached(
    resolved: Path, mtime_ns: int, size: int
) -> tuple[AttitudeLog | None, tuple[tuple[float, str], ...]]:
    att_rows: list[tuple[float, ...]] = []
    modes: list[tuple[float, str]] = []
    for m in _records(resolved, ["ATT", "MODE"]):
        if m.get_type() == "ATT":
            att_rows.append((_time_s(m), *(float(getattr(m, c)) for c in _ATT_COLUMNS.values())))
        else:
            modes.append((_time_s(m), _mode_name(m)))
    if not att_rows:
        return None, tuple(modes)
    cols = np.array(att_rows, dtype=float).T
    return AttitudeLog(*(_frozen(c) for c in cols)), tuple(modes)


def _time_s(m: Any) -> float:
    # Copter 3.3 logs carry TimeMS; later firmware replaced it with TimeUS. A 3.3 GPS record's
    # TimeMS is the GNSS time of week; its boot clock is T (ms), as DataFlash's
    # Log_Write_GPS writes it (libraries/DataFlash/LogFile.cpp).
    fields = m.get_fieldnames()
    if m.get_type() == "GPS" and "T" in fields:
        return m.T / 1000.0
    if "TimeMS" in fields:
        return m.TimeMS / 1000.0
    if "TimeUS" in fields:
        return m.TimeUS / 1e6
    raise _NotALog(f"{m.get_type()} record without TimeMS or TimeUS")


def _mode_name(m: Any) -> str:
    mode = m.Mode
    if isinstance(mode, str):  # some firmware logs the name itself
        return mode.upper()
    # Not pymavlink's reader.flightmode: it picks the vehicle's table from MSG records, which a
    # strict MODE-only scan never sees, and so names Copter modes with Plane's table.
    num = m.ModeNum if "ModeNum" in m.get_fieldnames() else mode
    return str(mavutil.mode_string_acm(int(num)))


def _short(e: Exception, limit: int = 80) -> str:
    # pymavlink's messages quote bytes of the bad file; keep the one-line error printable.
    text = "".join(c if c.isprintable() else "?" for c in f"{type(e).__name__}: {e}")
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=float)
    a.flags.writeable = False
    return a
