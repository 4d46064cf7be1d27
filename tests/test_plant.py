"""The plant's stages, each pinned to its physics: lag, IMU noise, mixer, reaction torque, drag,
flapping, estimator. Signs are checked on MuJoCo's own pose (world z-up, x north, y west; body
FLU), never only on solo-sim's Euler code."""

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from solo_sim import params
from solo_sim.plant.config import Battery, FirmwareMotors, PlantConfig
from solo_sim.plant.estimator import complementary_step
from solo_sim.plant.imu import BUTTERWORTH2_ENBW
from solo_sim.plant.motors import (
    S_PWM,
    S_SLEW,
    S_THRUST,
    allocate_firmware,
    firmware_mix,
    slew_limit,
    thrust_from_pwm,
)
from solo_sim.plant.pipeline import actuate, plant_vectors, sense_estimate
from solo_sim.plant.wind import WindConfig
from solo_sim.vehicle import VehicleConfig, build_vehicle

L, C = params.ARM_LENGTH_M, params.YAW_COEFFICIENT_M
MOTORS = FirmwareMotors(ref_thrust_n=9.0)
MASS = params.MASS_KG


def firmware_plant(**changes) -> PlantConfig:
    return dataclasses.replace(
        PlantConfig(preset="solo", frame="x", allocation="firmware", motors=MOTORS), **changes
    )


def vectors(cfg: PlantConfig, n: int = 1, control_hz: int = 400, physics_hz: int = 2000, seed=0):
    rng = np.random.default_rng(seed)
    return plant_vectors(cfg, L, C, MASS, control_hz, physics_hz, n, rng)


def thrusts_of(pwm: np.ndarray, v: float = MOTORS.battery_v_max) -> np.ndarray:
    m = MOTORS
    return np.array([thrust_from_pwm(p, v, m.pwm_min_us, m.pwm_max_us, m.thrust_expo,
                                     m.thrust_max_fraction, m.battery_v_max, m.ref_thrust_n)
                     for p in pwm])  # fmt: skip


def mix(tau=(0.0, 0.0, 0.0), thrust=MASS * 9.81, v_ratio=1.0):
    m = MOTORS
    pwm = np.zeros(4)
    limited = firmware_mix(*tau, thrust, v_ratio, L, C, m.pwm_min_us, m.pwm_max_us,
                           m.thrust_expo, m.thrust_max_fraction, m.ref_thrust_n,
                           m.yaw_headroom_us, pwm)  # fmt: skip
    return pwm, limited


def wrench(t: np.ndarray) -> tuple[float, float, float, float]:
    """Eq. 6 for the X frame in ArduCopter's motor order (FRD torques)."""
    a = L / math.sqrt(2.0)
    return (a * (t[1] + t[2] - t[0] - t[3]), a * (t[0] + t[2] - t[1] - t[3]),
            C * (t[0] + t[1] - t[2] - t[3]), float(t.sum()))  # fmt: skip


# --- the firmware mixer and thrust curve -------------------------------------------------------


@pytest.mark.parametrize("v_ratio", [1.0, 0.85])
def test_firmware_mixer_delivers_the_requested_wrench_inside_its_limits(v_ratio):
    tau = (0.3, -0.2, 0.05)
    pwm, limited = mix(tau, v_ratio=v_ratio)
    assert limited == 0.0
    got = wrench(thrusts_of(pwm, v_ratio * MOTORS.battery_v_max))
    np.testing.assert_allclose(got, (*tau, MASS * 9.81), rtol=1e-9, atol=1e-12)


def test_firmware_mixer_limits_and_says_so():
    pwm, limited = mix((50.0, 0.0, 0.0))
    assert limited == 1.0
    top = MOTORS.pwm_min_us + (MOTORS.pwm_max_us - MOTORS.pwm_min_us) * MOTORS.thrust_max_fraction
    assert np.all(pwm >= MOTORS.pwm_min_us) and np.all(pwm <= top + 1e-9)
    t = thrusts_of(pwm)
    assert wrench(t)[0] > 0.0  # still rolling the right way, as hard as it can


