"""solo-sim validate: the metrics against analytic systems, the command's files, and that the
report tells a deliberately wrong plant from the right one on simulated data."""

import csv
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from solo_sim.validation import metrics as m

from .test_cli import REPO, _one_line_error, solo

LOG = REPO / "data" / "solo-flight" / "log171.bin"


def _lag(u: np.ndarray, fs_hz: float, tau_s: float) -> tuple[np.ndarray, float]:
    """A first-order lag, exactly discretised (zero-order hold): y[k+1] = a y[k] + (1 - a) u[k]."""
    a = math.exp(-1.0 / (fs_hz * tau_s))
    y = np.zeros_like(u)
    for k in range(len(u) - 1):
        y[k + 1] = a * y[k] + (1.0 - a) * u[k]
    return y, a


def _lag_h(f_hz: np.ndarray, fs_hz: float, a: float) -> np.ndarray:
    z = np.exp(2j * np.pi * f_hz / fs_hz)
    return (1.0 - a) / (z - a)


def test_welch_recovers_a_first_order_lags_magnitude_and_phase_with_coherence_one():
    fs, tau = 100.0, 0.05
    u = np.random.default_rng(0).normal(size=40_000)
    y, a = _lag(u, fs, tau)
    r = m.frequency_response(u, y, fs, segment=512)
    band = (r.f_hz > 0.5) & (r.f_hz < 10.0)
    want = _lag_h(r.f_hz[band], fs, a)
    assert np.abs(r.gain_db[band] - 20 * np.log10(np.abs(want))).max() < 0.3
    assert np.abs(r.phase_deg[band] - np.degrees(np.angle(want))).max() < 2.0
    assert r.coherence[band].min() > 0.99
    # At the corner frequency the continuous lag is -3 dB and -45 deg; the discrete one is
    # close to it at fs = 20/tau (its extra half-sample delay: -9 deg at 3.2 Hz).
    fc = 1.0 / (2 * math.pi * tau)
    assert m.phase_at(r, fc) == pytest.approx(math.degrees(np.angle(_lag_h(fc, fs, a))), abs=2.0)
    assert m.phase_at(r, fc) == pytest.approx(-45.0 - 0.5 * 360 * fc / fs, abs=3.0)


def test_coherence_falls_below_one_with_output_noise_and_rises_with_snr():
    fs = 100.0
    rng = np.random.default_rng(1)
    u = rng.normal(size=20_000)
    y, _ = _lag(u, fs, 0.05)
    noisy = m.frequency_response(u, y + 0.3 * rng.normal(size=u.size), fs, segment=256)
    noisier = m.frequency_response(u, y + 1.0 * rng.normal(size=u.size), fs, segment=256)
    low = noisy.f_hz < 5.0
    assert 0.3 < np.median(noisy.coherence[low]) < 0.95
    assert np.median(noisier.coherence[low]) < np.median(noisy.coherence[low])


def test_mismatch_cost_is_zero_for_identical_responses_and_follows_the_formula():
    f = np.array([0.5, 1.0, 2.0])
    meas = m.Response(f, np.array([1.0, 1.0, 1.0 + 0j]), np.array([1.0, 0.7, 0.4]))
    assert m.mismatch_cost(meas, meas) == (0.0, 2)
    # Point 1: +6.02 dB, no phase; point 2: 0 dB, +10 deg; point 3 below the 0.6 gate.
    model = m.Response(f, np.array([2.0, np.exp(1j * np.radians(10.0)), 5.0]), meas.coherence)
    w1, w2 = (1.58 * (1 - math.exp(-1.0))) ** 2, (1.58 * (1 - math.exp(-0.7))) ** 2
    want = 20 / 2 * (w1 * (20 * math.log10(2.0)) ** 2 + w2 * 0.01745 * 10.0**2)
    j, n = m.mismatch_cost(model, meas)
    assert n == 2 and j == pytest.approx(want, rel=1e-9)
    # A phase difference across the ±180 cut counts as its short way round.
    across = m.Response(f, np.exp(1j * np.radians([175.0, 175.0, 175.0])), meas.coherence)
    back = m.Response(f, np.exp(1j * np.radians([-175.0, -175.0, -175.0])), meas.coherence)
    assert m.mismatch_cost(across, back)[0] == pytest.approx(
        20 / 2 * (w1 + w2) * 0.01745 * 10.0**2, rel=1e-6
    )
    none = m.Response(f, meas.h, np.zeros(3))
    j, n = m.mismatch_cost(meas, none)
    assert n == 0 and math.isnan(j)
    with pytest.raises(ValueError, match="different frequency points"):
        m.mismatch_cost(meas, m.Response(f * 2, meas.h, meas.coherence))


