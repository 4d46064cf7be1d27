"""The estimator sees sensors only (plant/estimator.py): the GNSS-derived acceleration's frame,
rate and delay, the tilt an accelerometer offset gives, the compass noise's footprint on the
estimate, and the closed-loop drift the offset causes, with its sign."""

import math

import numpy as np
import pytest

from solo_sim import params
from solo_sim.calibration import load_calibration
from solo_sim.errors import InputError
from solo_sim.plant.config import SOLO_ASSUMED, preset
from solo_sim.plant.estimator import S_GNSS_ACC
from solo_sim.plant.pipeline import sense_estimate
from solo_sim.sim import run

from .conftest import REPO, scenario_from
from .test_plant import firmware_plant, vectors

G = params.GRAVITY_M_S2
LEVEL = np.array([0, 0, 2, 1, 0, 0, 0.0])  # MuJoCo pose: level, yaw 0
AT_REST = np.array([0, 0, 0, 0, 0, 0.0])  # qacc: the accelerometer reads (0, 0, -g)


def aided(**changes):
    return firmware_plant(imu=True, estimator="complementary", **changes)


def fly(cfg, n, control_hz=100, qvel_of=lambda j: np.zeros(6), seed=0):
    """Tick the sensing and estimation ``n`` times on a fixed pose; per tick, the estimate
    (φ, θ, ψ) and the GNSS acceleration (NED) the estimator holds."""
    pp, ps, noise, _ = vectors(cfg, n, control_hz, control_hz, seed)
    x, xc, imu = np.zeros(9), np.zeros(9), np.zeros(6)
    est, acc = np.empty((n, 3)), np.empty((n, 3))
    for j in range(n):
        sense_estimate(LEVEL, qvel_of(j), AT_REST, pp, ps, noise[j], x, xc, imu)
        est[j], acc[j] = xc[:3], ps[S_GNSS_ACC : S_GNSS_ACC + 3]
    return est, acc


def test_gnss_acceleration_is_ned_sampled_and_delayed():
    # The vehicle speeds up towards the east at 2 m/s² and climbs at 1 m/s²: MuJoCo's world is
    # x north, y west, z up, so qvel = (0, -2 t, +1 t).
    hz, rate, delay = 100, 5.0, 0.3
    cfg = aided(gnss_rate_hz=rate, gnss_delay_s=delay)
    _, acc = fly(cfg, 200, hz, lambda j: np.array([0.0, -2.0 * j / hz, 1.0 * j / hz, 0, 0, 0]))
    # Two samples (0 and 0.2 s) must arrive, the second at 0.2 + 0.3 s: none before.
    first = round((1 / rate + delay) * hz)
    assert np.all(acc[:first] == 0.0)
    np.testing.assert_allclose(acc[first:], np.tile([0.0, 2.0, -1.0], (200 - first, 1)), atol=1e-9)


def test_an_accelerometer_offset_tilts_the_estimate_by_b_over_g():
    b_y = -0.3  # m/s², FRD: what the Solo's EKF accelerometers read in y (calibration)
    est, _ = fly(aided(accel_bias_m_s2=(0.0, b_y, 0.0), estimator_ki_1_s2=0.0), 6000)
    # The accelerometer reads (0, b_y, -g): gravity seen from a body rolled right, φ > 0.
    assert est[-1, 0] == pytest.approx(math.atan2(-b_y, G), rel=1e-3)
    assert est[-1, 0] > 0.0
    assert abs(est[-1, 1]) < 1e-9


def test_the_estimate_errors_follow_the_configured_compass_and_gnss_noise():
    hz, sigma_psi, kp = 100, 0.02, 0.2
    cfg = aided(compass_heading_noise_rad=sigma_psi, compass_rate_hz=10.0,
                gnss_velocity_noise_m_s=0.05, estimator_ki_1_s2=0.0,
                estimator_kp_1_s=kp)  # fmt: skip
    est, acc = fly(cfg, 60_000, hz, seed=2)
    # Yaw: a first-order filter (gain kp) of noise held for T = 0.1 s, white below 1/T:
    # variance kp T σ² / 2.
    expected = sigma_psi * math.sqrt(kp * 0.1 / 2.0)
    assert np.std(est[6000:, 2]) == pytest.approx(expected, rel=0.25)
    # GNSS acceleration: differenced white velocity noise, σ √2 · rate, per axis.
    held = acc[1000::20]  # one per 5 Hz sample
    assert np.std(held[:, 0]) == pytest.approx(0.05 * math.sqrt(2.0) * 5.0, rel=0.1)
    # That acceleration noise tilts the estimate by about a_noise / g, filtered by kp.
    assert 0.0 < np.std(est[6000:, 0]) < 0.05 * math.sqrt(2) * 5 / G


