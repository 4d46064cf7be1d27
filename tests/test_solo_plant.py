"""The plant pipeline end to end: the paper plant is the identity, the solo elements are
seeded and deterministic, and the log carries the plant's channels."""

import math

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

import solo_sim
from solo_sim.metrics import PWM_TOLERANCE_US, format_table
from solo_sim.plant.motors import thrust_from_pwm
from solo_sim.runner import run_scenario
from solo_sim.scenario import with_overrides
from solo_sim.sim import run
from solo_sim.trace import INDEX

from .conftest import REPO, scenario_from

# Every element on, on top of the paper preset, so the test needs no calibration file.
ALL_ON = """
duration_s = 1.0
[reference]
roll_deg = [[0.2, 5.0]]
[controller]
name = "{ctl}"
[plant]
frame = "x"
allocation = "firmware"
imu = true
gyro_noise_density_rad_s_rthz = 0.003
accel_noise_density_m_s2_rthz = 0.05
gyro_bias_std_rad_s = 0.003
gyro_lowpass_hz = 20.0
accel_lowpass_hz = 20.0
estimator = "complementary"
motor_time_constant_s = 0.03
rotor_inertia_kg_m2 = 2.5e-5
latency_s = 0.001
wind_mean_ned_m_s = [1.0, 0.5, 0.0]
turbulence_w20_m_s = 1.5
rotor_drag_n_s_m = 0.3
flapping_n_m_s_m = 0.01
"""


def all_on(ctl: str = "pid", seed: int = 0):
    return with_overrides(scenario_from(ALL_ON.format(ctl=ctl)), seed=seed)


def test_paper_plant_hands_the_controller_the_truth_and_has_no_motors():
    tr = run(scenario_from("duration_s = 0.3\n")).trace
    for a in ("roll", "pitch", "yaw", "p", "q", "r", "roll_rate", "pitch_rate", "yaw_rate"):
        np.testing.assert_array_equal(tr[f"est_{a}"], tr[a])
    assert np.all(np.isnan(tr["rotor_pwm1"])) and np.all(np.isnan(tr["battery_v"]))
    assert np.all(tr["wind_n"] == 0.0)


@pytest.mark.parametrize("ctl", ["pid", "atsmc"])
def test_every_element_on_flies_and_the_controller_sees_the_estimate(ctl):
    res = run(all_on(ctl))
    assert res.status == "ok", res.reason
    tr = res.trace
    err = np.degrees(tr["est_roll"] - tr["roll"])
    assert 0.0 < np.max(np.abs(err)) < 3.0  # an estimate, not the truth, and a close one
    assert np.all((tr["rotor_pwm1"] >= 1117.0) & (tr["rotor_pwm1"] <= 1900.0))
    assert np.std(tr["wind_n"]) > 0.005  # turbulence (exactly 0 in calm air)
    assert abs(np.degrees(tr["roll"][-1]) - 5.0) < 2.5, ctl


def test_same_seed_same_run_different_seed_different_noise():
    a = run(all_on(seed=4)).trace.data
    b = run(all_on(seed=4)).trace.data
    c = run(all_on(seed=5)).trace
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c.data)
    assert not np.allclose(a[:, INDEX["gyro_x"]], c["gyro_x"])
    assert not np.allclose(a[:, INDEX["wind_n"]], c["wind_n"])


def _decoded(path):
    out: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, proto in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append((message.log_time, proto))
    return out


def test_the_log_carries_the_plant_channels_as_the_controller_saw_them(tmp_path):
    out = run_scenario(all_on(), tmp_path)
    msgs = _decoded(out.log_path)
    tr = out.result.trace
    n = len(tr)
    for topic in ("/solo/imu", "/solo/estimate", "/solo/wind"):
        assert len(msgs[topic]) == n, topic
    last = {t: m[-1][1] for t, m in msgs.items()}
    assert last["/solo/imu"].gyro_x == tr["gyro_x"][-1]
    assert last["/solo/imu"].accel_z == tr["accel_z"][-1]
    assert last["/solo/estimate"].roll == tr["est_roll"][-1]
    assert last["/solo/wind"].wind_e == tr["wind_e"][-1]
    pwm = [INDEX[f"rotor_pwm{i}"] for i in range(1, 5)]
    assert list(last["/solo/control"].rotor_pwm_us) == list(tr.data[-1, pwm])
    # rotor_thrust is the thrust after the motor lag, not the command.
    assert list(last["/solo/control"].rotor_thrust) != list(last["/solo/control"].rotor_cmd)


