"""The pid's firmware stages against hand-computed values from the formulas of the log's firmware
(3drobotics/ardupilot-solo at ae3192b8, AC_AttitudeControl.cpp and AC_PID.cpp): the square-root
angle controller and its acceleration limits, the precession terms, the output limits, the yaw
input filter."""

import dataclasses
import math

import numpy as np
import pytest

from solo_sim.controllers.base import OUT_SIZE
from solo_sim.controllers.pid import CDS_PER_RAD_S, PID, angle_accel_limits, sqrt_controller

DT = 1.0 / 400.0
CD = math.pi / 18000.0  # rad per centidegree
GAINS = PID.default_gains()
LOITER = dataclasses.replace(GAINS, loiter_mode=1.0)


def tick(x, ref=None, gains=LOITER, state=None):
    ctl = PID(DT, gains=gains)
    st = ctl.initial_state() if state is None else state
    out = np.full(OUT_SIZE, np.nan)
    ref = np.zeros(9) if ref is None else np.asarray(ref, float)
    PID.kernel(np.asarray(x, float), ref, ctl.parameter_vector(), st, out)
    return out, st


def first_tick_output(axis: int, rate_target_rad_s: float, rate_rad_s: float = 0.0) -> float:
    """rate_bf_to_motor_* on a first tick (no D yet): (P e + I e dt), in N m of the pid's unit."""
    e = (rate_target_rad_s - rate_rad_s) * CDS_PER_RAD_S
    total = GAINS.rate_p[axis] * e + GAINS.rate_i[axis] * e * DT
    return total / 4500.0 * GAINS.torque_full_scale_n_m[axis]


def firmware_sqrt(error, p, lim):
    """sqrt_controller as written in AC_AttitudeControl.cpp."""
    linear = lim / p**2
    if error > linear:
        return math.sqrt(2.0 * lim * (error - linear / 2.0))
    if error < -linear:
        return -math.sqrt(2.0 * lim * (-error - linear / 2.0))
    return error * p


def test_the_angle_controllers_acceleration_is_half_atc_accel_max_within_its_limits():
    # The Solo's ATC_ACCEL_R/P/Y_MAX = 72000, 72000, 12600 cdeg/s²: 36000 on roll and pitch, and
    # yaw's 6300 raised to AC_ATTITUDE_ACCEL_Y_CONTROLLER_MIN = 18000.
    assert angle_accel_limits(GAINS.accel_max_cdeg_s2) == (36000.0, 36000.0, 18000.0)
    assert angle_accel_limits((200000.0, 10000.0, 100000.0)) == (72000.0, 36000.0, 36000.0)


@pytest.mark.parametrize("error", [-0.3, -0.05, 0.0, 0.01, 0.069, 0.07, 0.3])
def test_sqrt_controller_is_the_firmwares(error):
    lim = 36000.0 * CD
    assert sqrt_controller(error, 9.5, lim) == pytest.approx(firmware_sqrt(error, 9.5, lim))


@pytest.mark.parametrize("roll_error_deg", [2.0, 10.0, -25.0])
def test_loiter_roll_error_becomes_a_square_root_rate_target(roll_error_deg):
    """Loiter's form: STB_RLL_P x error below 36000/9.5² cdeg = 3.99 deg, the square root
    beyond (at 10 deg: 63.4 deg/s where a linear P would ask 95)."""
    e = math.radians(roll_error_deg)
    out, _ = tick(np.zeros(9), ref=[e, 0, 0, 0, 0, 0, 0, 0, 0])
    lim = 36000.0 * CD
    target = firmware_sqrt(e, 9.5, lim)
    assert out[0] == pytest.approx(first_tick_output(0, target), rel=1e-9)
    if abs(roll_error_deg) > 4.0:
        assert abs(target) < 9.5 * abs(e)
    else:
        assert target == pytest.approx(9.5 * e)
    assert out[1] == 0.0


def test_loiter_pitch_and_yaw_use_their_own_gain_and_limit():
    ep, ey = math.radians(8.0), math.radians(7.0)
    out, _ = tick(np.zeros(9), ref=[0, ep, ey, 0, 0, 0, 0, 0, 0])
    q = firmware_sqrt(ep, 8.0, 36000.0 * CD)  # linear within 5.6 deg: sqrt here
    r = firmware_sqrt(ey, 7.0, 18000.0 * CD)  # linear within 3.7 deg: sqrt here
    assert q < 8.0 * ep and r < 7.0 * ey
    assert out[1] == pytest.approx(first_tick_output(1, q), rel=1e-9)
    assert out[2] == pytest.approx(first_tick_output(2, r), rel=1e-9)


def test_the_shaped_form_applies_the_square_root_to_the_angle_error_too():
    # Attitude 20 deg off the (already reached) shaped target: the rate target is the square
    # root of the error, not STB_RLL_P x error.
    gains = dataclasses.replace(GAINS, rate_d=(0.0, 0.0, 0.0))  # keep the output unclamped
    st = PID(DT, gains=gains).initial_state()
    st[15] = 1.0  # started, target at zero
    phi = math.radians(-20.0)
    out, _ = tick([phi, 0, 0, 0, 0, 0, 0, 0, 0], gains=gains, state=st)
    target = firmware_sqrt(-phi, 9.5, 36000.0 * CD)
    e = target * CDS_PER_RAD_S
    total = GAINS.rate_p[0] * e + GAINS.rate_i[0] * e * DT
    assert abs(total) < 5000.0
    assert out[0] == pytest.approx(total / 4500.0 * GAINS.torque_full_scale_n_m[0], rel=1e-9)


