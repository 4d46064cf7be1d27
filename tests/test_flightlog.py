"""The DataFlash reader against the bundled real Solo flight (data/solo-flight/log171.bin)."""

import os
import struct
from pathlib import Path

import numpy as np
import pytest

from solo_sim.errors import InputError
from solo_sim.validation import flightlog

from .conftest import REPO

LOG = REPO / "data" / "solo-flight" / "log171.bin"

# The stock Solo tune, as the data README gives it.
STOCK_TUNE = {
    "STB_RLL_P": 9.5,
    "STB_PIT_P": 8.0,
    "STB_YAW_P": 7.0,
    "RATE_RLL_P": 0.1288,
    "RATE_RLL_I": 0.1288,
    "RATE_RLL_D": 0.0072,
    "RATE_PIT_P": 0.168,
    "RATE_PIT_I": 0.168,
    "RATE_PIT_D": 0.008,
    "RATE_YAW_P": 0.66,
    "RATE_YAW_I": 0.066,
}


@pytest.fixture(scope="module")
def params():
    return flightlog.read_params(LOG)


@pytest.fixture(scope="module")
def att():
    return flightlog.read_attitude(LOG)


@pytest.fixture(scope="module")
def modes():
    return flightlog.read_modes(LOG)


def _fmt_record(type_id: int, length: int, name: str, fmt: str, columns: str) -> bytes:
    body = struct.pack(
        "<BB4s16s64s", type_id, length, name.encode(), fmt.encode(), columns.encode()
    )
    return b"\xa3\x95\x80" + body


def _parm_record(name: str, value: float) -> bytes:
    return b"\xa3\x95\x40" + struct.pack("<16sf", name.encode(), value)


