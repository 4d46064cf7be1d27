"""Vehicles other than the Solo (issue 23): ArduCopter's Quad + behind the firmware's mixer, a
vehicle's own numbers from a vehicle file (``solo_sim.vehicle_file``), and the known-truth SITL
logs of two such vehicles (``data/sitl-quad-plus``, ``data/sitl-quad-x-heavy``)."""

import dataclasses
import math
import os
import subprocess
import sys
import tomllib

import mujoco
import numpy as np
import pytest

from solo_sim.params import GRAVITY_M_S2, YAW_COEFFICIENT_M
from solo_sim.plant.config import FirmwareMotors
from solo_sim.plant.motors import (
    P_ARM,
    P_EXPO,
    P_FREF,
    P_LAG_ALPHA,
    P_MODAL,
    P_MODE_ALPHA,
    P_T_HOVER,
    PLUS_PITCH_FACTOR,
    PLUS_ROLL_FACTOR,
    YAW_FACTOR,
    _pwm_for_thrust,
    frame_mix,
    thrust_from_pwm,
    wrench_from_plus_thrusts,
)
from solo_sim.plant.pipeline import plant_vectors
from solo_sim.plant.wind import WindConfig
from solo_sim.resources import resolve_file
from solo_sim.scenario import load_scenario
from solo_sim.sim import scenario_vehicle
from solo_sim.sitl.params import SOLO_PARM
from solo_sim.sitl.physics import SitlPhysics
from solo_sim.trace import I_ROTOR
from solo_sim.validation import flightlog
from solo_sim.vehicle import VehicleConfig, build_vehicle
from solo_sim.vehicle_file import load_vehicle, with_vehicle

from .conftest import REPO, SITL_VEHICLE_LOGS
from .test_sitl import _fake_binary, _start

PLUS = REPO / "data" / "sitl-quad-plus"
HEAVY = REPO / "data" / "sitl-quad-x-heavy"
SOLO_SIM = os.path.join(os.path.dirname(sys.executable), "solo-sim")
RATE = 1200  # SITL's frame rate, Hz (the example's)
L_M = 0.25  # an arm for the layout tests, m
C_M = YAW_COEFFICIENT_M
# ArduCopter's Quad + (AP_MotorsMatrix::setup_quad_matrix, PLUS): per motor its angle from the
# nose, clockwise seen from above (deg), and +1 for CCW.
AC_PLUS = ((90.0, 1.0), (-90.0, 1.0), (0.0, -1.0), (180.0, -1.0))


def _truth(path):
    with open(path, "rb") as f:
        return tomllib.load(f)


def _scenario(folder, calm=False):
    scn = with_vehicle(
        load_scenario(resolve_file("nominal")), load_vehicle(folder / "vehicle.toml")
    )
    if calm:  # still air: only the motors turn the body
        scn = dataclasses.replace(scn, plant=dataclasses.replace(scn.plant, wind=WindConfig()))
    return scn


def _expected_plus_wrench(k: int, l_m: float) -> np.ndarray:
    """FRD torque of 1 N on motor ``k`` of ArduCopter's Quad +, from its position and spin: a
    rotor at FRD (x, y) pushing up (-z) gives roll -y F and pitch x F; a CCW rotor yaws the body
    clockwise from above, +ψ about z-down."""
    angle, ccw = AC_PLUS[k]
    x, y = l_m * math.cos(math.radians(angle)), l_m * math.sin(math.radians(angle))
    return np.array([-y, x, ccw * C_M])


# --- Quad +: the layout, the wrench, the mixer ------------------------------------------------