def test_precession_terms_add_the_angle_error_times_the_yaw_rate():
    """update_rate_bf_targets: p += e_q r, q -= e_p r (r from the gyro)."""
    ep, eq, r = 0.02, -0.01, 0.5  # rad, rad, rad/s; small errors: linear region
    # Level attitude, yawing at r with a yaw reference rate of r (no yaw error, no yaw output
    # needed beyond the rate loop's own), roll and pitch references ep, eq.
    x = [0, 0, 0, 0, 0, r, 0, 0, r]
    out, _ = tick(x, ref=[ep, eq, 0, 0, 0, 0, 0, 0, 0])
    assert out[0] == pytest.approx(first_tick_output(0, 9.5 * ep + eq * r), rel=1e-9)
    assert out[1] == pytest.approx(first_tick_output(1, 8.0 * eq - ep * r), rel=1e-9)
    # Without the yaw rate the same errors give the plain P targets.
    out0, _ = tick([0] * 9, ref=[ep, eq, 0, 0, 0, 0, 0, 0, 0])
    assert out0[1] == pytest.approx(first_tick_output(1, 8.0 * eq), rel=1e-9)
    assert out[1] != pytest.approx(out0[1])


def test_rate_mode_targets_get_no_precession_terms():
    # rate_mode's targets are the firmware's formed RDes/PDes/YDes: taken as they come.
    gains = dataclasses.replace(GAINS, rate_mode=1.0)
    r = 0.5
    out, _ = tick([0.02, -0.01, 0, 0, 0, r, 0, 0, r], ref=[0, 0, 0, 0.1, -0.2, r, 0, 0, 0],
                  gains=gains)  # fmt: skip
    assert out[0] == pytest.approx(first_tick_output(0, 0.1), rel=1e-9)
    assert out[1] == pytest.approx(first_tick_output(1, -0.2), rel=1e-9)
    assert out[2] == 0.0


def test_roll_and_pitch_clamp_at_5000_and_yaw_at_4500():
    out, _ = tick([0, 0, 0, -50.0, 50.0, -50.0, 0, 0, 0], gains=dataclasses.replace(GAINS,
                  rate_mode=1.0))  # fmt: skip
    fs = GAINS.torque_full_scale_n_m
    assert out[0] == pytest.approx(5000.0 / 4500.0 * fs[0])
    assert out[1] == pytest.approx(-5000.0 / 4500.0 * fs[1])
    assert out[2] == pytest.approx(fs[2])


def test_the_yaw_rate_error_is_low_passed_before_p_i_and_d():
    """set_input_filter_all at RATE_YAW_FILT_HZ (7.6 Hz): the first tick takes the error as it
    is, the next moves the filtered error by alpha of the change; P and I act on it."""
    gains = dataclasses.replace(GAINS, rate_mode=1.0)
    e1, e2 = 0.1, 0.3  # rad/s yaw-rate errors on two ticks
    out1, st = tick(np.zeros(9), ref=[0, 0, 0, 0, 0, e1, 0, 0, 0], gains=gains)
    assert out1[2] == pytest.approx(first_tick_output(2, e1), rel=1e-9)
    out2, _ = tick(np.zeros(9), ref=[0, 0, 0, 0, 0, e2, 0, 0, 0], gains=gains, state=st)
    a = DT / (DT + 1.0 / (2.0 * math.pi * 7.6))
    f1 = e1 * CDS_PER_RAD_S
    f2 = f1 + a * (e2 - e1) * CDS_PER_RAD_S
    g = GAINS
    total = g.rate_p[2] * f2 + g.rate_i[2] * (f1 + f2) * DT + g.rate_d[2] * (f2 - f1) / DT
    assert out2[2] == pytest.approx(total / 4500.0 * GAINS.torque_full_scale_n_m[2], rel=1e-7)
    # Roll keeps its raw error for P and I and filters only D (set_input_filter_d).
    _, st = tick(np.zeros(9), ref=[0, 0, 0, e1, 0, 0, 0, 0, 0], gains=gains)
    out2r, _ = tick(np.zeros(9), ref=[0, 0, 0, e2, 0, 0, 0, 0, 0], gains=gains, state=st)
    r1, r2 = e1 * CDS_PER_RAD_S, e2 * CDS_PER_RAD_S
    a_rp = DT / (DT + 1.0 / (2.0 * math.pi * GAINS.rate_filt_hz[0]))
    total = (GAINS.rate_p[0] * r2 + GAINS.rate_i[0] * (r1 + r2) * DT
             + GAINS.rate_d[0] * a_rp * (r2 - r1) / DT)  # fmt: skip
    assert out2r[0] == pytest.approx(total / 4500.0 * GAINS.torque_full_scale_n_m[0], rel=1e-9)