def test_thrust_curve_is_zero_at_the_bottom_and_ref_at_the_top():
    m = MOTORS
    top = m.pwm_min_us + (m.pwm_max_us - m.pwm_min_us) * m.thrust_max_fraction
    np.testing.assert_allclose(thrusts_of(np.array([m.pwm_min_us, top])), [0.0, m.ref_thrust_n])
    # Battery sag: the same PWM gives less thrust at a lower voltage.
    assert thrusts_of(np.array([1500.0]), 14.0)[0] < thrusts_of(np.array([1500.0]), 16.8)[0]


# --- signs on MuJoCo's own pose ----------------------------------------------------------------


def pose_after(ctrl: np.ndarray, qfrc: np.ndarray | None = None, steps: int = 100) -> np.ndarray:
    """Rotation matrix (columns: body x, y, z in the world) after holding ``ctrl`` and ``qfrc``
    on the X-frame model from rest."""
    v = build_vehicle(VehicleConfig(), "ideal", 0.001, "test", "x")
    d = mujoco.MjData(v.model)
    mujoco.mj_resetDataKeyframe(v.model, d, v.model.key("hover").id)
    for _ in range(steps):
        d.ctrl[:] = ctrl
        d.qfrc_applied[:] = 0.0 if qfrc is None else qfrc
        mujoco.mj_step(v.model, d)
    return d.xmat[v.model.body("base_link").id].reshape(3, 3)


@pytest.mark.parametrize(
    ("tau", "check"),
    [
        ((0.2, 0.0, 0.0), lambda r: r[2, 1] > 1e-4),  # roll: the left side (body +y) rises
        ((0.0, 0.2, 0.0), lambda r: r[2, 0] > 1e-4),  # pitch: the nose (body +x) rises
        ((0.0, 0.0, 0.05), lambda r: r[1, 0] < -1e-5),  # yaw: nose turns from north to east
    ],
)
def test_x_frame_mixer_signs_on_mujoco_pose(tau, check):
    pwm, _ = mix(tau)
    r = pose_after(thrusts_of(pwm))
    assert check(r), r


def test_x_frame_motor_positions_and_spin_directions():
    v = build_vehicle(VehicleConfig(), "ideal", 0.001, "test", "x")
    a = L / math.sqrt(2.0)
    # FLU positions: 1 front-right, 2 rear-left, 3 front-left, 4 rear-right.
    want = [(a, -a), (-a, a), (a, a), (-a, -a)]
    for k, (x, y) in enumerate(want):
        np.testing.assert_allclose(v.model.site(f"rotor{k + 1}").pos[:2], (x, y), atol=1e-12)
    # CCW rotors (1, 2) react clockwise seen from above: thrust 1 alone turns the nose east.
    r = pose_after(np.array([1.0, 0.0, 0.0, 0.0]) + MASS * 9.81 / 4, steps=50)
    assert r[1, 0] < 0.0


def test_spin_up_reaction_of_ccw_rotors_yaws_clockwise():
    cfg = firmware_plant(rotor_inertia_kg_m2=2.5e-5, motor_time_constant_s=0.02)
    pp, ps, _, wind = vectors(cfg)
    ps[S_PWM : S_PWM + 2] += 100.0  # speed up rotors 1 and 2 (CCW) only
    qpos = np.array([0, 0, 2, 1, 0, 0, 0.0])
    ctrl, qfrc = np.zeros(4), np.zeros(6)
    actuate(qpos, np.zeros(6), pp, ps, wind[0], np.zeros(3), ctrl, qfrc)
    # The spin-up part alone (the c T reaction is the actuators' gear): about FLU z-up it is
    # negative, i.e. positive (clockwise) about the paper's z-down.
    assert qfrc[5] < -1e-4
    r = pose_after(np.full(4, MASS * 9.81 / 4), qfrc=qfrc, steps=50)
    assert r[1, 0] < 0.0


# --- motor lag ---------------------------------------------------------------------------------