DRIFT = """
duration_s = 20.0
[controller]
name = "pid"
[plant]
frame = "x"
allocation = "firmware"
imu = true
estimator = "complementary"
accel_bias_m_s2 = [0.0, {b_y}, 0.0]
altitude_hold = true
"""


@pytest.mark.parametrize("b_y", [-0.4, 0.4])
def test_with_the_estimate_held_level_the_vehicle_accelerates_along_the_offset(b_y):
    res = run(scenario_from(DRIFT.format(b_y=b_y)))
    assert res.status == "ok", res.reason
    tr = res.trace
    t = tr["t_s"]
    late = t > 12.0  # the estimate has converged (1/kp = 5 s)
    assert np.max(np.abs(np.degrees(tr["est_roll"][late]))) < 0.1  # held level
    # b_y < 0 reads as a right roll (φ̂ > 0): holding φ̂ = 0 rolls the vehicle left, φ < 0.
    assert np.sign(np.mean(tr["roll"][late])) == np.sign(b_y)
    # MuJoCo world y is west: east = -y. Yaw stays 0, so body y is east.
    east = -tr["y_m"][late]
    accel_e = 2.0 * np.polyfit(t[late], east, 2)[0]
    assert np.sign(accel_e) == np.sign(b_y)
    assert accel_e == pytest.approx(G * math.tan(math.atan2(b_y, G)), rel=0.2)


def test_the_controller_sees_the_estimate_less_the_ahrs_trim():
    trim = (0.02, -0.01, 0.003)
    est, _ = fly(aided(ahrs_trim_rad=trim), 5)
    # Level and at rest, the estimate is (0, 0, 0): the controller sees minus the trim.
    np.testing.assert_allclose(est[-1], [-t for t in trim], atol=1e-6)


TRIMMED = DRIFT.format(b_y=0.0) + "ahrs_trim_rad = [0.02, -0.01, 0.0]\n"


def test_holding_the_trimmed_attitude_level_holds_the_vehicle_at_the_trim():
    res = run(scenario_from(TRIMMED))
    assert res.status == "ok", res.reason
    tr = res.trace
    late = tr["t_s"] > 12.0
    assert np.max(np.abs(tr["est_roll"][late])) < 0.002  # what the controller holds: level
    # NavEKF::getEulerAngles subtracts the trim, so level there is the trim's roll (right side
    # down, +) and pitch (nose down, -) here.
    assert np.mean(tr["roll"][late]) == pytest.approx(0.02, rel=0.1)
    assert np.mean(tr["pitch"][late]) == pytest.approx(-0.01, rel=0.1)


def test_a_gnss_delay_beyond_the_ring_is_refused_with_its_key():
    text = DRIFT.format(b_y=0.0) + "gnss_rate_hz = 10.0\ngnss_delay_s = 0.9\n"
    with pytest.raises(InputError, match=r"plant\.gnss_delay_s: 0\.9 s is more than 6 GNSS"):
        run(scenario_from(text.replace("duration_s = 20.0", "duration_s = 0.1")))


def test_the_solo_preset_fuses_the_identified_sensors():
    cfg = preset("solo")
    cal = load_calibration(REPO / "models" / "solo" / "calibration.toml")
    assert cfg.accel_bias_m_s2 == (cal["ekf_accel_bias_x_m_s2"], cal["ekf_accel_bias_y_m_s2"], 0.0)
    assert cfg.gnss_velocity_noise_m_s == cal["gnss_velocity_noise_m_s"] > 0.0
    assert cfg.compass_heading_noise_rad == cal["compass_heading_noise_rad"] > 0.0
    assert cfg.gnss_delay_s == SOLO_ASSUMED["gnss_delay_s"][0]