@pytest.mark.parametrize("k", range(4))
def test_each_quad_plus_rotor_pushes_where_arducopter_puts_it(k):
    v = build_vehicle(VehicleConfig(arm_length_m=L_M), "ideal", 1e-3, "test", "arducopter_plus")
    d = mujoco.MjData(v.model)
    mujoco.mj_resetDataKeyframe(v.model, d, v.model.key("hover").id)
    d.ctrl[:] = 0.0
    d.ctrl[k] = 1.0
    mujoco.mj_forward(v.model, d)
    torque_frd = d.qfrc_actuator[3:6] * np.array([1.0, -1.0, -1.0])  # FLU -> FRD
    expected = _expected_plus_wrench(k, L_M)
    np.testing.assert_allclose(torque_frd, expected, atol=1e-12)
    np.testing.assert_allclose(d.qfrc_actuator[:3], [0.0, 0.0, 1.0], atol=1e-12)  # thrust up
    t = np.zeros(4)
    t[k] = 1.0
    np.testing.assert_allclose(wrench_from_plus_thrusts(*t, L_M, C_M), [*expected, 1.0],
                               atol=1e-15)  # fmt: skip
    assert v.arm_length_m == pytest.approx(L_M)


def test_the_plus_mixer_factors_are_arducopters_cosines():
    for k, (angle, ccw) in enumerate(AC_PLUS):
        assert PLUS_ROLL_FACTOR[k] == pytest.approx(math.cos(math.radians(angle + 90.0)), abs=1e-15)
        assert PLUS_PITCH_FACTOR[k] == pytest.approx(math.cos(math.radians(angle)), abs=1e-15)
        assert YAW_FACTOR[k] == ccw


@pytest.mark.parametrize("v_ratio", [1.0, 0.85])
def test_the_plus_mixer_delivers_the_requested_wrench(v_ratio):
    m = FirmwareMotors()
    tau, thrust = (0.3, -0.2, 0.05), 1.5 * GRAVITY_M_S2
    pwm = np.zeros(4)
    limited = frame_mix(*tau, thrust, v_ratio, L_M, C_M, m.pwm_min_us, m.pwm_max_us,
                        m.thrust_expo, m.thrust_max_fraction, m.ref_thrust_n, m.yaw_headroom_us,
                        np.array(PLUS_ROLL_FACTOR), np.array(PLUS_PITCH_FACTOR),
                        np.array(YAW_FACTOR), pwm)  # fmt: skip
    assert limited == 0.0
    v = v_ratio * m.battery_v_max
    t = [thrust_from_pwm(p, v, m.pwm_min_us, m.pwm_max_us, m.thrust_expo, m.thrust_max_fraction,
                         m.battery_v_max, m.ref_thrust_n) for p in pwm]  # fmt: skip
    np.testing.assert_allclose(wrench_from_plus_thrusts(*t, L_M, C_M), (*tau, thrust), rtol=1e-9)


def test_the_pid_behind_the_in_simulation_plus_mixer_follows_the_nominal_steps():
    from solo_sim.scenario import parse_scenario
    from solo_sim.sim import run

    text = (REPO / "scenarios" / "nominal.toml").read_text().replace('"atsmc"', '"pid"')
    plant = '\n[plant]\npreset = "solo"\nframe = "plus"\nturbulence_w20_m_s = 0.0\n'
    scn = parse_scenario(text + plant, "plus.toml")
    assert scn.plant.rotor_layout == "arducopter_plus"
    r = run(scn)
    assert r.status == "ok"
    t = r.trace["t_s"]
    # Roll -10 deg from 0.5 s, pitch +10 deg from 1 s, yaw +45 deg from 2 s (nominal.toml).
    for axis, at_s, want_deg in (("roll", 1.9, -10.0), ("pitch", 1.9, 10.0), ("yaw", 4.9, 45.0)):
        got = math.degrees(r.trace[axis][np.searchsorted(t, at_s)])
        assert got == pytest.approx(want_deg, abs=1.5), axis


def _fly(ph, pwm, seconds):
    for _ in range(round(seconds * RATE)):
        state = ph.step(np.asarray(pwm, dtype=float))
    return state.copy()