def test_a_paper_log_has_no_plant_channels(tmp_path):
    out = run_scenario(scenario_from("duration_s = 0.2\n"), tmp_path)
    msgs = _decoded(out.log_path)
    assert not {"/solo/imu", "/solo/estimate", "/solo/wind"} & set(msgs)
    assert len(msgs["/solo/control"][-1][1].rotor_pwm_us) == 0


def test_solo_preset_is_read_from_the_committed_calibration():
    from solo_sim.calibration import load_calibration
    from solo_sim.plant.config import preset

    cal = load_calibration(REPO / "models" / "solo" / "calibration.toml")
    solo = preset("solo")
    assert solo.frame == "x" and solo.allocation == "firmware" and solo.estimator != "truth"
    assert solo.motors.ref_thrust_n == cal["rotor_ref_thrust_n"]
    assert solo.motor_time_constant_s == cal["motor_time_constant_s"]
    assert solo.rotor_drag_n_s_m == cal["rotor_drag_n_s_m"]
    assert solo.wind.mean_ned_m_s[:2] == (cal["wind_mean_n_m_s"], cal["wind_mean_e_m_s"])


def test_pilot_yaw_stick_becomes_loiter_yaw_rate_as_the_firmware_forms_it():
    from solo_sim.validation.flightlog import default_log_path, read_params, read_records
    from solo_sim.validation.replay import pilot_yaw_rate_rad_s

    log = default_log_path()
    p = read_params(log)
    rc = read_records(log, ("RCIN",))["RCIN"]
    rate = np.degrees(pilot_yaw_rate_rad_s(log, rc["t_s"]))
    centred = np.abs(rc["C4"] - p["RC4_TRIM"]) <= p["RC4_DZ"]
    assert np.all(rate[centred] == 0.0) and np.any(rate != 0.0)
    # Right stick (PWM above trim) commands a clockwise (positive) yaw rate, linear past the
    # dead zone, full stick 4500 cd x ACRO_YAW_P.
    k = np.argmax(rc["C4"])
    span = (rc["C4"][k] - p["RC4_TRIM"] - p["RC4_DZ"]) / (
        p["RC4_MAX"] - p["RC4_TRIM"] - p["RC4_DZ"]
    )
    assert rate[k] == pytest.approx(45.0 * p["ACRO_YAW_P"] * span)


SITL_SOLO = REPO / "data" / "sitl-solo" / "solo_sitl_seed22.bin"  # ArduCopter V4.7.0-dev


def _loiter_turn(log, p, rc):
    """(start, end) s of the Loiter's steady right turn: the yaw stick held past its dead zone,
    less the first 2 s (the rate target's shaping, ATC_INPUT_TC 0.15 s, and the stick's step)."""
    from solo_sim.validation.flightlog import read_modes

    modes = read_modes(log)
    loiter = next(t for t, m in modes if m == "LOITER")
    after = next(t for t, m in modes if t > loiter and m != "LOITER")
    right = (rc["C4"] > p["RC4_TRIM"] + p["RC4_DZ"]) & (rc["t_s"] > loiter) & (rc["t_s"] < after)
    return float(rc["t_s"][right][0]) + 2.0, float(rc["t_s"][right][-1]), loiter