def test_r2_of_known_mixtures():
    t = np.linspace(0.0, 10.0, 1001)
    x = np.sin(2 * np.pi * t)
    assert m.r2(x, x) == 1.0
    assert m.r2(x, np.full_like(x, x.mean())) == pytest.approx(0.0)
    assert m.r2(x, 0.5 * x) == pytest.approx(0.75, abs=1e-3)  # 1 - 0.5²
    assert m.r2(x, -x) == pytest.approx(-3.0, abs=1e-3)  # 1 - 2²
    assert m.rms(x) == pytest.approx(1 / math.sqrt(2), abs=1e-3)
    assert math.isnan(m.r2(np.ones(5), np.zeros(5)))


def test_band_power_finds_a_sinusoids_power_in_its_band_only():
    fs = 10.0
    t = np.arange(6400) / fs
    x = 3.0 * np.sin(2 * np.pi * 2.0 * t)
    assert m.band_power(x, fs, (1.0, 4.5)) == pytest.approx(4.5, rel=0.02)  # A²/2
    assert m.band_power(x, fs, (0.1, 1.0)) < 1e-3 * 4.5


def test_uniform_resamples_jittered_times_onto_the_grid():
    t = np.array([0.0, 0.1, 0.21, 0.29, 0.4])
    assert np.allclose(m.uniform(t, 2.0 * t, 10.0), [0.0, 0.2, 0.4, 0.6, 0.8])


def test_overlap_with_the_fit_windows():
    from solo_sim.validation.report import overlapping

    fits = [(86.0, 150.0), (217.2, 239.0)]
    assert overlapping(fits, (150.0, 217.0)) == []
    assert overlapping(fits, (140.0, 160.0)) == [(86.0, 150.0)]
    assert overlapping(fits, (80.0, 230.0)) == fits


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


def test_validate_writes_every_file_with_the_documented_columns_and_warns_on_overlap(tmp_path):
    from solo_sim.validation.flightlog import read_attitude, read_records

    out = tmp_path / "v"
    r = solo("validate", LOG, "--window", "100:104", "--out", out)
    assert r.returncode == 0, r.stderr
    assert "overlaps the calibration's fit windows (86-150 s)" in r.stderr
    assert "noise floor" in r.stdout and "rate-loop R² [roll]" in r.stdout
    names = {p.name for p in out.iterdir()}
    assert {"validation.md", "validation.json", "attitude_series.csv", "rate_series.csv"} <= names
    att = _rows(out / "attitude_series.csv")
    assert list(att[0]) == ["t_s", "who", "roll_deg", "pitch_deg", "yaw_deg", "roll_ref_deg",
                            "pitch_ref_deg", "yaw_ref_deg"]  # fmt: skip
    log_att = read_attitude(LOG).window(100.0, 104.0)
    for who in ("real", "sim"):
        rows = [x for x in att if x["who"] == who]
        assert np.allclose([float(x["t_s"]) for x in rows], log_att.t_s, atol=1e-3)
    real_roll = [float(x["roll_deg"]) for x in att if x["who"] == "real"]
    assert np.allclose(real_roll, log_att.roll_deg, atol=1e-3)
    rates = _rows(out / "rate_series.csv")
    assert list(rates[0]) == ["t_s", "who", "p_dps", "q_dps", "r_dps", "p_ref_dps", "q_ref_dps",
                              "r_ref_dps"]  # fmt: skip
    rate = read_records(LOG, ("RATE",))["RATE"]
    keep = (rate["t_s"] >= 100.0) & (rate["t_s"] <= 104.0)
    real = [x for x in rates if x["who"] == "real"]
    assert np.allclose([float(x["p_dps"]) for x in real], rate["R"][keep] / 100.0, atol=1e-3)
    assert {x["who"] for x in rates} == {"real", "sim"}
    doc = json.loads((out / "validation.json").read_text(encoding="utf-8"))
    assert doc["window_s"] == [100.0, 104.0] and doc["window_overlaps_fit"] is True
    assert doc["calibration_fit_windows_s"] == [[86.0, 150.0], [217.2, 239.0]]
    for axis in ("roll", "pitch", "yaw"):
        x = doc["axes"][axis]
        assert {"rate_r2", "rate_rms_dps", "attitude_rms_deg", "response", "mismatch_cost_j",
                "phase_1hz_deg", "error_spectrum_ratio"} <= set(x)  # fmt: skip
        assert set(x["error_spectrum_ratio"]) == {"0.1-1_hz", "1-4.5_hz"}
        assert set(doc["noise_floor_j"]) == {"roll", "pitch", "yaw"}
    assert {g["goal"] for g in doc["goals"]} >= {"rate-loop R²", "rate-loop R² above the paper "
                                                "plant's"}  # fmt: skip
    md = (out / "validation.md").read_text(encoding="utf-8")
    assert "Warning: this window overlaps" in md and "86-150, 217.2-239 s" in md
    for fig in ("rates", "attitude", "bode", "spectra"):
        assert f"](figures/validation_{fig}.png)" in md and (out / "figures").is_dir()


