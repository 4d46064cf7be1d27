"""The rate-response fit (calibration/rate_response.py) and the synthetic log it is checked on
(validation/synthetic.py): known parameters in, the same numbers out; a wrong plant caught."""

import dataclasses

import numpy as np
import pytest

from solo_sim.calibration import rate_response as rr
from solo_sim.calibration.windows import ACRO_WINDOW_S
from solo_sim.controllers.pid import CDS_PER_RAD_S
from solo_sim.plant.config import preset
from solo_sim.validation import flightlog, synthetic

LOG = flightlog.default_log_path()


@pytest.fixture(scope="module")
def log():
    records = flightlog.read_records(LOG, ("RATE", "IMU3", "RCOU", "CURR"))
    return records, flightlog.read_params(LOG)


def _acro(records):
    lo, hi = ACRO_WINDOW_S
    inside = {k: (v["t_s"] >= lo) & (v["t_s"] <= hi) for k, v in records.items()}
    rate = records["RATE"]
    targets = np.stack([rate[c][inside["RATE"]] for c in ("RDes", "PDes", "YDes")], -1)
    times = {k: records[k]["t_s"][inside[k]] for k in ("IMU3", "RCOU", "CURR")}
    return rate["t_s"][inside["RATE"]], targets, times


def _segment(records, params, plant):
    return rr.Segment.of(records, ACRO_WINDOW_S, params, plant.motors.ref_thrust_n,
                         plant.battery.internal_resistance_ohm)  # fmt: skip


def _fit(records, params, plant):
    prm = rr.pid_vector(rr.rate_gains(params))
    b_model = rr.model_effectiveness(params, plant.motors.ref_thrust_n)
    seg = _segment(records, params, plant)
    return rr.fit_rate_response([seg], prm, params["INS_GYRO_FILTER"], b_model), b_model


def _close(got, se, want, what):
    assert abs(got - want) <= max(2.0 * se, 0.1 * abs(want)), f"{what}: {got} ± {se}, true {want}"


def test_the_fit_recovers_its_own_model_from_noisy_50_hz_snapshots(log):
    """The fit's model itself, simulated at known b and τ, noise on the gyro: b and τ come back
    within 2 SE, and the SEs are of the size the noise gives (not zero, not huge)."""
    records, params = log
    prm = rr.pid_vector(rr.rate_gains(params))
    seg = _segment(records, params, preset("solo"))
    b_true, tau_true = np.array([0.03, 0.02, 0.004]), np.array([0.04, 0.08, 0.03])
    gyro, _ = rr.simulate(seg, prm, 20.0, b_true, tau_true)
    rng = np.random.default_rng(3)
    noisy = rr._at(seg, gyro, seg.t_gyro) + rng.normal(0.0, 0.02, (len(seg.t_gyro), 3))
    seg = dataclasses.replace(seg, gyro=noisy)
    fit = rr.fit_rate_response([seg], prm, 20.0, 2.0 * b_true, tau0=0.1)
    for a in range(3):
        assert abs(fit.b[a] - b_true[a]) < 2.5 * fit.b_se[a] + 1e-12, (a, fit.b, fit.b_se)
        assert abs(fit.tau[a] - tau_true[a]) < 2.5 * fit.tau_se[a] + 1e-12, (a, fit.tau)
        assert 0.0 < fit.b_se[a] < 0.2 * b_true[a]
    assert np.all(fit.r2 > 0.9)