@pytest.mark.parametrize(
    ("up", "down", "axis", "sign"),
    [((1,), (0,), 1, +1),  # left (2) up, right (1) down: roll right, +p
     ((0,), (1,), 1, -1),
     ((2,), (3,), 2, +1),  # front (3) up, back (4) down: pitch up, +q
     ((3,), (2,), 2, -1),
     ((0, 1), (2, 3), 3, +1)],  # CCW (1, 2) up, CW down: yaw right, +r
)  # fmt: skip
def test_sitl_motor_order_and_rotation_signs_are_arducopters_quad_plus(up, down, axis, sign):
    scn = _scenario(PLUS, calm=True)
    m = scn.plant.motors
    hover = scenario_vehicle(scn).mass_kg * GRAVITY_M_S2 / 4.0
    lift = _pwm_for_thrust(1.3 * hover, m.battery_v_max, m)

    def flown(extra):
        ph = SitlPhysics(scn, RATE)
        _fly(ph, [lift] * 4, 0.5)  # off the ground first
        pwm = np.full(4, lift)
        pwm[list(up)] += extra
        pwm[list(down)] -= extra
        return _fly(ph, pwm, 0.1)

    d = flown(40.0) - flown(0.0)
    assert sign * d[axis] > 0.1  # gyro, rad/s, FRD
    assert all(abs(d[a]) < 0.05 * abs(d[axis]) for a in (1, 2, 3) if a != axis)


# --- a vehicle's own numbers ------------------------------------------------------------------


def test_a_vehicle_files_numbers_reach_the_model_and_the_plant():
    truth = _truth(HEAVY / "vehicle.toml")
    scn = _scenario(HEAVY)
    v = scenario_vehicle(scn)
    model = v.model
    body = model.body("base_link")
    assert body.mass[0] == pytest.approx(truth["vehicle"]["mass_kg"])
    arm = truth["vehicle"]["arm_length_m"]
    for k in range(4):
        pos = model.site(f"rotor{k + 1}").pos
        assert np.hypot(pos[0], pos[1]) == pytest.approx(arm)
        assert abs(pos[0]) == pytest.approx(arm / math.sqrt(2.0))  # X: 45 deg off the nose
    # MuJoCo's principal moments and axes back to the full inertia, FLU, = the file's (FRD: the
    # same diagonal).
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, body.iquat)
    rot = rot.reshape(3, 3)
    full = rot @ np.diag(body.inertia) @ rot.T
    np.testing.assert_allclose(full, np.diag(truth["plant"]["inertia_kg_m2"]), atol=1e-12)
    p = truth["plant"]
    pp, _, _, _ = plant_vectors(scn.plant, v.arm_length_m, v.yaw_coefficient_m, v.mass_kg, RATE,
                                RATE, 0, np.random.default_rng(0))  # fmt: skip
    assert pp[P_ARM] == pytest.approx(arm)
    assert pp[P_FREF] == p["ref_thrust_n"] and pp[P_EXPO] == p["thrust_expo"]
    alpha = 1.0 - math.exp(-1.0 / (RATE * p["motor_time_constant_s"]))
    assert pp[P_LAG_ALPHA] == pytest.approx(alpha)
    np.testing.assert_allclose(pp[P_MODE_ALPHA : P_MODE_ALPHA + 4], alpha)
    assert pp[P_MODAL] == 0.0  # one lag, no per-axis slope: the per-motor lag
    assert pp[P_T_HOVER] == pytest.approx(truth["vehicle"]["mass_kg"] * GRAVITY_M_S2 / 4.0)


def test_the_vehicles_mass_and_motor_lag_are_what_the_sitl_physics_flies():
    truth = _truth(HEAVY / "vehicle.toml")
    mass, tau = truth["vehicle"]["mass_kg"], truth["plant"]["motor_time_constant_s"]
    scn = _scenario(HEAVY, calm=True)
    m = scn.plant.motors
    ph = SitlPhysics(scn, RATE)
    per_rotor = 0.3 * mass * GRAVITY_M_S2  # 1.2 m g in all
    pwm = [_pwm_for_thrust(per_rotor, m.battery_v_max, m)] * 4
    _fly(ph, pwm, tau)  # from stopped motors: one time constant, less the plant's latency
    lagging_s = tau - round(scn.plant.latency_s * RATE) / RATE
    expected = per_rotor * (1.0 - math.exp(-lagging_s / tau))
    np.testing.assert_allclose(ph.row[I_ROTOR : I_ROTOR + 4], expected, rtol=1e-9)
    state = _fly(ph, pwm, 8 * tau)  # settled and climbing
    assert state[6] == pytest.approx(-1.2 * GRAVITY_M_S2, rel=2e-3)  # FRD specific force: -ΣT/m


