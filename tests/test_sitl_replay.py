"""``solo-sim sitl-replay``: the log's sticks, their clock, bad input, and (with ``ARDUCOPTER``)
the real flight replayed through a real ArduCopter."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from solo_sim.sitl.replay import LEAD_S, log_start, stick_offset, sticks_from_log
from solo_sim.sitl.sticks import Sticks
from solo_sim.validation.flightlog import default_log_path, read_records

SOLO_SIM = str(Path(sys.executable).parent / "solo-sim")
LOG = default_log_path()


def test_the_logs_sticks_are_its_rcin_from_the_lead_in_to_the_windows_end_held_at_trim():
    sticks = sticks_from_log(LOG, (150.0, 217.0), LEAD_S)
    # Roll, pitch, yaw at their trims; the throttle mid-way between RC3_MIN 1000 and RC3_MAX
    # 1900, where the real Solo hovered in Loiter (its RCIN C3 median on 150-217 s is 1450).
    assert tuple(sticks.neutral) == (1500, 1500, 1450, 1500)
    assert 140.0 <= sticks.t_s[0] < 140.2 and 216.8 < sticks.t_s[-1] <= 217.0
    assert sticks.duration_s == pytest.approx(sticks.t_s[-1] - sticks.t_s[0])
    rcin = read_records(LOG, ("RCIN",))["RCIN"]
    k = np.searchsorted(rcin["t_s"], sticks.t_s[10])
    assert tuple(sticks.us[10]) == tuple(int(rcin[f"C{c}"][k]) for c in (1, 2, 3, 4))
    # The pilot moved every stick in the window, and never beyond the channels' ranges.
    assert np.all(sticks.us.max(axis=0) - sticks.us.min(axis=0) > 100)
    assert sticks.us.min() >= 1000 and sticks.us.max() <= 2000


def test_the_start_is_the_real_vehicles_altitude_and_heading_at_the_lead_in():
    start = log_start(LOG, 140.0)
    assert 5.0 < start.altitude_m < 10.0  # Loiter, a few metres up (CTUN Alt)
    assert 0.0 <= start.heading_deg < 360.0
    assert abs((start.heading_deg - 349.9 + 180.0) % 360.0 - 180.0) < 1.0  # ATT Yaw at 140 s


def _received(sticks: Sticks, t0: float, sample_hz: float, phase_s: float) -> tuple:
    """What SITL's RCIN would log: the recording as held from ``t0``, sampled at ``sample_hz``
    from ``phase_s``, neutral outside it."""
    t = np.arange(t0 - 20.0, t0 + sticks.duration_s + 20.0, 1.0 / sample_hz) + phase_s
    got = np.tile(sticks.neutral, (len(t), 1))
    inside = (t >= t0) & (t <= t0 + sticks.duration_s)
    k = np.searchsorted(sticks.t_s, sticks.t_s[0] + t[inside] - t0, side="right") - 1
    got[inside] = sticks.us[k]
    return t, got


@pytest.mark.parametrize("true_offset_s", [-1.234, 0.0, 0.0157, 3.9])
def test_the_recordings_start_on_sitls_clock_is_found_from_its_rcin_to_a_sample(true_offset_s):
    sticks = sticks_from_log(LOG, (150.0, 217.0), LEAD_S)
    bridge_s = 65.16  # when the bridge started it, on its own clock
    t, got = _received(sticks, bridge_s + true_offset_s, 10.0, 0.037)
    t0, matched = stick_offset(t, got, sticks, bridge_s)
    assert matched == pytest.approx(1.0)
    # Sampled at 10 Hz, the start is fixed to within one RC update (20 ms) of the truth.
    assert abs(t0 - (bridge_s + true_offset_s)) <= 0.02 + 1e-9


def test_sticks_that_did_not_arrive_as_sent_score_low():
    sticks = sticks_from_log(LOG, (150.0, 217.0), LEAD_S)
    t, got = _received(sticks, 65.0, 10.0, 0.0)
    got[:, 0] = 3000 - got[:, 0]  # roll reversed on the way
    _, matched = stick_offset(t, got, sticks, 65.0)
    assert matched < 0.5


@pytest.mark.parametrize(
    ("args", "message"),
    [(["/nonexistent.bin"], "/nonexistent.bin: no such file"),
     ([str(LOG), "--window", "150"], "--window: expected START:END in seconds, got '150'"),
     ([str(LOG), "--window", "10:40"], "--window: 10:40 is outside the log's attitude records"),
     ([str(LOG), "--frame-rate", "400"], "--frame-rate: must be between 800 and 10000 Hz"),
     ([str(LOG), "--speedup", "nan"], "--speedup: must be > 0 and <= 1000, got nan"),
     ([str(LOG), "--timeout", "0"], "--timeout: must be > 0 s, got 0"),
     ([str(LOG), "--arducopter", "/nonexistent/arducopter"],
      "--arducopter: /nonexistent/arducopter: no such file"),
     ([str(LOG)], "--arducopter: no ArduCopter SITL binary given")],
)  # fmt: skip
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, args, message):
    out = tmp_path / "out"
    r = subprocess.run([SOLO_SIM, "sitl-replay", *args, "--out", str(out)], capture_output=True,
                       text=True, env={**os.environ, "ARDUCOPTER": ""}, timeout=120)  # fmt: skip
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists()


@pytest.mark.skipif(not os.environ.get("ARDUCOPTER"), reason="ARDUCOPTER (a SITL binary) not set")
def test_the_real_flights_sticks_flown_by_a_real_arducopter_are_scored_like_validate(tmp_path):
    """A real ArduCopter on the solo plant takes off, Loiters, gets the log's sticks at the
    log's times and lands; its DataFlash log is scored into the same files and fields as
    ``validate`` writes, ``who = sitl``; the same sticks make it pitch when the Solo pitched."""
    from pymavlink import DFReader

    from .test_sitl import _free_instance

    r = subprocess.run([SOLO_SIM, "sitl-replay", str(LOG), "--window", "150:170", "--instance",
                        str(_free_instance()), "--timeout", "120", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=600)  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    v = json.loads((tmp_path / "validation.json").read_text())
    assert v["who"] == "sitl" and v["window_s"] == [150.0, 170.0] and v["plant"] == "solo"
    assert v["firmware"]["real"].startswith("APM:Copter V3.3")
    assert v["firmware"]["sitl"].startswith("ArduCopter V4")
    for a in ("roll", "pitch", "yaw"):
        assert {"rate_r2", "rate_rms_dps", "rate_mismatch_cost_j", "attitude_rms_deg",
                "response", "mismatch_cost_j", "phase_1hz_deg",
                "error_spectrum_ratio"} <= set(v["axes"][a])  # fmt: skip
    s = v["sitl"]
    # The sticks reached ArduCopter as sent, and its clock is the bridge's to a few frames.
    assert s["rcin_matched"] >= 0.9 and abs(s["t0_arducopter_s"] - s["t0_bridge_s"]) < 0.1
    with open(tmp_path / "attitude_series.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    real = [float(x["pitch_deg"]) for x in rows if x["who"] == "real"]
    sitl = [float(x["pitch_deg"]) for x in rows if x["who"] == "sitl"]
    assert len(real) == len(sitl) > 150
    assert np.corrcoef(real, sitl)[0, 1] > 0.5
    df = DFReader.DFReader_binary(s["dataflash_log"])
    modes = []
    while (msg := df.recv_match(type=["MODE"])) is not None:
        modes.append(int(msg.Mode))
    assert 5 in modes and 9 in modes and modes.index(5) < modes.index(9), modes  # LOITER, LAND
    assert (tmp_path / "validation.md").read_text().count("ArduCopter V4") >= 1