def test_the_mixer_is_linear_in_the_servo_but_for_the_slew_limit(log):
    """The fit's model runs the plant's mixer, thrust curve and battery compensation, which the
    firmware linearises exactly where it compensates for the voltage the motors get: with the
    slew limit off, the collective's level does not change the response (to rounding); with it
    on (6 µs per tick, in PWM), it does."""
    records, params = log
    prm = rr.pid_vector(rr.rate_gains(params))
    seg = _segment(records, params, preset("solo"))
    seg = dataclasses.replace(seg, v_ratio=seg.volt / seg.mix[rr.M_VMAX])
    b, tau = np.array([0.01, 0.008, 0.003]), np.array([0.06, 0.08, 0.03])

    def gyro(s, thrust_factor):
        return rr.simulate(dataclasses.replace(s, thrust_n=thrust_factor * s.thrust_n), prm,
                           20.0, b, tau)[0]  # fmt: skip

    unlimited = _without_slew(seg)
    np.testing.assert_allclose(gyro(unlimited, 1.1), gyro(unlimited, 0.9), atol=1e-9)
    assert np.abs(gyro(seg, 1.1) - gyro(seg, 0.9)).max() > 1e-3


def _without_slew(seg):
    mix = seg.mix.copy()
    mix[rr.M_SLEW] = 1e9
    return dataclasses.replace(seg, mix=mix)


def test_a_roll_step_is_half_slewed(log):
    """A 1 rad/s roll-rate step asks ±350 µs of the motors at once: the two that fall get it,
    the two that rise 6 µs a tick, so the first tick's roll acceleration (no lag, no gyro
    filter) is about half the unlimited mixer's (above half: thrust is convex in PWM)."""
    records, params = log
    prm = rr.pid_vector(rr.rate_gains(params))
    seg = _segment(records, params, preset("solo"))
    n, v = 40, 15.5
    targets = np.zeros((n, 3))
    targets[10:, 0] = 1.0
    seg = dataclasses.replace(
        seg, targets=targets, thrust_n=np.full(n, 15.0), volt=np.full(n, v),
        v_ratio=np.full(n, v / seg.mix[rr.M_VMAX]), trim=np.zeros(3), omega0=np.zeros(3),
    )  # fmt: skip
    b, tau = np.array([0.01, 0.008, 0.003]), np.zeros(3)
    slewed, servo = rr.simulate(seg, prm, 0.0, b, tau)
    free, _ = rr.simulate(_without_slew(seg), prm, 0.0, b, tau)
    first = np.flatnonzero(free[:, 0])[0]
    assert servo[first - 2, 0] > 3000  # the step asked for a large differential
    assert 0.5 < slewed[first, 0] / free[first, 0] < 0.55
    # The slewed pair (motors 2 and 3) is one of each pitch and yaw pair: those cancel.
    np.testing.assert_allclose(slewed[:, 1:], free[:, 1:], atol=1e-12)


def test_synthetic_log_is_sampled_as_the_log_samples(log):
    """Snapshots at the given times within the run (it stops in the final flip), RCOU in whole
    µs, CURR in whole centivolts, RATE's rates in cd/s (100 x the IMU3 gyro in deg/s at the
    same instant), the targets as given."""
    records, _ = log
    t_rate, targets, times = _acro(records)
    syn = synthetic.rate_loop_log(preset("solo"), t_rate, targets, times)
    # The run ends in the flip between two samples of some type, so no one type's last sample
    # is its end: every type holds all of its log times up to the latest sample kept.
    end = max(r["t_s"][-1] for r in syn.values())
    assert end > ACRO_WINDOW_S[1] - 0.2
    for k, t in times.items():
        t = t[(t >= t_rate[0]) & (t <= end)]
        np.testing.assert_array_equal(syn[k]["t_s"], t)
        np.testing.assert_array_equal(syn[k]["TimeMS"], np.round(t * 1000.0))
    assert np.all(syn["RCOU"]["Ch1"] == np.round(syn["RCOU"]["Ch1"]))
    assert np.all(syn["CURR"]["Volt"] == np.round(syn["CURR"]["Volt"]))
    assert np.all(syn["CURR"]["Curr"] == np.round(syn["CURR"]["Curr"]))
    assert 500 < np.median(syn["CURR"]["Curr"]) < 5000  # centiamps of a 1.5 kg hover
    assert 1300 < np.median(syn["CURR"]["Volt"]) < 1700  # centivolts of a 4S battery
    np.testing.assert_array_equal(syn["RATE"]["RDes"], targets[: len(syn["RATE"]["t_s"]), 0])
    both, i_rate, i_imu = np.intersect1d(syn["RATE"]["t_s"], syn["IMU3"]["t_s"],
                                         return_indices=True)  # fmt: skip
    assert len(both) > 10
    gyro_dps = np.degrees(syn["IMU3"]["GyrY"][i_imu])
    np.testing.assert_allclose(syn["RATE"]["P"][i_rate], 100.0 * gyro_dps, rtol=1e-9)
    # The rate loop followed its targets: the sign and size of the pitch rate.
    corr = np.corrcoef(syn["RATE"]["P"], syn["RATE"]["PDes"])[0, 1]
    assert corr > 0.9
    assert CDS_PER_RAD_S == pytest.approx(5729.578, rel=1e-6)