VEHICLE_TOML = '[vehicle]\nmass_kg = 1.2\n[plant]\npreset = "solo"\nframe = "plus"\n'


@pytest.mark.parametrize(
    ("text", "message"),
    [(VEHICLE_TOML.replace("1.2", "1200"), "{f}: vehicle.mass_kg: must be"),
     (VEHICLE_TOML.replace("mass_kg = 1.2", "arm_length_m = 0"), "{f}: vehicle.arm_length_m: "
      "must be > 0"),
     (VEHICLE_TOML + "inertia_kg_m2 = [0.01, 0.01, 0.05]\n", "{f}: plant.inertia_kg_m2: the "
      "vehicle's principal moments break the triangle inequality"),
     (VEHICLE_TOML + "thrust_expo = 1.5\n", "{f}: plant.thrust_expo: must be"),
     (VEHICLE_TOML + "motor_time_constant_s = 0.0001\n", "{f}: plant.motor_time_constant_s: "
      "0.0001 s is shorter than a physics step"),
     ("wings = 4\n" + VEHICLE_TOML, "{f}: wings: unknown key"),
     ('arducopter_params = "none.parm"\n' + VEHICLE_TOML, "{f}: arducopter_params: no such file"),
     (VEHICLE_TOML.replace("solo", "paper"), "--vehicle: {f}: plant: SITL drives the motors "
      "with PWM on an X frame or a + frame")],
)  # fmt: skip
def test_a_bad_vehicle_file_is_one_line_naming_file_and_key_and_exit_2(tmp_path, text, message):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    env = {**os.environ, "ARDUCOPTER": ""}
    r = subprocess.run([SOLO_SIM, "sitl", "--vehicle", str(f), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, env=env)  # fmt: skip
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"solo-sim: error: {message.format(f=f)}")
    assert not (tmp_path / "o").exists()