def test_on_a_4x_log_the_yaw_stick_becomes_loiters_yaw_rate_as_4x_forms_it():
    """ArduCopter 4.x: PILOT_Y_RATE (deg/s) x input_expo(norm_input_dz(RC4), PILOT_Y_EXPO). The
    command is checked against the log's own rate target RATE.YDes (deg/s, body z-down) in the
    Loiter's steady right turn: positive (clockwise) like it and its mean within 3 % of YDes's;
    zero with the stick centred, where YDes is within 1 deg/s of zero."""
    from solo_sim.validation.flightlog import read_params, read_records
    from solo_sim.validation.replay import pilot_yaw_rate_rad_s

    p = read_params(SITL_SOLO)
    r = read_records(SITL_SOLO, ("RCIN", "RATE"))
    rc, rate = r["RCIN"], r["RATE"]
    start, end, loiter = _loiter_turn(SITL_SOLO, p, rc)
    turn = (rate["t_s"] >= start) & (rate["t_s"] <= end)
    cmd = np.degrees(pilot_yaw_rate_rad_s(SITL_SOLO, rate["t_s"][turn]))
    stick = (rc["C4"] - p["RC4_TRIM"] - p["RC4_DZ"]) / (p["RC4_MAX"] - p["RC4_TRIM"] - p["RC4_DZ"])
    held = rc["C4"][(rc["t_s"] >= start) & (rc["t_s"] <= end)]
    assert np.ptp(held) == 0  # one stick position: one commanded rate
    k = np.searchsorted(rc["t_s"], start)
    assert cmd == pytest.approx(p["PILOT_Y_RATE"] * stick[k], rel=1e-12)
    ydes = rate["YDes"][turn]
    assert np.all(cmd > 0.0) and np.mean(ydes) > 0.0
    assert np.mean(cmd) == pytest.approx(np.mean(ydes), rel=0.03), (np.mean(cmd), np.mean(ydes))
    still = (rate["t_s"] > loiter + 2.0) & (rate["t_s"] < start - 3.0)
    assert np.all(pilot_yaw_rate_rad_s(SITL_SOLO, rate["t_s"][still]) == 0.0)
    assert abs(np.mean(rate["YDes"][still])) < 1.0


def test_on_a_4x_log_the_yaw_expo_and_a_reversed_stick_are_4xs(monkeypatch):
    """PILOT_Y_EXPO shapes the stick as AP_Math's input_expo, (1 - e) x / (1 - e |x|), and
    RC4_REVERSED 1 turns its sign (the log flew neither, so the log's PARMs are changed here)."""
    from solo_sim.validation import replay
    from solo_sim.validation.flightlog import read_params, read_records

    p = read_params(SITL_SOLO)
    rc = read_records(SITL_SOLO, ("RCIN",))["RCIN"]
    start, _, _ = _loiter_turn(SITL_SOLO, p, rc)
    x = float(replay.pilot_yaw_rate_rad_s(SITL_SOLO, np.array([start]))[0])
    monkeypatch.setattr(replay, "read_params",
                        lambda _: {**p, "PILOT_Y_EXPO": 0.5, "RC4_REVERSED": 1.0})  # fmt: skip
    shaped = float(replay.pilot_yaw_rate_rad_s(SITL_SOLO, np.array([start]))[0])
    full = math.radians(p["PILOT_Y_RATE"])
    assert shaped == pytest.approx(-full * 0.5 * (x / full) / (1.0 - 0.5 * abs(x / full)))
    assert -x < shaped < 0.0  # expo softens the small stick; reversed, it yaws left


def test_on_a_4x_log_the_battery_charge_is_bats(monkeypatch):
    """4.x logs the battery in BAT (CurrTot mAh, instance Inst), read as 3.3's CURR
    (calibration.compat): the charge is BAT's instance 0 at the time asked. The known-truth log's
    is 0 mAh throughout (SITL's JSON backend carries no current), so a BAT with a ramp on
    instance 0 and another on instance 1 stands in for it as well."""
    from solo_sim.validation import replay
    from solo_sim.validation.flightlog import read_records

    bat = read_records(SITL_SOLO, ("BAT",))["BAT"]
    assert replay.battery_used_mah(SITL_SOLO, 80.0) == float(np.interp(80.0, bat["t_s"],
                                                                       bat["CurrTot"]))  # fmt: skip
    t = np.array([50.0, 100.0, 50.0, 100.0])
    fake = {
        "t_s": t,
        "Inst": np.array([0.0, 0.0, 1.0, 1.0]),
        "Volt": np.full(4, 16.8),
        "Curr": np.full(4, 10.0),
        "CurrTot": np.array([100.0, 300.0, 900.0, 999.0]),
    }
    monkeypatch.setattr(replay, "read_records", lambda *_: {"BAT": fake})
    assert replay.battery_used_mah(SITL_SOLO, 80.0) == pytest.approx(220.0)