def test_motor_lag_step_response_is_first_order_with_the_configured_time_constant():
    tau, physics_hz = 0.03, 2000
    pp, ps, _, wind = vectors(firmware_plant(motor_time_constant_s=tau), physics_hz=physics_hz)
    t0 = ps[S_THRUST]
    ps[S_PWM : S_PWM + 4] = 1600.0
    target = thrusts_of(np.array([1600.0]))[0]
    qpos, ctrl, qfrc = np.array([0, 0, 2, 1, 0, 0, 0.0]), np.zeros(4), np.zeros(6)
    got = []
    for _ in range(200):
        actuate(qpos, np.zeros(6), pp, ps, wind[0], np.zeros(3), ctrl, qfrc)
        got.append(ctrl[0])
    t = np.arange(1, 201) / physics_hz
    np.testing.assert_allclose(got, target + (t0 - target) * np.exp(-t / tau), rtol=1e-12)
    assert got[59] == pytest.approx(target + (t0 - target) * math.exp(-1.0), rel=1e-9)  # at τ


def test_per_axis_lag_and_slope_act_on_the_x_frames_thrust_modes_alone():
    """A step with collective, roll and pitch parts at once: each mode of the four thrusts
    (±1 patterns of motors 1-4) follows its own exponential with its own factor, the yaw mode
    with the collective's lag, and equal lags with unit factors are the per-motor lag, bit for
    bit."""
    taus, slopes, physics_hz = (0.03, 0.012, 0.05), (0.4, 0.6, 0.7), 2000
    cfg = firmware_plant(motor_time_constant_s=taus[0], motor_time_constant_roll_s=taus[1],
                         motor_time_constant_pitch_s=taus[2], thrust_slope_roll=slopes[0],
                         thrust_slope_pitch=slopes[1], thrust_slope_yaw=slopes[2])  # fmt: skip
    pp, ps, _, wind = vectors(cfg, physics_hz=physics_hz)
    t0 = ps[S_THRUST]
    pwm = np.array([1500.0, 1640.0, 1700.0, 1450.0])
    ps[S_PWM : S_PWM + 4] = pwm
    target = thrusts_of(pwm)
    signs = np.array([[1, 1, 1, 1], [-1, 1, 1, -1], [1, -1, 1, -1], [1, 1, -1, -1]]) / 4.0
    want_mode = signs @ target * np.array([1.0, *slopes])
    qpos, ctrl, qfrc = np.array([0, 0, 2, 1, 0, 0, 0.0]), np.zeros(4), np.zeros(6)
    got = []
    for _ in range(200):
        actuate(qpos, np.zeros(6), pp, ps, wind[0], np.zeros(3), ctrl, qfrc)
        got.append(signs @ ctrl)
    got = np.array(got)
    t = np.arange(1, 201) / physics_hz
    start = np.array([t0, 0.0, 0.0, 0.0])
    for j, tau in enumerate((taus[0], taus[1], taus[2])):
        want = want_mode[j] + (start[j] - want_mode[j]) * np.exp(-t / tau)
        np.testing.assert_allclose(got[:, j], want, rtol=1e-9, atol=1e-12)
    assert min(abs(want_mode[1:])) > 0.05  # a real roll, pitch and yaw step
    np.testing.assert_allclose(got[:, 3], want_mode[3] + (0 - want_mode[3]) * np.exp(-t / taus[0]),
                               atol=1e-12)  # fmt: skip
    same = firmware_plant(motor_time_constant_s=0.03, motor_time_constant_roll_s=0.03)
    uniform = firmware_plant(motor_time_constant_s=0.03)
    out = []
    for c in (same, uniform):
        pp, ps, _, wind = vectors(c, physics_hz=physics_hz)
        ps[S_PWM : S_PWM + 4] = pwm
        for _ in range(50):
            actuate(qpos, np.zeros(6), pp, ps, wind[0], np.zeros(3), ctrl, qfrc)
        out.append(ctrl.copy())
    assert np.array_equal(out[0], out[1])