def test_validate_refuses_bad_input_with_one_line_and_writes_nothing(tmp_path):
    _one_line_error(
        solo("validate", LOG, "--window", "300:400", "--out", tmp_path / "v"),
        "--window: 300:400 is outside the log's attitude records (11.5 to 254.0 s)",
    )
    _one_line_error(
        solo("validate", tmp_path / "none.bin", "--out", tmp_path / "v"),
        f"{tmp_path / 'none.bin'}: no such flight log",
    )
    (tmp_path / "file").write_text("x", encoding="utf-8")
    r = solo("validate", LOG, "--window", "100:102", "--out", tmp_path / "file" / "v")
    assert r.returncode == 2 and "--out: cannot create the output folder" in r.stderr
    assert not (tmp_path / "v").exists()


def test_a_deliberately_wrong_plant_scores_clearly_worse_on_simulated_data():
    """'Real' rates from the solo plant's own rate-loop replay (its turbulence drawn, seed 0, and
    noise 10 % of each axis' spread); scored as validate scores, by each plant's prediction
    (turbulence off): the right plant against plants with the motor lag doubled (every thrust
    mode's) and with half the control effectiveness (every thrust slope halved)."""
    from solo_sim.plant.config import preset
    from solo_sim.validation.rate_replay import prediction, rate_replay
    from solo_sim.validation.report import RATE_R2_BAR, rate_numbers

    window = (86.0, 146.0)
    truth = rate_replay(LOG, window, "solo", seed=0)
    rng = np.random.default_rng(0)
    noisy = {b: s + rng.normal(0.0, 0.1 * np.nanstd(s), s.size) for b, s in truth.sim_dps.items()}
    right = preset("solo")
    plants = {
        "right": right,
        "lag x2": replace(right, motor_time_constant_s=2.0 * right.motor_time_constant_s,
                          motor_time_constant_roll_s=2.0 * right.axis_time_constants_s[0],
                          motor_time_constant_pitch_s=2.0 * right.axis_time_constants_s[1]),
        "effectiveness x0.5": replace(right, thrust_slope_roll=0.5 * right.thrust_slope_roll,
                                      thrust_slope_pitch=0.5 * right.thrust_slope_pitch,
                                      thrust_slope_yaw=0.5 * right.thrust_slope_yaw),
    }  # fmt: skip
    scores = {
        name: rate_numbers(replace(rate_replay(LOG, window, prediction(p)), real_dps=noisy))
        for name, p in plants.items()
    }
    good = scores["right"]
    for axis in ("roll", "pitch", "yaw"):
        assert good[axis]["rate_r2"] >= RATE_R2_BAR[axis], axis
    for axis in ("roll", "pitch"):
        assert good[axis]["rate_mismatch_cost_j"] <= 100.0, axis  # Tischler's "acceptable"
    for name in ("lag x2", "effectiveness x0.5"):
        bad = scores[name]
        for axis in ("roll", "pitch"):
            # Caught by J: past Tischler's "acceptable" 100 and at least twice the right's.
            j = bad[axis]["rate_mismatch_cost_j"]
            assert j > max(100.0, 2.0 * good[axis]["rate_mismatch_cost_j"]), (name, axis)
            assert bad[axis]["rate_r2"] < good[axis]["rate_r2"], (name, axis)
    # R² sees half the effectiveness on both axes (half again as much variance unexplained) and
    # the doubled lag on pitch; on roll, sampled at the log's 10 Hz, it hardly sees the lag
    # (measured: 0.903 right, 0.883 lag x2), which is why J is in the report.
    unexplained = {n: {a: 1 - x[a]["rate_r2"] for a in x} for n, x in scores.items()}
    for axis in ("roll", "pitch"):
        assert unexplained["effectiveness x0.5"][axis] > 1.5 * unexplained["right"][axis], axis
    assert unexplained["lag x2"]["pitch"] > 1.5 * unexplained["right"]["pitch"]
    # Yaw is left out: its rate loop's integrator and the rotors' spin-up reaction make it
    # insensitive to both (measured J 13 right, 39 and 110 wrong; R² 0.988, 0.986, 0.975).