@pytest.mark.parametrize(
    ("what", "message"),
    [("params", "solo_sitl_seed22.bin: no PARM record for PILOT_Y_RATE"),
     ("records", "solo_sitl_seed22.bin: no BAT record for the charge the battery had drawn")],
)  # fmt: skip
def test_a_4x_log_without_the_stick_or_battery_records_is_one_line(what, message, monkeypatch):
    from solo_sim.errors import InputError
    from solo_sim.validation import replay
    from solo_sim.validation.flightlog import read_params

    p = read_params(SITL_SOLO)
    monkeypatch.setattr(replay, "read_params",
                        lambda _: {k: v for k, v in p.items() if k != "PILOT_Y_RATE"})  # fmt: skip
    monkeypatch.setattr(replay, "read_records", lambda _, types: {t: {} for t in types})
    call = (replay.pilot_yaw_rate_rad_s, np.array([80.0])) if what == "params" else (
        replay.battery_used_mah, 80.0)  # fmt: skip
    with pytest.raises(InputError) as e:
        call[0](SITL_SOLO, call[1])
    assert str(e.value) == f"{SITL_SOLO.parent}/{message}"


def test_a_sweep_can_vary_the_plant(tmp_path):
    from solo_sim.sweep import run_sweep

    sweep = tmp_path / "s.toml"
    sweep.write_text(f'base = "{REPO / "scenarios" / "nominal.toml"}"\n[grid]\n'
                     '"plant.preset" = ["paper", "solo"]\n"duration_s" = [1.0]\n')  # fmt: skip
    table, counts = run_sweep(sweep, tmp_path / "out", workers=1)
    import pyarrow.parquet as pq

    rows = pq.read_table(table).to_pandas().sort_values("param.plant.preset")
    assert counts == {"ok": 2}
    assert list(rows["param.plant.preset"]) == ["paper", "solo"]
    assert rows["roll.iae_rad_s"].iloc[0] != rows["roll.iae_rad_s"].iloc[1]


# --------------------------------------------------------------------------------------------
# What the status line's limit figures count on the firmware's mixer

HOVER_N = 1.5 * 9.81 / 4.0


def _full_throttle_after(t_on_s):
    """Hover thrust on every rotor, then far more than a rotor gives from ``t_on_s``."""

    def control(t, state, ref):
        f = 40.0 if t >= t_on_s else HOVER_N
        return (f, f, f, f)

    control.output = "rotor_thrusts"
    return control


def _top_thrust_n(r):
    """The highest PWM's thrust at the run's highest battery voltage (plant/motors.py)."""
    m = r.scenario.plant.motors
    top_us = m.pwm_min_us + (m.pwm_max_us - m.pwm_min_us) * m.thrust_max_fraction
    return thrust_from_pwm.python(top_us, float(np.max(r["battery_v"])), m.pwm_min_us,
                                  m.pwm_max_us, m.thrust_expo, m.thrust_max_fraction,
                                  m.battery_v_max, m.ref_thrust_n)  # fmt: skip