def _plant_numbers(plant):
    tau_r, tau_p = plant.axis_time_constants_s
    slopes = (plant.thrust_slope_roll, plant.thrust_slope_pitch, plant.thrust_slope_yaw)
    return {"slope": slopes, "tau": (tau_r, tau_p)}


@pytest.mark.parametrize("wrong", [False, True], ids=["solo", "lag x2, effectiveness x0.5"])
def test_rate_fit_recovers_the_plant_it_flew(log, wrong):
    """The solo plant (noise, gyro bias, battery, latency, rotor reaction, slew limit, wind and
    turbulence) flies ACRO's rate targets; the fit on its synthetic log recovers the roll and
    pitch thrust slope and lag and the yaw slope within 2 SE or 10 %; a wrong plant is
    recovered as that plant, far from the right one.

    Blade flapping is off: the fit has no airspeed moment, and the preset's 0.029 N m s/m biases
    pitch τ by about +40 % (calibration.md). The wrong plant flies without turbulence: its loop,
    at half the gain and twice the lag, leaves the turbulence's response a third of the pitch
    rate's variance (R² 0.57-0.74), and over seeds 0-4 its pitch numbers scattered by ±50 %
    (slope 0.10-0.26, τ 0-0.32 s for 0.176 and 0.173 s), beyond what 22 s of ACRO can pin; calm,
    what is left is the fit's own model error."""
    records, params = log
    solo = dataclasses.replace(preset("solo"), flapping_n_m_s_m=0.0)
    plant = solo
    if wrong:
        tau_r, tau_p = solo.axis_time_constants_s
        plant = dataclasses.replace(
            solo,
            motor_time_constant_roll_s=2.0 * tau_r,
            motor_time_constant_pitch_s=2.0 * tau_p,
            thrust_slope_roll=0.5 * solo.thrust_slope_roll,
            thrust_slope_pitch=0.5 * solo.thrust_slope_pitch,
            thrust_slope_yaw=0.5 * solo.thrust_slope_yaw,
            wind=dataclasses.replace(solo.wind, turbulence_w20_m_s=0.0),
        )
    t_rate, targets, times = _acro(records)
    syn = synthetic.rate_loop_log(plant, t_rate, targets, times)
    fit, b_model = _fit(syn, params, plant)
    true = _plant_numbers(plant)
    for a, axis in enumerate(("roll", "pitch")):
        _close(fit.b[a] / b_model[a], fit.b_se[a] / b_model[a], true["slope"][a], f"{axis} slope")
        _close(fit.tau[a], fit.tau_se[a], true["tau"][a], f"{axis} tau")
    _close(fit.b[2] / b_model[2], fit.b_se[2] / b_model[2], true["slope"][2], "yaw slope")
    if wrong:  # and not the right plant's numbers
        right = _plant_numbers(solo)
        for a in range(3):
            assert fit.b[a] / b_model[a] < 0.7 * right["slope"][a]
        for a in range(2):
            assert fit.tau[a] > 1.5 * right["tau"][a]
