"""``calibrate`` on a real ArduCopter log of the solo plant: every number it fits against the
plant's own truth (data/sitl-solo/, flown by examples/sitl_known_truth.py).

The log is ArduCopter V4.7.0-dev SITL flying the solo preset (battery held at 16.8 V), so the
truth is the plant's: its thrust curve and F_ref (``models/solo/calibration.toml``), its drag,
and the wind it flew, regenerated here from the seed exactly as the bridge drew it. Where SITL's
own sensor model stands between the plant and the log, the truth includes it: ArduCopter's
accelerometer calibration (INS_ACC*SCAL_*, INS_ACC*OFFS_*, which SITL's JSON backend sets to
1.001 and 0.001 m/s² on a perfect sensor) scales and offsets the plant's specific force.

Each check is within 2 SE (the calibration's block-bootstrap ``std``), or, for a PARM value (no
SE), within float32 rounding. Measured on the committed log, not recovered, each marked
xfail(strict=True) with its measured value (see data/sitl-solo/README.md):

- ``thrust_slope_yaw`` 0.820 ± 0.009 against the plant's 0.714 (15 % high, 12 SE): the plant
  adds the rotors' spin-up reaction to yaw, which the rate fit's model leaves out; given the
  plant's reaction (the last test), the same fit gives 0.711 ± 0.008.

The rate response (``calibration/rate_response4x.py``: the logged targets through 4.x's rate PID
and mixer, closed loop) recovers the roll and pitch thrust slopes within 2 SE and 10 % and their
lags within 2 SE.

The windows are the rule's (calibration/segments.py): the Loiter's first two thirds, its last
third held out. The drag slope is within 2 SE (0.321 ± 0.044 N s/m against 0.2746) only because
its SE is wide; given the wind the plant flew at each sample (the last tests), the same
regression recovers the offsets and brings the drag slope to 0.2727 ± 0.0008 N s/m (0.7 % low,
2.2 SE: xfail): its error is mostly the fit's constant wind.

Not checked, for want of a truth: ``hover_thrust_per_rotor_n`` (m g / 4 of the input mass, not a
fit), ``hover_throttle`` (ArduCopter's learned MOT_THST_HOVER), ``ahrs_trim_*`` (the firmware's
AHRS_TRIM; the plant's own estimator is not in the SITL loop), ``wind_residual_accel_m_s2`` (a
residual's RMS). The fits that do not run on a 4.x log (``calibration/run4x.py``) are listed by
the console, and checked to be absent here.
"""

import importlib.util
import math
import os
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from solo_sim.calibration import ThrustModel, calibrate, fit_samples
from solo_sim.calibration.airframe import Airframe
from solo_sim.calibration.compat import RECORD_TYPES_4X, params_as_33, records_as_33
from solo_sim.calibration.drag import _drag_rows
from solo_sim.calibration.rate_response import fit_rate_response
from solo_sim.calibration.rate_response4x import (
    Segment4x,
    pid_vector_4x,
    simulate_4x,
    spin_up_lead_s,
)
from solo_sim.calibration.run4x import NOT_ON_4X
from solo_sim.calibration.signals import _rotation
from solo_sim.calibration.stats import _bootstrap_std, _Design, _wls
from solo_sim.calibration.windows import Windows
from solo_sim.params import GRAVITY_M_S2, MASS_KG, YAW_COEFFICIENT_M
from solo_sim.sitl.physics import SitlPhysics
from solo_sim.validation import flightlog

from .conftest import REPO
from .dataflash_edit import replaced, without

LOG = REPO / "data" / "sitl-solo" / "solo_sitl_seed22.bin"
LOG171 = REPO / "data" / "solo-flight" / "log171.bin"
SEED = 22  # the flight's: data/sitl-solo/README.md
EXAMPLE = REPO / "examples" / "sitl_known_truth.py"
SOLO_SIM = os.path.join(os.path.dirname(sys.executable), "solo-sim")