def test_the_firmware_limit_figures_count_the_ticks_of_a_known_saturation():
    # 0.5 s at 1 kHz, full throttle asked from 0.3 s: 200 of 500 ticks limited, every motor
    # climbing to the top at the Solo's slew limit (AP_MotorsMatrix, 6 µs per 2.5 ms: 2.4 µs
    # per 1 ms tick), then at the top.
    r = solo_sim.simulate({"duration_s": 0.5}, controller=_full_throttle_after(0.2995),
                          plant="solo")  # fmt: skip
    assert r.status == "ok"
    m = r.metrics
    on = r.t >= 0.2995
    pwm = r["rotor_pwm1"]
    mo = r.scenario.plant.motors
    top_us = mo.pwm_min_us + (mo.pwm_max_us - mo.pwm_min_us) * mo.thrust_max_fraction
    climb = math.ceil((top_us - PWM_TOLERANCE_US - pwm[~on][-1]) / 2.4)
    np.testing.assert_allclose(np.diff(pwm[on][: climb - 1]), 2.4, rtol=1e-9)
    top_fraction = (200 - climb + 1) / 500
    assert m["saturation_fraction"] == 0.4
    assert m["pwm_top_fraction"] == pytest.approx(top_fraction)
    assert m["pwm_floor_fraction"] == 0.0
    np.testing.assert_array_equal(r["saturated"], on.astype(float))
    # The bound is the top PWM's thrust at this battery, below F_ref (the top at 16.8 V); the
    # commands reach the top PWM's thrust at the voltage the battery has sagged to by then.
    f_top = _top_thrust_n(r)
    assert m["rotor_max_thrust_n"] == pytest.approx(f_top, rel=1e-12)
    assert 12.0 < f_top < r.scenario.plant.motors.ref_thrust_n - 1.0
    first_top = np.flatnonzero(pwm >= top_us - PWM_TOLERANCE_US)[0]
    v = float(r["battery_v"][first_top])
    f_reached = thrust_from_pwm.python(
        top_us,
        v,
        mo.pwm_min_us,
        mo.pwm_max_us,
        mo.thrust_expo,
        mo.thrust_max_fraction,
        mo.battery_v_max,
        mo.ref_thrust_n,
    )
    assert m["rotor_cmd_max_n"] == pytest.approx(f_reached, rel=1e-3)
    assert m["rotor_cmd_max_n"] <= f_top * (1 + 1e-12)
    assert format_table(m).splitlines()[-2:] == [
        "firmware limits cut the commanded torques or thrust in 40.0 % of ticks",
        f"motors at the lowest PWM (0 N) in 0.0 % of ticks, at the highest (at most {f_top:.2f} "
        f"N) in {top_fraction * 100:.1f} %; commands {m['rotor_cmd_min_n']:.2f} to "
        f"{m['rotor_cmd_max_n']:.2f} N",
    ]


def test_the_pid_flies_nominal_within_the_mixers_limits_and_meets_only_the_slew_limit():
    """The pid's 10 deg steps stay inside the mixer's range (no motor at its floor or top, no
    torque cut), but ask some motors to rise faster than the Solo's slew limit (6 µs per
    2.5 ms tick, AP_MotorsMatrix): every tick counted as limited is one where a motor rose by
    the slew step or more."""
    r = solo_sim.simulate("nominal", controller="pid", plant="solo", duration_s=1.0)
    m = r.metrics
    assert r.status == "ok"
    assert m["pwm_floor_fraction"] == m["pwm_top_fraction"] == 0.0
    pwm = np.stack([r[f"rotor_pwm{k}"] for k in range(1, 5)], axis=1)
    rise = np.diff(pwm, axis=0)  # from the second tick (the first follows the initial state)
    limited = r["saturated"][1:] > 0.0
    assert limited.any()
    assert np.all(rise[limited].max(axis=1) >= 6.0 - 1e-9)
    assert m["rotor_max_thrust_n"] == pytest.approx(_top_thrust_n(r), rel=1e-12)
    assert 0.0 < m["rotor_cmd_min_n"] < HOVER_N < m["rotor_cmd_max_n"] < m["rotor_max_thrust_n"]


def test_rotor_actuation_does_not_clamp_the_solo_below_its_pwm_range():
    # The firmware's PWM range is the solo plant's rotor limit: thrust above the paper model's
    # 9.94 N must reach MuJoCo whatever [sim] actuation says.
    control = _full_throttle_after(0.1)
    runs = [
        solo_sim.simulate({"duration_s": 0.5, "sim": {"actuation": a}}, controller=control,
                          plant="solo")
        for a in ("ideal", "rotor")
    ]  # fmt: skip
    # Well above 9.94 N (how far depends on the battery's sag at full throttle).
    assert runs[0]["rotor_thrust1"].max() > 1.1 * 9.94
    np.testing.assert_array_equal(runs[0]["z_m"], runs[1]["z_m"])


# --- the air's rotation and turbulence reach the attitude -------------------------------------


