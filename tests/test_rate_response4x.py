"""The rate response on ArduCopter 4.x logs: 4.x's mixer (calibration/mixer4x.py) on inputs
whose answer is known, and the closed-loop fit (calibration/rate_response4x.py) recovering its
own model from noisy 50 Hz gyro snapshots. The known plant itself: tests/test_known_truth.py."""

import dataclasses
import math

import numpy as np
import pytest

from solo_sim.calibration import rate_response4x as r4
from solo_sim.calibration.compat import RECORD_TYPES_4X, params_as_33, records_as_33
from solo_sim.calibration.mixer4x import (
    FACTORS_4X,
    air_density_ratio,
    compensation_gain,
    mix_4x,
)
from solo_sim.calibration.rate_response import _at, fit_rate_response
from solo_sim.calibration.windows import Windows
from solo_sim.errors import InputError
from solo_sim.params import ARM_LENGTH_M, YAW_COEFFICIENT_M
from solo_sim.plant.motors import thrust_from_pwm, wrench_from_x_thrusts
from solo_sim.validation import flightlog

from .conftest import REPO

LOG = REPO / "data" / "sitl-solo" / "solo_sitl_seed22.bin"
ROLL_BURST_S = (93.54, 103.54)  # the log's first ACRO stretch, roll doublets
# The solo's 4.x motor parameters (src/solo_sim/sitl/solo.parm, the log's PARMs).
SPIN_MIN, SPIN_MAX, PWM_MIN, PWM_MAX, HEADROOM_US = 0.13, 0.94, 1000.0, 1900.0, 200.0


def _mix(roll=0.0, pitch=0.0, yaw=0.0, throttle=0.3, gain=1.0, expo=0.0, frame="x"):
    pwm = np.zeros(4)
    limited = mix_4x(roll, pitch, yaw, throttle, throttle, 1.0, gain, 1.0, 1.0, expo, SPIN_MIN,
                     SPIN_MAX, PWM_MIN, PWM_MAX, HEADROOM_US, FACTORS_4X[frame], pwm)  # fmt: skip
    return pwm, limited


def _pwm_of(thrust):
    """The PWM of a thrust demand on a linear curve (MOT_THST_EXPO 0) at full battery."""
    return PWM_MIN + (PWM_MAX - PWM_MIN) * (SPIN_MIN + (SPIN_MAX - SPIN_MIN) * thrust)


@pytest.mark.parametrize("gain", [1.0, 1.0 / 0.94])
def test_roll_moves_each_motor_by_half_the_output_times_the_gain(gain):
    """ROut 0.1 at throttle 0.3: motor 1 (front right) and 4 (rear right) lose 0.5 x 0.1 x gain
    of full thrust, 2 and 3 (the left side) gain it, the throttle scaled by the gain too."""
    pwm, limited = _mix(roll=0.1, gain=gain)
    assert limited == 0.0
    side = np.array([-1.0, 1.0, 1.0, -1.0])
    want = _pwm_of(0.3 * gain + side * 0.5 * 0.1 * gain)
    np.testing.assert_allclose(pwm, want, rtol=0, atol=1e-9)
    assert pwm[0] < _pwm_of(0.3 * gain) < pwm[1]


@pytest.mark.parametrize(("axis", "moved"), [("roll", (-1.0, 1.0, 0.0, 0.0)),
                                             ("pitch", (0.0, 0.0, 1.0, -1.0))])  # fmt: skip
def test_on_the_plus_frame_an_output_moves_only_its_axis_pair_by_half_of_it(axis, moved):
    """4.x's Quad + (FRAME_TYPE 0; motors 1 right, 2 left, 3 front, 4 back): ROut 0.1 takes 0.05
    of full thrust from the right motor and gives it to the left (a right roll, + in FRD); POut
    0.1 raises the front and lowers the back (nose up, + in FRD); the other pair is untouched.
    """
    pwm, limited = _mix(**{axis: 0.1}, frame="plus")
    assert limited == 0.0
    np.testing.assert_allclose(pwm, _pwm_of(0.3 + 0.5 * 0.1 * np.array(moved)), rtol=0,
                               atol=1e-9)  # fmt: skip


def test_the_4x_factors_are_3_3s_normalised_to_a_half():
    """normalise_rpy_factors: the X frame's ±√½ become ±0.5, yaw's ±1 too; the + frame's roll
    and pitch pairs ±1 become ±0.5 and its zeros stay."""
    x, plus = FACTORS_4X["x"], FACTORS_4X["plus"]
    assert np.max(np.abs(x)) == 0.5 and np.all(np.abs(x) == 0.5)
    np.testing.assert_array_equal(plus[:8], [-0.5, 0.5, 0, 0, 0, 0, 0.5, -0.5])
    np.testing.assert_array_equal(plus[8:], x[8:])