def test_latency_delays_the_pwm_by_whole_physics_steps():
    pp, ps, _, wind = vectors(firmware_plant(latency_s=0.002), physics_hz=2000)  # 4 steps
    base = ps[S_THRUST]
    ps[S_PWM : S_PWM + 4] = 1600.0
    qpos, ctrl, qfrc = np.array([0, 0, 2, 1, 0, 0, 0.0]), np.zeros(4), np.zeros(6)
    seen = []
    for _ in range(6):
        actuate(qpos, np.zeros(6), pp, ps, wind[0], np.zeros(3), ctrl, qfrc)
        seen.append(ctrl[0])
    np.testing.assert_allclose(seen[:4], base, rtol=1e-9)
    assert seen[4] == pytest.approx(thrusts_of(np.array([1600.0]))[0])


# --- IMU ---------------------------------------------------------------------------------------


def imu_series(cfg: PlantConfig, n: int, control_hz: int = 1000, seed: int = 3) -> np.ndarray:
    pp, ps, noise, _ = vectors(cfg, n, control_hz, control_hz, seed)
    qpos, qacc = np.array([0, 0, 2, 1, 0, 0, 0.0]), np.array([0, 0, 0, 0, 0, 0.0])
    x, xc, imu = np.zeros(9), np.zeros(9), np.zeros(6)
    out = np.empty((n, 6))
    for j in range(n):
        sense_estimate(qpos, np.zeros(6), qacc, pp, ps, noise[j], x, xc, imu)
        out[j] = imu
    return out


def test_imu_noise_std_and_spectrum_match_the_configured_density_and_filter():
    density, cutoff, rate = 0.01, 20.0, 1000
    cfg = dataclasses.replace(firmware_plant(), imu=True, gyro_noise_density_rad_s_rthz=density,
                              gyro_lowpass_hz=cutoff)  # fmt: skip
    g = imu_series(cfg, 2**17, rate)[:, 0]
    # Filtered white noise: variance S² ENBW (the statistic calibrate inverts).
    assert np.std(g) == pytest.approx(density * math.sqrt(BUTTERWORTH2_ENBW * cutoff), rel=0.03)
    seg = g[: 2**17].reshape(-1, 1024) * np.hanning(1024)
    psd = np.mean(np.abs(np.fft.rfft(seg, axis=1)) ** 2, axis=0)
    f = np.fft.rfftfreq(1024, 1.0 / rate)
    low = psd[(f > 2) & (f < 6)].mean()
    high = psd[(f > 55) & (f < 65)].mean()
    butterworth = 1.0 / (1.0 + (60.0 / cutoff) ** 4)  # |H(60 Hz)|² / |H(0)|², 2-pole
    assert high / low == pytest.approx(butterworth, rel=0.3)


def test_imu_reads_gravity_as_minus_g_down_and_bias_is_drawn_per_seed():
    cfg = dataclasses.replace(firmware_plant(), imu=True, gyro_bias_std_rad_s=0.01)
    a = imu_series(cfg, 10, seed=1)
    b = imu_series(cfg, 10, seed=2)
    np.testing.assert_allclose(a[-1, 3:], (0.0, 0.0, -params.GRAVITY_M_S2), atol=1e-9)
    assert not np.allclose(a[-1, :3], b[-1, :3])
    np.testing.assert_array_equal(a, imu_series(cfg, 10, seed=1))


# --- estimator ---------------------------------------------------------------------------------


def test_estimator_converges_and_removes_a_constant_gyro_bias():
    est, bias = np.array([0.2, -0.1, 0.3]), np.zeros(3)
    true_bias = np.array([0.02, -0.01, 0.015])
    dt = 0.0025
    g = params.GRAVITY_M_S2
    for _ in range(int(300 / dt)):
        complementary_step(est, bias, *true_bias, 0.0, 0.0, -g, 0.0, 0.2, 0.01, dt)
    np.testing.assert_allclose(est, 0.0, atol=2e-3)
    np.testing.assert_allclose(bias, true_bias, rtol=0.05)


def test_estimator_without_integral_keeps_the_bias_over_kp_error():
    est, bias = np.zeros(3), np.zeros(3)
    for _ in range(40000):
        complementary_step(est, bias, 0.02, 0.0, 0.0, 0.0, 0.0, -9.81, 0.0, 0.2, 0.0, 0.0025)
    assert est[0] == pytest.approx(0.02 / 0.2, rel=0.02)  # the proportional filter's known bias