def _att_less_log(*parms: tuple[str, float]) -> bytes:
    """A valid DataFlash log of FMT and PARM records only, built by hand."""
    # Lengths include the 3-byte header: FMT is 1+1+4+16+64 bytes, PARM 16+4.
    head = _fmt_record(0x80, 89, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns")
    head += _fmt_record(0x40, 23, "PARM", "Nf", "Name,Value")
    return head + b"".join(_parm_record(n, v) for n, v in parms)


def test_default_log_path_is_the_bundled_copy():
    assert flightlog.default_log_path() == LOG.resolve()
    assert LOG.is_file()
    assert (LOG.parent / "README.md").read_text().count("CC BY-SA 3.0") == 1


def test_params_are_the_stock_solo_tune(params):
    assert len(params) == 491
    for name, value in STOCK_TUNE.items():
        # The log holds float32: 0.1288 reads back as 0.12880000472...
        assert params[name] == pytest.approx(value, rel=1e-6), name
    assert params["BATT_CAPACITY"] == 5200.0


def test_read_params_returns_a_copy(params):
    params["STB_RLL_P"] = -1.0
    assert flightlog.read_params(LOG)["STB_RLL_P"] == 9.5


def test_attitude_is_10_hz_over_242_s(att):
    assert len(att.t_s) == 2383
    for name in ("roll_deg", "pitch_deg", "yaw_deg", "des_roll_deg", "des_pitch_deg"):
        assert getattr(att, name).shape == att.t_s.shape, name
    assert att.t_s[0] == pytest.approx(11.478)  # TimeMS since boot, not zero-based
    assert att.t_s[-1] - att.t_s[0] == pytest.approx(242.5, abs=0.1)
    dt = np.diff(att.t_s)
    assert np.all(dt > 0)
    assert np.median(dt) == pytest.approx(0.1, abs=0.002)
    # One logging dropout, in every record type, 61 s after the first sample.
    (gap,) = np.flatnonzero(dt > 1.0)
    assert att.t_s[gap] - att.t_s[0] == pytest.approx(61.1, abs=0.1)
    assert dt[gap] == pytest.approx(2.1, abs=0.01)


def test_attitude_ranges(att):
    assert 0.0 <= att.yaw_deg.min() and att.yaw_deg.max() < 360.0  # yaw wraps at 360
    loiter = att.window(0.0, 205.0)
    assert np.abs(loiter.roll_deg).max() < 45.0
    assert np.abs(loiter.pitch_deg).max() < 45.0
    assert att.des_roll_deg.max() == pytest.approx(174.56)  # the flip in ACRO


def test_cached_arrays_are_read_only(att):
    assert flightlog.read_attitude(LOG) is att
    with pytest.raises(ValueError):
        att.roll_deg[0] = 0.0


def test_modes_loiter_then_acro(modes, att):
    names = [m for _, m in modes]
    assert names == ["LOITER", "LOITER", "ACRO"]  # Loiter is logged again at 74.6 s
    t_acro = next(t for t, m in modes if m == "ACRO")
    # MODE and ATT share the TimeMS clock: ACRO is 217.2 s since boot, 205.7 s into ATT.
    assert t_acro == pytest.approx(217.209)
    assert t_acro - att.t_s[0] == pytest.approx(205.731)
    assert modes[0][0] <= att.t_s[0]


def test_window_is_in_log_time(att):
    w = att.window(20.0, 210.0)
    assert w.t_s[0] >= 20.0 and w.t_s[0] == pytest.approx(20.0, abs=0.11)
    assert w.t_s[-1] <= 210.0 and w.t_s[-1] == pytest.approx(210.0, abs=0.11)
    # 190 s at 10 Hz, less the 2.1 s dropout.
    assert len(w.t_s) == 1862
    in_att = np.isin(att.t_s, w.t_s)
    np.testing.assert_array_equal(w.roll_deg, att.roll_deg[in_att])
    np.testing.assert_array_equal(w.des_yaw_deg, att.des_yaw_deg[in_att])


def test_window_rejects_a_reversed_interval(att):
    with pytest.raises(ValueError, match="after its end"):
        att.window(10.0, 5.0)


def test_unwrap_deg_removes_360_jumps():
    truth = np.linspace(-400.0, 500.0, 301)  # 3 deg steps, several turns
    wrapped = np.mod(truth, 360.0)
    np.testing.assert_allclose(flightlog.unwrap_deg(wrapped), truth - truth[0] + wrapped[0])
    pm180 = (truth + 180.0) % 360.0 - 180.0
    assert np.abs(np.diff(flightlog.unwrap_deg(pm180))).max() == pytest.approx(3.0)
    np.testing.assert_array_equal(flightlog.unwrap_deg(np.array([359.0, 1.0])), [359.0, 361.0])


def test_unwrap_deg_on_the_log_yaw(att):
    loiter = att.window(0.0, 205.0)
    assert np.abs(np.diff(loiter.yaw_deg)).max() > 350.0
    assert np.abs(np.diff(flightlog.unwrap_deg(loiter.yaw_deg))).max() < 30.0


def test_missing_file(tmp_path):
    path = tmp_path / "nope.bin"
    for read in (flightlog.read_params, flightlog.read_attitude, flightlog.read_modes):
        with pytest.raises(InputError) as e:
            read(path)
        assert str(e.value) == f"{path}: no such flight log"


def test_text_file_is_not_a_log(tmp_path):
    path = tmp_path / "notes.bin"
    path.write_text("FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns\nhello\n")
    for read in (flightlog.read_params, flightlog.read_attitude, flightlog.read_modes):
        with pytest.raises(InputError) as e:
            read(path)
        assert str(e.value).startswith(f"{path}: not an ArduPilot DataFlash log (")
        assert str(e.value).endswith(")")


def test_empty_file_is_not_a_log(tmp_path):
    path = tmp_path / "empty.bin"
    path.write_bytes(b"")
    with pytest.raises(InputError, match=r"not an ArduPilot DataFlash log \(file is empty\)"):
        flightlog.read_attitude(path)


def test_garbage_after_a_log_header_is_not_a_log(tmp_path):
    path = tmp_path / "garbage.bin"
    path.write_bytes(b"\xa3\x95\x80" + bytes(range(256)) * 4)
    with pytest.raises(InputError) as e:
        flightlog.read_params(path)
    # Which reason depends on pymavlink's indexer (Cython or Python); both are one printable line.
    assert str(e.value).startswith(f"{path}: not an ArduPilot DataFlash log (")
    assert str(e.value).isprintable()


def test_log_without_att(tmp_path):
    path = tmp_path / "params-only.bin"
    path.write_bytes(_att_less_log(("STB_RLL_P", 4.5), ("STB_RLL_P", 9.5), ("ATC_X", 0.25)))
    assert flightlog.read_params(path) == {"STB_RLL_P": 9.5, "ATC_X": 0.25}  # last value wins
    assert flightlog.read_modes(path) == []
    with pytest.raises(InputError) as e:
        flightlog.read_attitude(path)
    assert str(e.value) == f"{path}: no ATT records"


def test_cache_sees_a_rewritten_file(tmp_path):
    path = tmp_path / "p.bin"
    path.write_bytes(_att_less_log(("X", 1.0)))
    assert flightlog.read_params(path) == {"X": 1.0}
    path.write_bytes(_att_less_log(("X", 2.0)))
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
    assert flightlog.read_params(path) == {"X": 2.0}
    assert flightlog.read_params(Path(str(path))) == {"X": 2.0}