def test_a_roll_output_rolls_the_plant_right_by_the_thrust_it_asks_for():
    """Through the thrust curve (MOT_THST_EXPO 0.8) and the plant's thrust model, ROut 0.02 is
    a right roll (+ in FRD) of 4 x (l/√2) x 0.5 x 0.02 x F_ref: the firmware's curve is the
    plant's but for MOT_SPIN_MIN/MAX's PWM range against the plant's (0.99 of it)."""
    f_ref, expo = 14.538, 0.8
    torques = []
    for roll in (-0.02, 0.02):
        pwm, _ = _mix(roll=roll, throttle=0.25, expo=expo)
        t = [thrust_from_pwm(p, 16.8, 1117.0, 1900.0, expo, 0.94, 16.8, f_ref) for p in pwm]
        torques.append(wrench_from_x_thrusts(*t, ARM_LENGTH_M, YAW_COEFFICIENT_M)[0])
    per_output = (torques[1] - torques[0]) / 0.04
    want = 4.0 * ARM_LENGTH_M / math.sqrt(2.0) * 0.5 * f_ref
    assert per_output > 0
    assert per_output == pytest.approx(want, rel=0.02)


def test_yaw_is_cut_to_the_headroom_then_scaled_into_the_room_at_low_throttle():
    """At throttle 0.05 a yaw of 0.5 is cut to MOT_YAW_HEADROOM's 0.2 (±0.1 per motor), and
    since the CW pair would then go 0.05 below zero, everything is scaled by 0.05 / 0.1: the
    CCW pair (1, 2) at 0.1 of full thrust, the CW pair (3, 4) at 0."""
    pwm, limited = _mix(yaw=0.5, throttle=0.05)
    assert limited == 1.0
    np.testing.assert_allclose(pwm, _pwm_of(np.array([0.1, 0.1, 0.0, 0.0])), atol=1e-9)


@pytest.mark.parametrize(
    "alt_m, density_kg_m3", [(0.0, 1.2250), (500.0, 1.1673), (1000.0, 1.1117), (2000.0, 1.0066)]
)
def test_air_density_ratio_is_the_standard_atmospheres(alt_m, density_kg_m3):
    """The ISA's tabulated density (kg/m³) over sea level's, to its 4 digits."""
    assert air_density_ratio(np.array(alt_m)) == pytest.approx(density_kg_m3 / 1.225, abs=1e-4)


def test_the_compensation_gain_is_one_over_lift_max_and_density_within_its_range():
    lift = np.array([1.0, 0.8, 0.8, 0.8])
    rho = np.array([0.94, 0.94, 0.2, 1.4])
    want = [1 / 0.94, 1 / (0.8 * 0.94), 1 / 0.8, 1 / (0.8 * 1.25)]  # 0.2: ignored; 1.4: clamped
    np.testing.assert_allclose(compensation_gain(lift, rho), want, rtol=1e-12)


@pytest.fixture(scope="module")
def roll_burst():
    records = records_as_33(flightlog.read_records(LOG, RECORD_TYPES_4X))
    params = params_as_33(flightlog.read_params(LOG))
    windows = Windows((58.04, 92.54), (ROLL_BURST_S,))
    seg = r4.Segment4x.of(records, ROLL_BURST_S, windows, params, 14.54)
    return seg, params


def test_the_closed_loop_fit_recovers_its_own_model_from_noisy_50_hz_snapshots(roll_burst):
    """The fit's model flown at known slopes and lags on the log's own targets and mixer
    inputs, white noise on the 50 Hz gyro: each slope and lag comes back within 2 SE, from a
    start at the thrust model's (slope 1)."""
    seg, params = roll_burst
    prm = r4.pid_vector_4x(params)
    s_true, tau_true = np.array([0.42, 0.33, 0.65]), np.array([0.05, 0.09, 0.03])
    gyro, _ = r4.simulate_4x(seg, prm, 20.0, s_true, tau_true)
    rng = np.random.default_rng(22)
    noisy = _at(seg, gyro, seg.t_gyro) + rng.normal(0.0, 0.01, (len(seg.t_gyro), 3))
    fit = fit_rate_response([dataclasses.replace(seg, gyro=noisy)], prm, 20.0, np.ones(3),
                            sim=r4.simulate_4x)  # fmt: skip
    for a in range(3):
        assert 0 < fit.b_se[a] < 0.1 * s_true[a]
        assert abs(fit.b[a] - s_true[a]) <= 2.0 * fit.b_se[a], (a, fit.b[a], fit.b_se[a])
        assert abs(fit.tau[a] - tau_true[a]) <= 2.0 * fit.tau_se[a], (a, fit.tau, fit.tau_se)


def test_a_pid_term_the_model_leaves_out_is_refused(roll_burst):
    _, params = roll_burst
    assert r4.pid_vector_4x(params).shape == (3, r4.N_PID)
    with pytest.raises(InputError, match="ATC_RAT_PIT_SMAX"):
        r4.pid_vector_4x({**params, "ATC_RAT_PIT_SMAX": 50.0})