# --- air ---------------------------------------------------------------------------------------


def air_forces(velocity_world_mj, wind_ned=(0.0, 0.0, 0.0), drag=0.3, flap=0.01):
    cfg = firmware_plant(rotor_drag_n_s_m=drag, flapping_n_m_s_m=flap,
                         wind=WindConfig(mean_ned_m_s=wind_ned))  # fmt: skip
    pp, ps, _, wind = vectors(cfg)
    qfrc, ctrl = np.zeros(6), np.zeros(4)
    qvel = np.zeros(6)
    qvel[:3] = velocity_world_mj
    actuate(np.array([0, 0, 2, 1, 0, 0, 0.0]), qvel, pp, ps, wind[0], np.zeros(3), ctrl, qfrc)
    return qfrc


def test_rotor_drag_opposes_the_airspeed_and_scales_linearly():
    north = air_forces((2.0, 0.0, 0.0))  # MuJoCo world x is north
    assert north[0] == pytest.approx(-0.3 * 2.0, rel=1e-9)
    assert air_forces((4.0, 0.0, 0.0))[0] == pytest.approx(2 * north[0])
    # Standing in a 2 m/s wind towards the north is flying 2 m/s south through the air.
    assert air_forces((0.0, 0.0, 0.0), wind_ned=(2.0, 0.0, 0.0))[0] == pytest.approx(-north[0])
    # Climbing is not in the rotor plane: no force.
    assert air_forces((0.0, 0.0, 2.0))[2] == 0.0


def test_blade_flapping_pitches_the_nose_up_when_flying_forward():
    qfrc = air_forces((3.0, 0.0, 0.0), drag=0.0)
    r = pose_after(np.full(4, MASS * 9.81 / 4), qfrc=qfrc, steps=100)
    assert r[2, 0] > 1e-5  # nose up, away from the relative wind
    qfrc = air_forces((0.0, -3.0, 0.0), drag=0.0)  # world -y is east: flying to the right
    r = pose_after(np.full(4, MASS * 9.81 / 4), qfrc=qfrc, steps=100)
    assert r[2, 1] < -1e-5  # rolls left: the left side goes down, away from the wind


def test_slew_limit_slows_rises_above_1330_us_and_lets_falls_through():
    """AP_MotorsMatrix::output_armed_stabilizing (ae3192b8): a tracker follows the PWM by at most
    6 µs per update either way, never below 1330 - 6 µs, and the PWM sent is at most the
    tracker. Hand-stepped: (asked, tracker before) -> (sent, tracker after)."""
    steps = [
        ((1500.0, 1400.0), (1406.0, 1406.0)),  # a rise: 6 µs
        ((1500.0, 1406.0), (1412.0, 1412.0)),
        ((1300.0, 1412.0), (1300.0, 1406.0)),  # a fall goes through; the tracker lags down
        ((1410.0, 1406.0), (1410.0, 1410.0)),  # within a step of the tracker: unlimited
        ((1200.0, 1324.0), (1200.0, 1324.0)),  # the tracker's floor, 1330 - 6
        ((1340.0, 1324.0), (1330.0, 1330.0)),  # a rise from low PWM is slewed from 1324
    ]
    for (asked, tracker), want in steps:
        assert slew_limit(asked, tracker, 6.0) == pytest.approx(want, abs=1e-12)


def test_allocation_slews_a_torque_step_and_says_so():
    pp, ps, _, _ = vectors(firmware_plant())
    pwm = np.zeros(4)
    hover = ps[S_SLEW]
    assert allocate_firmware(0.0, 0.0, 0.0, MASS * 9.81, pp, ps, pwm) == 0.0
    np.testing.assert_allclose(pwm, hover, atol=1e-9)
    # A 0.3 N m roll step asks motors 2 and 3 tens of µs higher at once: 6 µs per 400 Hz tick.
    asked = mix((0.3, 0.0, 0.0))[0]
    assert asked[1] - hover > 20.0
    assert allocate_firmware(0.3, 0.0, 0.0, MASS * 9.81, pp, ps, pwm) == 1.0
    assert pwm[1] == pytest.approx(hover + 6.0) and pwm[2] == pytest.approx(hover + 6.0)
    np.testing.assert_allclose(pwm[[0, 3]], asked[[0, 3]], atol=1e-9)  # the falls go through
    assert ps[S_PWM + 1] == pwm[1]