def _example():
    spec = importlib.util.spec_from_file_location("sitl_known_truth", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    said: list[str] = []
    toml, _ = calibrate(LOG, tmp_path_factory.mktemp("known"), progress=said.append)
    with open(toml, "rb") as f:
        cal = tomllib.load(f)
    return cal, said


@pytest.fixture(scope="module")
def flown_wind():
    """The wind the plant flew (s, NED m/s): the bridge's own draw (SitlPhysics._draw, pieces of
    PIECE_S from one generator seeded with the flight's seed), frame j at j / rate s of the
    log's clock (the physics' time to within 0.03 s, data/sitl-solo/README.md)."""
    ex = _example()
    rate = ex.FRAME_RATE_HZ
    phys = SitlPhysics(ex.known_scenario(SEED), rate, SEED, False)
    end_s = max(t for t, _ in flightlog.read_modes(LOG))
    pieces = []
    while sum(len(w) for w in pieces) < end_s * rate:
        phys._draw()  # private: the draw itself, without flying the frames
        pieces.append(phys._wind[:, :3].copy())
    wind = np.concatenate(pieces)
    return np.arange(len(wind)) / rate, wind


@pytest.fixture(scope="module")
def truth(fitted, flown_wind):
    """The plant's numbers as flown, in the calibration's entry names."""
    cal, _ = fitted
    scn = _example().known_scenario(SEED)
    m = scn.plant.motors
    model = ThrustModel(m.pwm_min_us, m.pwm_max_us, m.thrust_expo, m.thrust_max_fraction,
                        m.battery_v_max)  # fmt: skip
    volt = m.battery_v_max  # the plant's constant voltage (battery None)
    out = {
        "rotor_ref_thrust_n": m.ref_thrust_n,
        "max_thrust_per_rotor_n": m.ref_thrust_n * float(model.shape(model.pwm_top_us, volt)),
        "hover_pwm_us": float(model.pwm_for(MASS_KG * GRAVITY_M_S2 / 4.0, volt, m.ref_thrust_n)),
        "pwm_min_us": m.pwm_min_us,
        "pwm_max_us": m.pwm_max_us,
        "thrust_expo": m.thrust_expo,
        "thrust_max_fraction": m.thrust_max_fraction,
        "battery_v_max": m.battery_v_max,
        "battery_v_min": m.battery_v_min,
        "rotor_drag_n_s_m": scn.plant.rotor_drag_n_s_m,
        # The rate response's: the plant's modes' thrust slopes and lags.
        "thrust_slope_roll": scn.plant.thrust_slope_roll,
        "thrust_slope_pitch": scn.plant.thrust_slope_pitch,
        "thrust_slope_yaw": scn.plant.thrust_slope_yaw,
        "motor_time_constant_roll_s": scn.plant.axis_time_constants_s[0],
        "motor_time_constant_pitch_s": scn.plant.axis_time_constants_s[1],
        "motor_time_constant_s": scn.plant.motor_time_constant_s,  # the yaw mode's lag
    }
    # ArduCopter's accelerometer calibration on the plant's true specific force:
    # (f - offset) * scale (AP_InertialSensor_Backend::_rotate_and_correct_accel), averaged over
    # the IMUs as the fits average them (compat.IMU_INSTANCES: instance 0 twice, 1 once).
    p = flightlog.read_params(LOG)
    inst = [0, 1, 0]
    pre = {0: "INS_ACC", 1: "INS_ACC2"}

    def ins(kind: str, axis: str, i: int) -> float:
        return p[f"{pre[i]}{kind}_{axis.upper()}"]

    out["accel_z_gravity_scale"] = 1.0 / float(np.mean([ins("SCAL", "z", i) for i in inst]))
    for axis in "xy":
        bias = -np.mean([ins("OFFS", axis, i) * ins("SCAL", axis, i) for i in inst])
        ekf = -np.mean([ins("OFFS", axis, i) * ins("SCAL", axis, i) for i in (0, 1)])
        out[f"accel_bias_{axis}_m_s2"] = float(bias)
        out[f"ekf_accel_bias_{axis}_m_s2"] = float(ekf)
    lo, hi = cal["rotor_drag_n_s_m"]["windows_s"][0]
    t, wind = flown_wind
    sel = (t >= lo) & (t <= hi)
    out["wind_mean_n_m_s"], out["wind_mean_e_m_s"] = (float(v) for v in wind[sel, :2].mean(0))
    return out


FITTED = [
    "rotor_ref_thrust_n",
    "max_thrust_per_rotor_n",
    "hover_pwm_us",
    "accel_z_gravity_scale",
    "wind_mean_e_m_s",
    "accel_bias_y_m_s2",
    "ekf_accel_bias_y_m_s2",
    "thrust_slope_roll",
    "thrust_slope_pitch",
    "motor_time_constant_roll_s",
    "motor_time_constant_pitch_s",
    "motor_time_constant_s",
    "thrust_slope_yaw",
    "rotor_drag_n_s_m",
    "wind_mean_n_m_s",
    "accel_bias_x_m_s2",
    "ekf_accel_bias_x_m_s2",
]
SLOPES = ["thrust_slope_roll", "thrust_slope_pitch", "thrust_slope_yaw"]
PARMS = ["pwm_min_us", "pwm_max_us", "thrust_expo", "thrust_max_fraction", "battery_v_max",
         "battery_v_min"]  # fmt: skip


@pytest.mark.parametrize("name", FITTED)
def test_each_fitted_number_is_the_plants_within_2_se(name, fitted, truth):
    e = fitted[0][name]
    assert e["std"] > 0, e
    assert abs(e["value"] - truth[name]) <= 2.0 * e["std"], (e["value"], e["std"], truth[name])


@pytest.mark.parametrize("name", SLOPES)
def test_each_thrust_slope_is_the_plants_within_10_percent(name, fitted, truth):
    """The rate response on 4.x (rate_response4x.py): a slope within 10 % of the plant's, as
    well as within 2 SE (above)."""
    value = fitted[0][name]["value"]
    assert abs(value / truth[name] - 1.0) <= 0.10, (value, truth[name])


@pytest.mark.parametrize("name", PARMS)
def test_each_parameter_is_the_plants_through_the_4x_renames(name, fitted, truth):
    """PARM values have no SE: equal to float32 rounding (the log stores float32)."""
    e = fitted[0][name]
    assert "std" not in e
    assert e["value"] == pytest.approx(truth[name], rel=1e-6), (e["value"], truth[name])


def test_the_windows_are_the_rules_and_the_holdout_is_fitted_by_nothing(fitted):
    """Without --fit: the rule of calibration/segments.py, printed stretch by stretch; the last
    third of the Loiter and of each ACRO burst is held out (meta's holdout windows) and no
    entry's window reaches one; the first two thirds of each are fitted."""
    from solo_sim.calibration import segments

    cal, said = fitted
    split = segments.split(LOG)
    assert all(line in said for line in split.lines())
    meta = cal["meta"]
    assert meta["fit_windows_s"] == [list(split.hover), *map(list, split.excitation)]
    assert "validation_window_s" not in meta  # log171's key; a 4.x log's are its own
    held = [tuple(w) for w in meta["holdout_windows_s"]]
    assert held == list(split.holdout) and len(held) == 4
    fitted_parts = [split.hover, *split.excitation]
    for (a, b), (c, d) in zip(fitted_parts, held, strict=True):
        assert b == c and (d - c) == pytest.approx((d - a) / 3.0, abs=2e-3)  # the last third
    for name, e in cal.items():
        for a, b in e.get("windows_s", []) if isinstance(e, dict) else []:
            assert all(b <= lo or a >= hi for lo, hi in held), (name, a, b)
    assert len(split.excitation) == 3


def test_the_fits_that_cannot_run_on_a_4x_log_say_why_and_fit_nothing(fitted):
    cal, said = fitted
    for stage, why in NOT_ON_4X.items():
        assert f"not run on a 4.x log: {stage}: {why}" in said
    absent = ("delay_total_s", "battery_open_circuit_v",
              "gyro_noise_density_rad_s_rthz", "flapping_n_m_s_m", "gnss_rate_hz")  # fmt: skip
    assert all("not identified from this log" in cal[name]["method"] for name in absent)
    assert cal["meta"]["firmware"] == "ArduCopter V4.7.0-dev (2598e9d4)"


@pytest.mark.parametrize(
    "log, fit, message",
    [
        (LOG, "58:92", "--fit: give the hover window first"),
        (LOG, "58:92,abc", "--fit: 'abc' is not START:END"),
        (LOG, "92:58,93:103", "--fit: '92:58': need 0 <= START < END"),
        (LOG171, "86:150,217.2:239", "is an ArduCopter 3.3 log"),
        (LOG, "--holdout 60:70", "--holdout: 60:70 overlaps the fit window 56.039:80.372"),
        (LOG, "--holdout 81:92,99:101", "--holdout: 99:101 overlaps the fit window 93.539:100.207"),
        (LOG171, "--holdout 150:217", "log171.bin is an ArduCopter 3.3 log"),
    ],
)
def test_bad_fit_windows_are_one_line_and_exit_2(log, fit, message, tmp_path):
    given = fit.split() if fit.startswith("--") else ["--fit", fit]
    r = subprocess.run([SOLO_SIM, "calibrate", str(log), *given, "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=120, cwd=REPO)  # fmt: skip
    assert r.returncode == 2, r.stderr
    line = r.stderr.strip()
    assert "\n" not in line and message in line and given[0] in line, line
    assert not (tmp_path / "o").exists()


def test_explicit_fit_windows_give_the_rules_numbers(fitted, tmp_path):
    """--fit with the rule's own windows fits the same numbers (the windows are the only input
    the rule chooses)."""
    cal, _ = fitted
    text = ",".join(f"{a!r}:{b!r}" for a, b in cal["meta"]["fit_windows_s"])
    toml, _ = calibrate(LOG, tmp_path, progress=lambda _: None, fit=text)
    with open(toml, "rb") as f:
        again = tomllib.load(f)
    for name in ("rotor_ref_thrust_n", "rotor_drag_n_s_m", "pwm_min_us"):
        assert math.isclose(again[name]["value"], cal[name]["value"], rel_tol=1e-12)


@pytest.fixture(scope="module")
def drag_with_flown_wind(fitted, flown_wind):
    """The drag fit's regression on its own samples, given the wind the plant flew at each
    sample in place of a constant one: (drag N s/m, offset x, offset y m/s²) and their SEs
    (block bootstrap, as the fit's)."""
    cal, _ = fitted
    window = tuple(cal["rotor_drag_n_s_m"]["windows_s"][0])
    records = records_as_33(flightlog.read_records(LOG, RECORD_TYPES_4X))
    seg = fit_samples(records, window, Windows(window, ()))
    t, x, y = _drag_rows(seg)
    tw, wind = flown_wind
    w_ned = np.stack([np.interp(t, tw, wind[:, k]) for k in range(3)], -1)
    w_body = np.einsum("nji,nj->ni", _rotation(seg, t), w_ned)  # NED to body: Rᵀ w
    n = len(t)
    rows = np.zeros((n, 2, 3))
    rows[:, :, 0] = x.reshape(n, 2, 5)[:, :, 0] + w_body[:, :2]  # -(v_b - w_b)
    rows[:, 0, 1] = rows[:, 1, 2] = 1.0  # the offsets
    rows = rows.reshape(2 * n, 3)

    def estimate(w):
        p = _wls(rows, y, None if w is None else np.repeat(w, 2))
        return np.array([p[0] * MASS_KG, p[1], p[2]])

    return estimate(None), _bootstrap_std(estimate, _Design.of([(t, 0)]))


@pytest.mark.parametrize(
    "k, name",
    [
        pytest.param(0, "rotor_drag_n_s_m", marks=pytest.mark.xfail(
            strict=True, reason="0.2727 ± 0.0008 N s/m against 0.2746: 0.7 % low, 2.2 SE")),
        (1, "accel_bias_x_m_s2"),
        (2, "accel_bias_y_m_s2"),
    ],
)  # fmt: skip
def test_given_the_flown_wind_the_drag_fit_comes_near_its_truth(k, name, truth,
                                                                drag_with_flown_wind):  # fmt: skip
    """The drag fit holds the wind constant over its window (17 % high, above, within its wide
    SE); the same regression given the wind the plant flew recovers the offsets within 2 SE and
    brings the drag slope to 0.7 % of the plant's (2.2 SE of a much smaller SE, xfail): most of
    the error is the fit's constant wind, not its drag model or the 4.x records."""
    est, se = drag_with_flown_wind
    assert abs(est[k] - truth[name]) <= 2.0 * se[k], (est[k], se[k], truth[name])


def test_the_yaw_fit_needs_the_rotors_spin_up_reaction(fitted, truth):
    """calibrate's yaw model has the rotors' spin-up reaction, a lead sized from the airframe's
    rotor inertia and hover speed (the Solo's, as the plant's: spin_up_lead_s equals the plant's
    I_r (dω/dT) / c at hover, ω ∝ √T, plant/motors.py's ``motors_step`` linearised), and its yaw
    slope and τ are the plant's within 2 SE (above). The same fit without it misses: the slope
    15 % high and τ at its bound, 0; so the term is what the yaw fit needed."""
    cal, _ = fitted
    plant = _example().known_scenario(SEED).plant
    t_hover_n = MASS_KG * GRAVITY_M_S2 / 4.0
    d_omega_d_thrust = plant.hover_rotor_speed_rad_s / (2.0 * t_hover_n)
    plant_lead_s = plant.rotor_inertia_kg_m2 * d_omega_d_thrust / YAW_COEFFICIENT_M
    assert spin_up_lead_s(Airframe()) == pytest.approx(plant_lead_s, rel=1e-12)
    assert f"a {plant_lead_s:.3f} s lead" in cal["thrust_slope_yaw"]["method"]
    windows = [tuple(w) for w in cal["meta"]["fit_windows_s"]]
    wins = Windows(windows[0], tuple(windows[1:]))
    records = records_as_33(flightlog.read_records(LOG, RECORD_TYPES_4X))
    params = params_as_33(flightlog.read_params(LOG))
    f_ref = cal["rotor_ref_thrust_n"]["value"]
    segs = [Segment4x.of(records, w, wins, params, f_ref) for w in wins.acro]
    fit = fit_rate_response(segs, pid_vector_4x(params), params["INS_GYRO_FILTER"], np.ones(3),
                            sim=simulate_4x)  # fmt: skip
    assert fit.b[2] / truth["thrust_slope_yaw"] - 1.0 > 0.10, fit.b[2]
    assert fit.tau[2] < 0.01 < truth["motor_time_constant_s"] / 2.0, fit.tau[2]


def test_what_the_log_cannot_give_is_the_users_and_carries_its_source(fitted, tmp_path):
    """--inertia doubled: the same motion asks for twice the thrust slope (the slope is the
    thrust model's torque over the inertia, and the torque is unchanged); --mass doubled: F_ref
    and the drag (forces per mass) double, and the inertia, scaled with it, keeps the slopes
    (with --hover-rotor-speed doubled too, which keeps the spin-up reaction's lead I_r ω / (2 T
    c)); --rotor-inertia halved: the yaw fit alone changes. Every number's source is in [meta].
    """
    from solo_sim.calibration.airframe import SCALED, airframe

    cal, _ = fitted
    runs = {}
    for name, frame in (("inertia", airframe(None, None, "0.0177,0.031,0.04618")),
                        ("mass", airframe(3.0, None, None, None, 1050.0)),
                        ("rotor", airframe(None, None, None, 1.25e-5))):  # fmt: skip
        toml, _ = calibrate(LOG, tmp_path / name, progress=lambda _: None, frame=frame)
        with open(toml, "rb") as f:
            runs[name] = tomllib.load(f)
    for axis in ("roll", "pitch", "yaw"):
        k = f"thrust_slope_{axis}"
        assert runs["inertia"][k]["value"] == pytest.approx(2 * cal[k]["value"], rel=1e-3)
        assert runs["mass"][k]["value"] == pytest.approx(cal[k]["value"], rel=1e-3)
    for k in ("rotor_ref_thrust_n", "rotor_drag_n_s_m"):
        assert runs["mass"][k]["value"] == pytest.approx(2 * cal[k]["value"], rel=1e-9)
    assert runs["inertia"]["rotor_ref_thrust_n"]["value"] == cal["rotor_ref_thrust_n"]["value"]
    rotor = runs["rotor"]
    for k in ("thrust_slope_roll", "motor_time_constant_pitch_s", "rotor_ref_thrust_n"):
        # The mixer couples the axes (yaw's room), so roll and pitch move, by about 1e-8.
        assert rotor[k]["value"] == pytest.approx(cal[k]["value"], rel=1e-6)
    assert abs(rotor["thrust_slope_yaw"]["value"] / cal["thrust_slope_yaw"]["value"] - 1) > 0.03
    assert rotor["meta"]["rotor_inertia_kg_m2"] == 1.25e-5
    assert rotor["meta"]["rotor_inertia_kg_m2_source"] == "--rotor-inertia"
    assert runs["mass"]["meta"]["hover_rotor_speed_rad_s_source"] == "--hover-rotor-speed"
    assert cal["meta"]["rotor_inertia_kg_m2_source"].startswith("the Solo's, assumed: a 10 in")
    meta = runs["mass"]["meta"]
    assert (meta["mass_kg"], meta["mass_kg_source"]) == (3.0, "--mass")
    assert meta["inertia_kg_m2_source"] == SCALED
    assert meta["inertia_kg_m2"] == pytest.approx([2 * x for x in cal["meta"]["inertia_kg_m2"]])
    assert cal["meta"]["mass_kg_source"].startswith("Table 1")


@pytest.mark.parametrize(
    ("args", "message"),
    [(["--mass", "-1"], "--mass: must be between 0.05 and 50 kg, got -1"),
     (["--mass", "nan"], "--mass: must be between 0.05 and 50 kg, got nan"),
     (["--arm", "9"], "--arm: must be between 0.03 and 2 m, got 9"),
     (["--rotor-inertia", "0"], "--rotor-inertia: must be between 1e-09 and 0.01 kg m^2, got 0"),
     (["--hover-rotor-speed", "inf"],
      "--hover-rotor-speed: must be between 50 and 5000 rad/s, got inf"),
     (["--inertia", "0.01,0.01,0.03"], "--inertia: 0.01,0.01,0.03 breaks the triangle"),
     (["--inertia", "a,b,c"], "--inertia: expected IXX,IYY,IZZ in kg m^2, got 'a,b,c'"),
     (["--inertia", "0.01,0.02"], "--inertia: expected three positive numbers")],
)  # fmt: skip
def test_an_airframe_no_quadrotor_has_is_one_line_and_exit_2(args, message, tmp_path):
    r = subprocess.run([SOLO_SIM, "calibrate", str(LOG), *args, "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=120)  # fmt: skip
    assert r.returncode == 2 and message in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert not (tmp_path / "o").exists()


def test_a_33_log_is_the_solo_and_refuses_another_airframe(tmp_path):
    argv = [SOLO_SIM, "calibrate", str(LOG171), "--mass", "2", "--out", str(tmp_path / "o")]
    r = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--mass: " in r.stderr and "3.3 log" in r.stderr, r.stderr
    assert not (tmp_path / "o").exists()


def test_a_4x_calibration_is_a_whole_plant_the_solo_preset_loads(fitted, tmp_path):
    """Every entry the simulator needs is there: the log's fits, the inertia the airframe's,
    and each entry a 4.x log does not give the Solo's own, its method saying so."""
    from solo_sim.calibration.entries import REQUIRED_ENTRIES
    from solo_sim.plant.config import preset

    cal, _ = fitted
    assert set(REQUIRED_ENTRIES) <= set(cal)
    solo = tomllib.loads((REPO / "models" / "solo" / "calibration.toml").read_text())
    for name in ("battery_open_circuit_v", "gyro_noise_density_rad_s_rthz", "flapping_n_m_s_m"):
        assert "not identified from this log" in cal[name]["method"]
        assert cal[name]["value"] == solo[name]["value"] and cal[name]["quality"] == "assumed"
    assert cal["inertia_xx_kg_m2"]["method"].startswith("input, not a fit")
    toml, _ = calibrate(LOG, tmp_path, progress=lambda _: None)
    plant = preset("solo", toml)
    assert plant.motors.ref_thrust_n == cal["rotor_ref_thrust_n"]["value"]
    assert plant.thrust_slope_pitch == cal["thrust_slope_pitch"]["value"]


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda src, dst: without(src, dst, {"RCOU"}),
         "no RCOU records (calibrate needs them: see LOG_BITMASK)"),
        (lambda src, dst: without(src, dst, {"IMU"}), "no IMU records"),
        (lambda src, dst: replaced(src, dst, b"ArduCopter V4.7.0-dev (2598e9d4)",
                                   b"ArduPlane V4.7.0-dev (2598e9d4)"),
         "'ArduPlane V4.7.0-dev (2598e9d4)' is not ArduCopter: solo-sim reads multicopter "
         "(ArduCopter) logs only"),
    ],
    ids=["no-rcou", "no-imu", "arduplane"],
)  # fmt: skip
def test_a_log_calibrate_cannot_use_is_one_line_naming_why(edit, message, tmp_path):
    """The real SITL log less its motor outputs, less its IMU, or as another vehicle's
    firmware would have written it: one line naming the log and what it lacks, exit 2, no
    folder."""
    log = edit(LOG, tmp_path / "edited.bin")
    out = tmp_path / "o"
    r = subprocess.run([SOLO_SIM, "calibrate", str(log), "--out", str(out)], capture_output=True,
                       text=True, timeout=120)  # fmt: skip
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip() == f"solo-sim: error: {log}: {message}"
    assert not out.exists()