def test_a_missing_vehicle_file_is_named(tmp_path):
    r = subprocess.run([SOLO_SIM, "sitl", "--vehicle", str(tmp_path / "no.toml")],
                       capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 2
    assert (
        r.stderr.strip() == f"solo-sim: error: --vehicle: {tmp_path / 'no.toml'}: no such "
        "vehicle file"
    )


def test_sitl_with_a_vehicle_passes_its_parameters_and_the_planted_frame_last(tmp_path):
    exe = _fake_binary(tmp_path)
    out_dir = tmp_path / "out"
    env = {**os.environ, "FAKE_FRAMES": "100000"}
    proc, _ = _start(out_dir, "--vehicle", str(PLUS / "vehicle.toml"), "--arducopter", str(exe),
                     "--duration", "0.2", env=env)  # fmt: skip
    _, err = proc.communicate(timeout=90)
    assert proc.returncode == 0, err
    log = (out_dir / "arducopter.log").read_text()
    frame = out_dir / "frame.parm"
    assert f"--defaults {SOLO_PARM},{PLUS / 'quad_plus.parm'},{frame} " in log
    assert frame.read_text() == "FRAME_CLASS 1\nFRAME_TYPE 0\n"


# --- the committed known-truth logs ------------------------------------------------------------

LOGS = SITL_VEHICLE_LOGS
FLOWN = ["GUIDED", "LOITER", "ACRO", "LOITER", "ACRO", "LOITER", "ACRO", "LOITER", "LAND"]


@pytest.mark.parametrize(("folder", "name", "frame_type"), LOGS)
def test_a_known_truth_log_is_its_vehicles_flown_by_arducopter_4(folder, name, frame_type):
    log = folder / name
    assert log.stat().st_size < 4_000_000  # trimmed (LOG_FILE_RATEMAX, EK3_LOG_LEVEL)
    assert flightlog.read_version(log).startswith("ArduCopter V4.")
    p = flightlog.read_params(log)
    truth = _truth(folder / "vehicle.toml")
    assert p["FRAME_CLASS"] == 1 and p["FRAME_TYPE"] == frame_type
    assert p["MOT_THST_EXPO"] == pytest.approx(truth["plant"]["thrust_expo"], abs=1e-6)
    modes = [m for _, m in flightlog.read_modes(log)]
    assert [m for k, m in enumerate(modes) if k == 0 or m != modes[k - 1]] == FLOWN
    readme = (folder / "README.md").read_text()
    assert f"FRAME_TYPE {frame_type}" in readme and name in readme


@pytest.mark.parametrize(("folder", "name", "frame_type"), LOGS)
def test_calibrate_told_the_airframe_recovers_the_thrust_curve(folder, name, frame_type,
                                                               sitl_twins):  # fmt: skip
    cal, _, _ = sitl_twins[folder.name]
    truth = _truth(folder / "vehicle.toml")
    # The PARM fit reads the vehicle's own thrust curve exponent through the 4.x renames.
    assert cal["thrust_expo"]["value"] == pytest.approx(truth["plant"]["thrust_expo"], abs=1e-6)
    # The hover PWM is the log's: the plant's PWM for m g / 4 at V_max (its battery is held).
    scn = _scenario(folder)
    mass = truth["vehicle"]["mass_kg"]
    hover_pwm = _pwm_for_thrust(mass * GRAVITY_M_S2 / 4.0, scn.plant.motors.battery_v_max,
                                scn.plant.motors)  # fmt: skip
    fit = cal["hover_pwm_us"]
    assert abs(fit["value"] - hover_pwm) < 2.0 * fit["std"]
    # Told the mass, F_ref is the vehicle's within 2 SE (and so within 10 %).
    fit = cal["rotor_ref_thrust_n"]
    assert abs(fit["value"] - truth["plant"]["ref_thrust_n"]) < 2.0 * fit["std"]
    assert cal["meta"]["mass_kg"] == mass and cal["meta"]["mass_kg_source"] == "--mass"


# Where a fitted number misses 2 SE of its truth, measured (all are within 10 %).
RATE_MISSES = {
    ("sitl-quad-x-heavy", "thrust_slope_roll"): "0.976 ± 0.012 against 1.0: 2.4 % low, 2.1 SE",
    ("sitl-quad-x-heavy", "thrust_slope_pitch"): "0.972 ± 0.010 against 1.0: 2.8 % low, 2.9 SE",
    ("sitl-quad-x-heavy", "motor_time_constant_pitch_s"): "0.1149 ± 0.0010 s against 0.12: "
    "4.3 % low, 5.1 SE",
    ("sitl-quad-x-heavy", "motor_time_constant_s"): "0.1153 ± 0.0016 s against 0.12: 3.9 % low, "
    "2.9 SE",
}
RATE_ENTRIES = ("thrust_slope_roll", "thrust_slope_pitch", "thrust_slope_yaw",
                "motor_time_constant_roll_s", "motor_time_constant_pitch_s",
                "motor_time_constant_s")  # fmt: skip
RATE_CASES = [(folder, name) for folder, _, _ in LOGS for name in RATE_ENTRIES]


def _marked(cases):
    """Each case, xfail (strict, with the measured miss) where it misses 2 SE."""
    out = []
    for folder, name in cases:
        why = RATE_MISSES.get((folder.name, name))
        marks = [pytest.mark.xfail(strict=True, reason=why)] if why else []
        out.append(pytest.param(folder, name, marks=marks, id=f"{folder.name}-{name}"))
    return out


@pytest.mark.parametrize(("folder", "name"), [pytest.param(f, n, id=f"{f.name}-{n}")
                                              for f, n in RATE_CASES])  # fmt: skip
def test_the_rate_response_is_within_10_percent_of_its_truth(folder, name, sitl_twins):
    """The 2.5 kg, 0.12 s Quad X and the 1.2 kg, 0.04 s Quad + (4.x's + mixer): every thrust
    slope and lag within 10 % of the plant's (issue 23's bar), yaw's with the rotors' spin-up
    reaction modelled (rate_response4x.spin_up_lead_s: a 0.065 s and a 0.136 s lead)."""
    cal, _, _ = sitl_twins[folder.name]
    truth = _truth(folder / "vehicle.toml")["plant"]
    e = cal[name]
    assert abs(e["value"] - truth[name]) <= 0.10 * truth[name], (e["value"], truth[name])


@pytest.mark.parametrize(("folder", "name"), _marked(RATE_CASES))
def test_the_rate_response_is_within_2_se_of_its_truth(folder, name, sitl_twins):
    cal, _, _ = sitl_twins[folder.name]
    truth = _truth(folder / "vehicle.toml")["plant"]
    e = cal[name]
    assert abs(e["value"] - truth[name]) <= 2.0 * e["std"], (e["value"], e["std"], truth[name])


@pytest.mark.parametrize(("folder", "name", "frame_type"), LOGS)
def test_the_calibrated_twin_flies_with_its_own_numbers(folder, name, frame_type, sitl_twins):
    """calibrate's folder is a vehicle: vehicle.toml (the airframe, this calibration, the
    log's frame) and arducopter.parm (the log's tune); a scenario flown by it has the fitted
    numbers, the airframe's mass, arm and inertia, and finishes its nominal run."""
    from solo_sim.runner import run_one_of_many

    cal, _, dest = sitl_twins[folder.name]
    truth = _truth(folder / "vehicle.toml")
    vf = load_vehicle(dest / "vehicle.toml")
    assert vf.arducopter_params == (dest / "arducopter.parm").resolve()
    parm = dict(ln.split()[:2] for ln in vf.arducopter_params.read_text().splitlines()
                if ln and not ln.startswith("#"))  # fmt: skip
    assert parm["FRAME_TYPE"] == str(frame_type)
    scn = with_vehicle(load_scenario(resolve_file("nominal")), vf)
    scn = dataclasses.replace(scn, duration_s=1.0)
    assert scn.plant.frame == ("plus" if frame_type == 0 else "x")
    assert scn.plant.motors.ref_thrust_n == cal["rotor_ref_thrust_n"]["value"]
    assert list(scn.plant.inertia_kg_m2) == truth["plant"]["inertia_kg_m2"]
    assert scn.vehicle.mass_kg == truth["vehicle"]["mass_kg"]
    assert scn.plant.thrust_slope_roll == cal["thrust_slope_roll"]["value"]
    result = run_one_of_many(scn, None).result
    assert result.status == "ok", result.reason


@pytest.mark.skipif(not os.environ.get("ARDUCOPTER"), reason="ARDUCOPTER (a SITL binary) not set")
def test_the_example_flies_the_quad_plus_with_the_real_firmware(tmp_path):
    r = subprocess.run([sys.executable, str(REPO / "examples" / "sitl_known_truth.py"), "--out",
                        str(tmp_path), "--vehicle", str(PLUS / "vehicle.toml"), "--instance",
                        "45", "--seed", "23"], capture_output=True, text=True,
                       timeout=900)  # fmt: skip
    assert r.returncode == 0, r.stderr
    log = tmp_path / "arducopter_logs" / "00000001.BIN"
    assert flightlog.read_params(log)["FRAME_TYPE"] == 0
    att = flightlog.read_records(log, ("ATT",))["ATT"]
    t = att["TimeUS"] / 1e6
    loiter = (t > 60.0) & (t < 90.0)
    assert np.abs(att["Roll"][loiter] - att["DesRoll"][loiter]).max() < 3.0  # deg: it flies


def test_run_flies_a_calibrated_folder_and_names_its_outputs_after_it(sitl_twins, tmp_path):
    """``solo-sim run SCENARIO --vehicle FOLDER``: the twin calibrate wrote, its name (the log's
    stem) in the log's and the metrics' names, so it never overwrites the solo plant's."""
    from solo_sim.logging.check import check

    _, _, dest = sitl_twins[HEAVY.name]
    r = subprocess.run([SOLO_SIM, "run", "nominal", "--vehicle", str(dest), "--duration", "1",
                        "--out", str(tmp_path)], capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 0, r.stderr
    stem = "quad_x_heavy_sitl_seed23"
    log = tmp_path / f"nominal_atsmc_{stem}_seed0.mcap"
    assert check(log).ok and (tmp_path / f"metrics_{stem}.json").is_file()


@pytest.mark.parametrize(
    ("extra", "message"),
    [(["--vehicle", "/nonexistent"], "--vehicle: /nonexistent: no such vehicle file"),
     (["--vehicle", str(HEAVY), "--plant", "solo"], "give --vehicle or --plant, not both")],
)  # fmt: skip
def test_run_with_a_bad_vehicle_is_one_line_and_writes_nothing(extra, message, tmp_path):
    r = subprocess.run([SOLO_SIM, "run", "nominal", *extra, "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 2 and message in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert not (tmp_path / "o").exists()


def _flown_wind(folder, end_s):
    """The plant the bridge flew for ``folder``'s log and the wind it flew (s, NED m/s, every
    frame up to ``end_s`` of log time): the bridge's own seeded draw regenerated, as
    tests/test_known_truth.py does for the Solo's log."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("kt", REPO / "examples" / "sitl_known_truth.py")
    ex = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ex)
    scn = ex.known_scenario(23, load_vehicle(folder / "vehicle.toml"))
    phys = SitlPhysics(scn, ex.FRAME_RATE_HZ, 23, False)
    pieces = []
    while sum(len(w) for w in pieces) < end_s * ex.FRAME_RATE_HZ + 1:
        phys._draw()  # private: the draw itself, without flying the frames
        pieces.append(phys._wind[:, :3].copy())
    wind = np.concatenate(pieces)
    return scn, np.arange(len(wind)) / ex.FRAME_RATE_HZ, wind


def _flown_wind_mean(folder, window) -> np.ndarray:
    """The mean wind (N, E m/s) the plant flew over ``window`` (log s)."""
    _, t, wind = _flown_wind(folder, window[1])
    return wind[(t >= window[0]) & (t <= window[1]), :2].mean(axis=0)


# The miss, measured, and its cause (the test after the xfail): the wind's turbulence, which the
# fit holds constant, over a window whose Loiter turned only 86-87 deg.
Y_OFFSET_MISS = {
    PLUS.name: "0.254 ± 0.039 m/s² against -0.001: 6.5 SE; 0.255 of it is the turbulence the "
    "constant-wind fit leaves out (pinv(X) κ Rᵀ(w - w̄)), over 86 deg of yaw",
    HEAVY.name: "0.124 ± 0.019 m/s² against -0.001: 6.7 SE; 0.126 of it is the turbulence the "
    "constant-wind fit leaves out (pinv(X) κ Rᵀ(w - w̄)), over 87 deg of yaw",
}


@pytest.mark.parametrize(("folder", "name", "frame_type"), LOGS)
def test_the_drag_fit_finds_the_wind_the_vehicle_flew(folder, name, frame_type, sitl_twins):
    """The mean wind over the hover window, north and east, within 2 SE of the wind the plant
    flew there (its seeded turbulence moved it well off the calibration's mean: 1.44, 1.38 m/s
    against 0.22, 0.66), and the drag slope within 2 SE of the Solo's 0.2746 N s/m (which these
    vehicles fly with)."""
    cal, _, _ = sitl_twins[folder.name]
    window = tuple(cal["rotor_drag_n_s_m"]["windows_s"][0])
    flown = _flown_wind_mean(folder, window)
    for k, axis in enumerate("ne"):
        e = cal[f"wind_mean_{axis}_m_s"]
        assert abs(e["value"] - flown[k]) <= 2.0 * e["std"], (axis, e["value"], flown[k])
    drag = cal["rotor_drag_n_s_m"]
    assert abs(drag["value"] - 0.2746) <= 2.0 * drag["std"], drag["value"]


@pytest.mark.parametrize(
    ("folder", "name", "frame_type"),
    [pytest.param(*log, marks=pytest.mark.xfail(strict=True, reason=Y_OFFSET_MISS[log[0].name]))
     for log in LOGS],
)  # fmt: skip
def test_the_y_accelerometer_offset_is_sitls(folder, name, frame_type, sitl_twins):
    """SITL's accelerometer calibration (INS_ACC*OFFS 0.001 m/s², as on the Solo's known-truth
    log, where it is recovered); on these two vehicles it is not (xfail, with the values), for
    the reason the next test measures."""
    cal, _, _ = sitl_twins[folder.name]
    e = cal["accel_bias_y_m_s2"]
    assert abs(e["value"] - (-0.001)) <= 2.0 * e["std"], (e["value"], e["std"])


@pytest.mark.parametrize(("folder", "name", "frame_type"), LOGS)
def test_the_y_offset_miss_is_the_turbulence_the_constant_wind_fit_leaves_out(
    folder, name, frame_type, sitl_twins
):
    """The drag fit's model, f_xy = -κ Rᵀv_g + Rᵀβ + b, is the plant's specific force with the
    wind w(t) held at a constant β / κ. Against the plant's truth (κ = its drag / mass, β = κ w̄
    the mean wind flown over the window, b = SITL's -0.001 m/s²) the fit's error is the least
    squares image of what that leaves out, pinv(X) κ Rᵀ(w(t) - w̄): on the y offset that term
    is the miss to within 5 % (measured: all but 0.0000 and 0.0004 m/s² of 0.255 and 0.125),
    so no force of the plant (flapping, inflow, frame, arm, IMU) is missing from the model. It
    is this large because the Loiter turned less than 90 deg in the window (the Solo's log: 203
    deg): the yaw stick's +50 µs is 6.6 deg/s at these logs' PILOT_Y_RATE 81 deg/s, so the
    body's y axis kept near one heading and the turbulence's slow part there reads as an
    offset."""
    from solo_sim.calibration import fit_samples
    from solo_sim.calibration.compat import RECORD_TYPES_4X, records_as_33
    from solo_sim.calibration.drag import _drag_rows
    from solo_sim.calibration.signals import _rotation
    from solo_sim.calibration.stats import _wls
    from solo_sim.calibration.windows import Windows

    cal, _, _ = sitl_twins[folder.name]
    window = tuple(cal["accel_bias_y_m_s2"]["windows_s"][0])
    records = records_as_33(flightlog.read_records(folder / name, RECORD_TYPES_4X))
    seg = fit_samples(records, window, Windows(window, ()))
    t, x, y = _drag_rows(seg)
    est = _wls(x, y)
    assert est[4] == pytest.approx(cal["accel_bias_y_m_s2"]["value"], rel=1e-9)  # the fit's
    scn, tw, wind = _flown_wind(folder, window[1])
    kappa = scn.plant.rotor_drag_n_s_m / _truth(folder / "vehicle.toml")["vehicle"]["mass_kg"]
    w = np.stack([np.interp(t, tw, wind[:, k]) for k in range(3)], -1)
    w_bar = np.array([*w[:, :2].mean(axis=0), 0.0])  # the fit's β / κ: horizontal, constant
    rot = _rotation(seg, t)
    left_out = kappa * np.einsum("nji,nj->ni", rot, w - w_bar)[:, :2].reshape(-1)
    image = _wls(x, left_out)
    miss = est[4] - (-0.001)
    assert miss > 2.0 * cal["accel_bias_y_m_s2"]["std"]  # the miss the xfail above records
    assert abs(miss - image[4]) <= 0.05 * abs(miss), (miss, image[4])
    yaw = np.degrees(np.unwrap(np.arctan2(rot[:, 1, 0], rot[:, 0, 0])))
    assert np.ptp(yaw) < 90.0, np.ptp(yaw)