# --- battery -----------------------------------------------------------------------------------


def test_battery_sags_with_current_and_discharge():
    b = Battery(16.0, 0.05, 1e-3, 1.0, 0.5)
    pp, ps, _, wind = vectors(firmware_plant(battery=b))
    from solo_sim.plant.battery import S_I, S_MAH, S_V

    v0 = ps[S_V]
    assert v0 == pytest.approx(16.0 - 0.05 * ps[S_I])
    qpos, ctrl, qfrc = np.array([0, 0, 2, 1, 0, 0, 0.0]), np.zeros(4), np.zeros(6)
    ps[S_PWM : S_PWM + 4] = 1800.0
    for _ in range(2000):
        actuate(qpos, np.zeros(6), pp, ps, wind[0], np.zeros(3), ctrl, qfrc)
    assert ps[S_V] < v0 and ps[S_MAH] > 0.0
    assert ps[S_V] == pytest.approx(16.0 - 1e-3 * ps[S_MAH] - 0.05 * ps[S_I])


def _fly_battery(b: Battery, thrust_n: float, seconds: float):
    """The firmware's allocation at 400 Hz and the battery at 2 kHz, level, for ``seconds``."""
    pp, ps, _, wind = vectors(firmware_plant(battery=b))
    qpos, ctrl, qfrc, pwm = np.array([0, 0, 2, 1, 0, 0, 0.0]), np.zeros(4), np.zeros(6), np.zeros(4)
    for _ in range(round(seconds * 400)):
        allocate_firmware(0.0, 0.0, 0.0, thrust_n, pp, ps, pwm)
        for _ in range(5):
            actuate(qpos, np.zeros(6), pp, ps, wind[0], np.zeros(3), ctrl, qfrc)
    return pp, ps


def test_firmware_battery_resistance_first_update_is_the_firmwares_formula():
    """AP_Motors::update_battery_resistance: resting pair = the battery at its idle current;
    at or above hover R += 0.05 (ratio - R) per update, below hover R = ratio."""
    from solo_sim.plant.battery import S_I, S_V
    from solo_sim.plant.resting_voltage import S_R, S_TICKS, resting_voltage

    b = Battery(16.0, 0.05, 0.0, 1.0, 0.5)
    pp, ps, _, _ = vectors(firmware_plant(battery=b))
    v, i = ps[S_V], ps[S_I]
    ratio = (16.0 - 0.05 * 1.0 - v) / (i - 1.0)
    assert ratio == pytest.approx(0.05, rel=1e-12)  # this battery's (V, I) lie on its line
    assert resting_voltage(pp, ps, MASS * 9.81) == pytest.approx(v + i * 0.05 * ratio)
    assert ps[S_R] == pytest.approx(0.05 * ratio) and ps[S_TICKS] == 1.0
    assert resting_voltage(pp, ps, 0.5 * MASS * 9.81) == pytest.approx(v + i * ratio)
    assert ps[S_TICKS] == 1.0


def test_firmware_battery_resistance_converges_on_a_sagging_battery_then_freezes():
    from solo_sim.plant.battery import S_I, S_V
    from solo_sim.plant.resting_voltage import S_R, S_TICKS, resting_voltage

    b = Battery(16.0, 0.05, 2e-3, 1.0, 0.5)  # R 0.05 ohm, 2 mV/mAh of discharge
    pp, ps = _fly_battery(b, 1.3 * MASS * 9.81, 0.5)
    # 200 updates of 0.05: converged (0.95^200 = 3.5e-5) on the ratio, which the discharge since
    # the resting pair (about 3 mAh, 6 mV over 21 A) biases by well under 1 %.
    assert ps[S_R] == pytest.approx(0.05, rel=0.01)
    estimate = resting_voltage(pp, ps, 1.3 * MASS * 9.81)
    assert estimate == pytest.approx(ps[S_V] + ps[S_I] * ps[S_R])
    pp, ps = _fly_battery(b, 1.3 * MASS * 9.81, 2.0)
    assert ps[S_TICKS] == 400.0  # learning stops after 400 updates (1 s at 400 Hz)
    frozen = ps[S_R]
    resting_voltage(pp, ps, 1.3 * MASS * 9.81)
    assert ps[S_R] == frozen