def _gust_qfrc(gust_ned):
    """qfrc of one physics step of the solo preset at hover, level, still, with the air rotating
    at ``gust_ned`` (rad/s, NED axes)."""
    from solo_sim.params import ARM_LENGTH_M, MASS_KG, YAW_COEFFICIENT_M
    from solo_sim.plant.config import preset
    from solo_sim.plant.pipeline import actuate, plant_vectors

    cfg = preset("solo")
    pp, ps, _, _ = plant_vectors(cfg, ARM_LENGTH_M, YAW_COEFFICIENT_M, MASS_KG, 400, 2000, 1,
                                 np.random.default_rng(0))  # fmt: skip
    wind = np.r_[0.0, 0.0, 0.0, gust_ned]
    qfrc, ctrl = np.zeros(6), np.zeros(4)
    actuate(np.array([0, 0, 2, 1, 0, 0, 0.0]), np.zeros(6), pp, ps, wind, np.zeros(3), ctrl, qfrc)
    return cfg, qfrc


def test_the_airs_rotation_turns_the_body_with_it_by_the_differential_inflow():
    from solo_sim.params import ARM_LENGTH_M

    l2 = ARM_LENGTH_M**2
    cfg, still = _gust_qfrc((0.0, 0.0, 0.0))
    k_pq = 2 * cfg.rotor_thrust_per_inflow_n_s_m * l2  # N m per rad/s, at s = 1
    k_r = cfg.rotor_drag_n_s_m * l2
    # Level, heading north: NED axes are the FRD body axes; MuJoCo's body is FLU (y, z flipped).
    for axis, sign, k in ((0, 1.0, k_pq), (1, -1.0, k_pq), (2, -1.0, k_r)):
        gust = np.zeros(3)
        gust[axis] = 0.5
        _, q = _gust_qfrc(gust)
        moment_frd = sign * (q[3 + axis] - still[3 + axis])
        # The same sense as the air's rotation, 0.5 k s with s (rotor speed over hover) near 1.
        assert moment_frd == pytest.approx(0.5 * k, rel=0.05), axis
        assert np.all(q[:3] == still[:3])  # no force


TURB = """
duration_s = 30.0
[controller]
name = "pid"
[plant]
preset = "solo"
imu = false
estimator = "truth"
wind_mean_ned_m_s = [0.0, 0.0, 0.0]
turbulence_w20_m_s = {w20}
{extra}
"""


def _error_band_power(w20, extra=""):
    """Roll and pitch attitude-error power in 0.1-4.5 Hz of a 30 s pid hover (first 2 s cut)."""
    res = run(with_overrides(scenario_from(TURB.format(w20=w20, extra=extra)), seed=1))
    assert res.status == "ok", res.reason
    tr = res.trace
    dt = float(tr["t_s"][1] - tr["t_s"][0])
    out = []
    for a in ("roll", "pitch"):
        e = (tr[a] - tr[f"{a}_ref"])[int(2.0 / dt) :]
        f = np.fft.rfftfreq(e.size, dt)
        psd = np.abs(np.fft.rfft((e - e.mean()) * np.hanning(e.size))) ** 2
        out.append(psd[(f >= 0.1) & (f <= 4.5)].sum())
    return np.array(out)


def test_turbulence_reaches_the_attitude_error_spectrum_as_w20_squared():
    # With the IMU noise and the estimator off, turbulence is the only excitation of a hover:
    # off, the error has no power in the band; on, the same seed draws the same gusts scaled by
    # W20, so the (nearly linear) closed loop's band power scales as W20².
    assert np.all(_error_band_power(0.0) < 1e-20)
    low, high = _error_band_power(1.5), _error_band_power(3.0)
    assert np.all(low > 1.0)
    np.testing.assert_allclose(high / low, 4.0, rtol=0.05)
    # Both paths carry it: the airspeed moment (translational gusts) and the differential inflow
    # (rotational gusts); with neither, turbulence does not reach the attitude at all.
    flap_only = _error_band_power(3.0, "rotor_thrust_per_inflow_n_s_m = 0.0")
    inflow_only = _error_band_power(3.0, "flapping_n_m_s_m = 0.0")
    neither = _error_band_power(3.0, "flapping_n_m_s_m = 0.0\nrotor_thrust_per_inflow_n_s_m = 0.0")
    assert np.all(flap_only > 0.03 * high) and np.all(inflow_only > 0.03 * high)
    # The paths are driven by independent gust components (roll: v and p_g; pitch: u and q_g,
    # which is w's), so their powers add up to the whole, the loop being nearly linear.
    np.testing.assert_allclose((flap_only + inflow_only) / high, 1.0, rtol=0.15)
    assert np.all(neither < 1e-20)