def test_firmware_battery_resistance_is_not_learnt_below_twice_the_resting_current():
    """The firmware learns only while I > 2 I_rest: with a 10 A idle draw and a 14 A hover it
    never does, and compensates for the sagged voltage itself."""
    from solo_sim.plant.battery import S_I, S_V
    from solo_sim.plant.resting_voltage import S_R, resting_voltage

    b = Battery(16.0, 0.05, 0.0, 10.0, 0.147)
    pp, ps, _, _ = vectors(firmware_plant(battery=b))
    assert ps[S_I] < 20.0
    assert resting_voltage(pp, ps, MASS * 9.81) == ps[S_V]
    assert ps[S_R] == 0.0


LAYOUT = """
import importlib, json, sys
importlib.import_module(sys.argv[1])
from solo_sim.plant.layout import PARAMS, STATE
print(json.dumps([PARAMS.slots, STATE.slots]))
"""


def test_the_plant_layout_is_the_same_whichever_stage_is_imported_first():
    """Compiled stages bake their slot offsets in: a process that imported one stage module
    before the others must lay the vectors out exactly as any other process does."""
    import json
    import subprocess
    import sys

    from solo_sim.plant.layout import PARAMS, STAGES, STATE

    seen = set()
    for first in [f"solo_sim.plant.{s}" for s in reversed(STAGES)] + ["solo_sim.sim"]:
        r = subprocess.run([sys.executable, "-c", LAYOUT, first], capture_output=True,
                           text=True, timeout=120, check=True)  # fmt: skip
        seen.add(r.stdout)
    assert seen == {json.dumps([PARAMS.slots, STATE.slots]) + "\n"}
    for layout in (PARAMS, STATE):
        covered = sorted(k for off, n in layout.slots.values() for k in range(off, off + n))
        assert covered == list(range(layout.size))  # no gap, no overlap
    # Each stage's slots carry its name, so a reader of a vector knows whose slot it is.
    stages = {name.split(".")[0] for name in {**PARAMS.slots, **STATE.slots} if "." in name}
    assert stages == set(STAGES)


def test_a_slot_claimed_twice_is_refused():
    from solo_sim.plant.layout import Layout

    layout = Layout("test vector")
    assert (layout.claim("a", 3), layout.claim("b")) == (0, 3)
    with pytest.raises(ValueError, match="test vector: slot 'a' claimed twice"):
        layout.claim("a")


def test_per_axis_thrust_mode_keys_set_the_plant_and_need_the_x_frame(tmp_path):
    from solo_sim.errors import InputError
    from solo_sim.scenario import load_scenario

    scn = tmp_path / "modes.toml"
    scn.write_text(
        '[plant]\npreset = "solo"\nthrust_slope_roll = 0.5\nmotor_time_constant_pitch_s = 0.04\n'
    )
    plant = load_scenario(scn).plant
    assert plant.thrust_slope_roll == 0.5
    assert plant.axis_time_constants_s == (plant.motor_time_constant_roll_s, 0.04)
    scn.write_text('[plant]\npreset = "paper"\nthrust_slope_yaw = 0.5\n')
    with pytest.raises(InputError) as err:
        load_scenario(scn)
    assert str(err.value) == (
        f"{scn}: plant.thrust_slope_yaw: the per-axis thrust modes are the X frame's "
        '(set frame = "x")'
    )
    scn.write_text('[plant]\npreset = "solo"\nthrust_slope_pitch = 0.0\n')
    with pytest.raises(InputError, match=r"plant\.thrust_slope_pitch: must be > 0"):
        load_scenario(scn)
