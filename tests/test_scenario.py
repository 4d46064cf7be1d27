"""Scenario files: the paper's three load as specified; every kind of bad input is refused
with one line that names the file and the key."""

import math

import numpy as np
import pytest

from solo_sim import params
from solo_sim.errors import InputError, ScenarioError, UnphysicalVehicleError, printable
from solo_sim.scenario import (
    OVERRIDE_FLAGS,
    OVERRIDE_NAMES,
    late_steps_warning,
    load_scenario,
    parse_scenario,
    with_overrides,
)
from solo_sim.sim import run

from .bad_calibrations import BAD_CALIBRATIONS, IDS, scenario_beside, write_calibration


def test_nominal_is_the_papers_section_iv_a(paper_scenarios):
    s = paper_scenarios["nominal"]
    assert s.duration_s == 5.0
    assert s.sim.physics_rate_hz == 1000 and s.sim.control_rate_hz == 1000
    assert s.sim.actuation == "ideal"
    steps = {(st.axis, st.time_s, round(math.degrees(st.value_rad), 9)) for st in s.reference.steps}
    assert steps == {("roll", 0.5, -10.0), ("pitch", 1.0, 10.0), ("yaw", 2.0, 45.0)}
    assert s.disturbance.mean_n_m == (0.0, 0.0, 0.0)


def test_disturbance_and_parametric_differ_from_nominal_only_as_the_paper_says(paper_scenarios):
    nom, dist, par = (paper_scenarios[k] for k in ("nominal", "disturbance", "parametric"))
    assert dist.reference == nom.reference and par.reference == nom.reference
    assert dist.disturbance.mean_n_m == (0.5, 0.5, 0.5)
    assert dist.disturbance.std_n_m == (0.0, 0.0, 0.0)
    assert par.vehicle.payload_mass_kg == params.PAYLOAD_MASS_KG
    assert par.vehicle.inertia_delta_kg_m2 == params.INERTIA_DELTA_KG_M2


def test_parametric_vehicle_is_heavier_and_physical(paper_scenarios):
    res = run(with_overrides(paper_scenarios["parametric"], duration_s=0.01))
    assert res.vehicle.mass_kg == pytest.approx(2.3)
    eig = np.linalg.eigvalsh(res.vehicle.inertia_frd_kg_m2)
    assert np.all(eig > 0) and eig[0] + eig[1] >= eig[2]
    # MuJoCo's principal moments are the same body.
    np.testing.assert_allclose(np.sort(res.vehicle.model.body_inertia[1]), eig, rtol=1e-9)


GOOD = "duration_s = 1.0\n[reference]\nroll_deg = [[0.5, -10.0]]\n"

BAD = [
    ("duration_s = 1.0\nfoo = 1\n", "t.toml: foo: unknown key"),
    ("[sim]\nphysics_hz = 1000\n", "t.toml: sim.physics_hz: unknown key"),
    ("duration_s = 'long'\n", "t.toml: duration_s: expected a number, got 'long'"),
    ("duration_s = nan\n", "t.toml: duration_s: must be finite, got nan"),
    ("duration_s = inf\n", "t.toml: duration_s: must be finite, got inf"),
    ("duration_s = 0.0\n", "t.toml: duration_s: must be > 0 and <= 1000, got 0"),
    ("duration_s = 36000.0\n", "t.toml: duration_s: must be > 0 and <= 1000, got 36000"),
    ("duration_s = 1.0005\n", "t.toml: duration_s: 1.0005 s is not a whole number of control"),
    ("seed = -1\n", "t.toml: seed: must be between 0 and"),
    ("seed = 1.5\n", "t.toml: seed: expected an integer, got 1.5"),
    (
        "[sim]\ncontrol_rate_hz = 300\n",
        "t.toml: sim.control_rate_hz: 300 Hz does not divide the physics rate 1000 Hz exactly",
    ),
    ("[sim]\ncontrol_rate_hz = 2000\n", "t.toml: sim.control_rate_hz: must be between 1 and 1000"),
    ("[sim]\nphysics_rate_hz = 0\n", "t.toml: sim.physics_rate_hz: must be between 100 and"),
    ("[sim]\nactuation = 'magic'\n", "t.toml: sim.actuation: must be one of ideal, rotor"),
    ("[controller]\nname = 'lqr'\n", "t.toml: controller.name: unknown controller 'lqr'"),
    (
        "[controller]\nname = 'atsmc'\n[controller.gains]\nmu = [0.25, 0.25]\n",
        "t.toml: controller.gains.mu: expected a list of 3 numbers",
    ),
    (
        "[controller]\n[controller.gains]\nlambda = [1.0, nan, 1.0]\n",
        "t.toml: controller.gains.lambda: must be finite",
    ),
    (
        "[controller.gains]\nmu = [0.25, 1.5, 0.25]\n",
        "t.toml: controller.gains.mu: must be in (0, 1) on every axis (Eq. 17)",
    ),
    (
        "[controller.gains]\nalpha_max = [2.0, 2.12, 2.12]\n",
        "t.toml: controller.gains.alpha_max: must exceed alpha_min on every axis",
    ),
    (
        "[controller.gains]\nlambda = [4.68, 0.0, 3.84]\n",
        "t.toml: controller.gains.lambda: must be > 0 on every axis",
    ),
    (
        "[reference]\nroll_deg = [[0.5]]\n",
        "t.toml: reference.roll_deg: expected [time_s, angle_deg]",
    ),
    (
        "[reference]\nroll_deg = [[1.0, 5.0], [0.5, 5.0]]\n",
        "t.toml: reference.roll_deg: step times must be >= 0 s and increasing",
    ),
    (
        "[reference]\npitch_deg = [[0.5, 90.0]]\n",
        "t.toml: reference.pitch_deg: angle must be within ±90 deg (paper A.4)",
    ),
    ("[reference]\nyaw = [[0.5, 9.0]]\n", "t.toml: reference.yaw: unknown key"),
    (
        "[disturbance]\ntorque_mean_n_m = [0.5, 0.5]\n",
        "t.toml: disturbance.torque_mean_n_m: expected a list of 3 numbers",
    ),
    (
        "[disturbance]\ntorque_std_n_m = [0.1, -0.1, 0.0]\n",
        "t.toml: disturbance.torque_std_n_m: every element must be between 0 and 10",
    ),
    (
        "[disturbance]\ntorque_mean_n_m = [1e9, 0, 0]\n",
        "t.toml: disturbance.torque_mean_n_m: every element must be between -10 and 10",
    ),
    (
        "[vehicle]\npayload_mass_kg = -0.8\n",
        "t.toml: vehicle.payload_mass_kg: must be >= 0 and <= 10, got -0.8",
    ),
    (
        "[vehicle]\nrotor_max_thrust_n = 0.0\n",
        "t.toml: vehicle.rotor_max_thrust_n: must be > 0 and <= 100, got 0",
    ),
    (
        "[vehicle]\ninertia_delta = [[0, 1e-3, 0], [0, 0, 0], [0, 0, 0]]\n",
        "t.toml: vehicle.inertia_delta: must be symmetric",
    ),
    (
        "[vehicle]\ninertia_delta = [[0, 0], [0, 0]]\n",
        "t.toml: vehicle.inertia_delta: expected a 3x3 matrix",
    ),
    (
        "[vehicle]\npayload_offset_m = 'below'\n",
        "t.toml: vehicle.payload_offset_m: expected a list of 3 numbers",
    ),
    ("duration_s = [\n", "t.toml: not valid TOML"),
    ("sim = 3\n", "t.toml: sim: expected a table"),
    ("[thrust]\naltitude_hold = 1\n", "t.toml: thrust.altitude_hold: expected true or false"),
]


@pytest.mark.parametrize(("text", "message"), BAD, ids=[m for _, m in BAD])
def test_bad_scenario_is_refused_with_file_and_key(text, message):
    with pytest.raises(InputError) as err:
        parse_scenario(text, "t.toml")
    assert str(err.value).startswith(message)
    assert "\n" not in str(err.value)


def test_good_scenario_parses():
    s = parse_scenario(GOOD, "t.toml")
    assert s.name == "t" and s.reference.steps[0].value_rad == pytest.approx(math.radians(-10))


def test_missing_file():
    with pytest.raises(ScenarioError, match=r"^nope/x.toml: no such scenario file$"):
        load_scenario("nope/x.toml")


def _delta_only():
    rows = ", ".join("[" + ", ".join(repr(v) for v in r) + "]" for r in params.INERTIA_DELTA_KG_M2)
    return f"[vehicle]\ninertia_delta = [{rows}]\n"


def test_table_1_plus_delta_i_alone_is_refused_naming_eigenvalues():
    scn = parse_scenario(_delta_only(), "t.toml")
    with pytest.raises(UnphysicalVehicleError) as err:
        run(scn)
    msg = str(err.value)
    assert msg.startswith(
        "t.toml: vehicle.inertia_delta / vehicle.payload_*: the vehicle's "
        "inertia is not positive definite (eigenvalues -0.0002951, "
    )


def test_payload_too_close_breaks_the_triangle_inequality():
    scn = parse_scenario(
        _delta_only() + "payload_mass_kg = 0.8\npayload_offset_m = [0, 0, 0.1]\n", "t.toml"
    )
    with pytest.raises(UnphysicalVehicleError, match="break the triangle inequality"):
        run(scn)


def test_overrides_are_checked_and_named_as_asked():
    s = parse_scenario(GOOD, "t.toml")
    assert with_overrides(s, duration_s=2.0, seed=4).duration_s == 2.0
    with pytest.raises(ScenarioError, match=r"^t.toml: duration_s: 0.0005 s is not a whole"):
        with_overrides(s, duration_s=0.0005)
    with pytest.raises(ScenarioError, match=r"^t.toml: --duration: 0.0005 s is not a whole"):
        with_overrides(s, duration_s=0.0005, names=OVERRIDE_FLAGS)
    for names in (OVERRIDE_NAMES, OVERRIDE_FLAGS):
        for key, value, tail in [
            ("duration_s", float("nan"), "must be finite, got nan"),
            ("seed", "abc", "expected an integer, got 'abc'"),
            ("plant", "moon", "must be one of paper, solo; got 'moon'"),
            ("controller", 3, "expected a controller's name, got 3"),
            ("controller", "nope", "unknown controller 'nope' (known: "),
        ]:
            with pytest.raises(InputError) as e:
                with_overrides(s, **{key: value}, names=names)
            assert str(e.value).startswith(f"{names[key]}: {tail}")


# --- hostile numbers, nesting and characters (each through a real file) ---------------------

BIG = "1" + "0" * 400  # a TOML integer past the float range (about 1e400)
PAST = "must be a finite number, got an integer past the float range (about 1e400)"

HUGE = [
    (f"duration_s = {BIG}\n", "duration_s"),
    (f"[disturbance]\ntorque_mean_n_m = [0, {BIG}, 0]\n", "disturbance.torque_mean_n_m"),
    (f"[disturbance]\nstart_s = {BIG}\n", "disturbance.start_s"),
    (f"[reference]\nroll_deg = [[{BIG}, 5.0]]\n", "reference.roll_deg"),
    (f"[reference]\nyaw_deg = [[0.5, {BIG}]]\n", "reference.yaw_deg"),
    (f"[initial]\nroll_deg = {BIG}\n", "initial.roll_deg"),
    (f"[vehicle]\npayload_mass_kg = {BIG}\n", "vehicle.payload_mass_kg"),
    (f"[vehicle]\ninertia_delta = [[{BIG}, 0, 0], [0, 0, 0], [0, 0, 0]]\n",
     "vehicle.inertia_delta"),
    (f"[plant]\nlatency_s = {BIG}\n", "plant.latency_s"),
    (f"[plant]\nwind_mean_ned_m_s = [{BIG}, 0, 0]\n", "plant.wind_mean_ned_m_s"),
    (f"[controller.gains]\nmu = [0.25, {BIG}, 0.25]\n", "controller.gains.mu"),
    (f"[controller]\nname = 'pid'\n[controller.gains]\nfeed_forward = {BIG}\n",
     "controller.gains.feed_forward"),
]  # fmt: skip


@pytest.mark.parametrize(("text", "key"), HUGE, ids=[k for _, k in HUGE])
def test_an_integer_past_the_float_range_is_refused_naming_the_key(tmp_path, text, key):
    f = tmp_path / "big.toml"
    f.write_text(text)
    with pytest.raises(InputError) as err:
        load_scenario(f)
    assert str(err.value) == f"{f}: {key}: {PAST}"


def test_a_negative_integer_past_the_float_range_is_refused(tmp_path):
    f = tmp_path / "big.toml"
    f.write_text(f"duration_s = -{BIG}\n")
    with pytest.raises(ScenarioError, match=r"duration_s: .* \(about -1e400\)$"):
        load_scenario(f)


def test_a_huge_integer_where_an_integer_belongs_is_shown_short(tmp_path):
    f = tmp_path / "big.toml"
    f.write_text(f"seed = {BIG}\n")
    with pytest.raises(ScenarioError) as err:
        load_scenario(f)
    assert str(err.value) == (
        f"{f}: seed: must be between 0 and 9223372036854775807, got 1000000000...00000000000"
    )


def test_a_python_controller_with_a_huge_default_or_gain_is_refused(tmp_path):
    (tmp_path / "ctl.py").write_text(
        "class Big:\n    def __init__(self, k=1.0):\n        self.k = k\n"
        "    def __call__(self, t, s, r):\n        return (0.0, 0.0, 0.0)\n"
        f"class Huge(Big):\n    def __init__(self, k={BIG}):\n        self.k = k\n"
    )
    f = tmp_path / "s.toml"
    f.write_text(f"[controller]\nname = 'ctl.py:Big'\n[controller.gains]\nk = {BIG}\n")
    with pytest.raises(InputError) as err:
        load_scenario(f)
    assert str(err.value) == f"{f}: controller.gains.k: {PAST}"
    f.write_text("[controller]\nname = 'ctl.py:Huge'\n")
    with pytest.raises(InputError, match=r"parameter 'k' needs a number .* within the float range"):
        load_scenario(f)


def test_an_integer_of_more_than_4300_digits_is_not_valid_toml(tmp_path):
    f = tmp_path / "digits.toml"
    f.write_text("[sim]\nphysics_rate_hz = " + "1" * 5000 + "\n")
    with pytest.raises(ScenarioError) as err:
        load_scenario(f)
    assert str(err.value) == f"{f}: not valid TOML: an integer has more than 4300 digits"


TOO_DEEP = "{f}: not valid TOML: arrays or inline tables nested too deeply"
DEEP = [
    ("x = " + "[" * 600 + "]" * 600, TOO_DEEP),
    ("x = " + "{a = " * 600 + "1" + "}" * 600, TOO_DEEP),
    # Deep enough for copy.deepcopy (a sweep copies its base) though tomllib parses it:
    ("[" + ".".join(["a"] * 3000) + "]\nx = 1", "{f}: a.a.a....: nested more than 64 levels deep"),
    ("[reference]\nroll_deg = [[0.5, " + "[" * 100 + "]" * 102,
     "{f}: reference.roll_deg: nested more than 64 levels deep"),
]  # fmt: skip


@pytest.mark.parametrize(("text", "message"), DEEP, ids=["arrays", "tables", "dotted", "100"])
def test_arrays_and_tables_nested_hundreds_deep_are_one_line(tmp_path, text, message):
    f = tmp_path / "deep.toml"
    f.write_text(text + "\n")
    with pytest.raises(ScenarioError) as err:
        load_scenario(f)
    assert str(err.value) == message.format(f=f)


def test_a_value_nested_deep_but_within_the_limit_is_shown_short():
    text = "[reference]\nroll_deg = [[0.5, " + "[" * 60 + "1" + "]" * 62 + "\n"
    with pytest.raises(ScenarioError) as err:
        parse_scenario(text, "t.toml")
    assert str(err.value) == "t.toml: reference.roll_deg: expected a number, got [[[[...]]]]"


CONTROL = [
    ('"a\\nb" = 1\n', "t.toml: a\\nb: unknown key"),
    ('[sim]\n"x\\u001b[31m\\r\\t" = 1\n', "t.toml: sim.x\\x1b[31m\\r\\t: unknown key"),
    ('[controller.gains]\n"mu\\u2028" = 1\n', "t.toml: controller.gains.mu\\u2028: unknown gain"),
    ('[sim]\nactuation = "a\\nb"\n',
     "t.toml: sim.actuation: must be one of ideal, rotor; got 'a\\nb'"),
    ('"飞行器" = 1\n', "t.toml: 飞行器: unknown key"),
]  # fmt: skip


@pytest.mark.parametrize(("text", "message"), CONTROL, ids=[m for _, m in CONTROL])
def test_control_characters_in_keys_and_values_are_escaped(text, message):
    with pytest.raises(InputError) as err:
        parse_scenario(text, "t.toml")
    assert str(err.value).startswith(message)
    assert str(err.value).isprintable()


def test_a_file_name_with_a_newline_is_escaped(tmp_path):
    f = tmp_path / "a\nb.toml"
    f.write_text("bogus = 1\n")
    with pytest.raises(ScenarioError) as err:
        load_scenario(f)
    assert str(err.value) == f"{tmp_path}/a\\nb.toml: bogus: unknown key"


def test_printable_escapes_what_repr_escapes_and_keeps_unicode():
    assert printable("a\nb\r\t\x1b[0m\x00\x7f\u2028\u200b") == (
        "a\\nb\\r\\t\\x1b[0m\\x00\\x7f\\u2028\\u200b"
    )
    assert printable("飞行器 ±90 deg 'q' C:\\x") == "飞行器 ±90 deg 'q' C:\\x"


def test_a_long_list_is_shown_short():
    text = "[disturbance]\ntorque_mean_n_m = [" + ", ".join(["0"] * 100_000) + "]\n"
    with pytest.raises(ScenarioError) as err:
        parse_scenario(text, "t.toml")
    assert str(err.value) == (
        "t.toml: disturbance.torque_mean_n_m: expected a list of 3 numbers, "
        "got [0, 0, 0, 0, 0, 0, ...]"
    )


def test_the_late_steps_warning_lists_the_first_five_of_many():
    pairs = ", ".join(f"[{1 + i * 0.001:.3f}, 5.0]" for i in range(1000))
    scn = parse_scenario(f"duration_s = 2.0\n[reference]\nroll_deg = [{pairs}]\n", "s.toml")
    line = late_steps_warning(with_overrides(scn, duration_s=0.5))
    assert line == (
        "s.toml: reference: the run ends at 0.5 s, so these steps are never flown: roll 5 deg at "
        "1 s, roll 5 deg at 1.001 s, roll 5 deg at 1.002 s, roll 5 deg at 1.003 s, roll 5 deg at "
        "1.004 s and 995 more"
    )


# --------------------------------------------------------------------------------------------
# [plant] calibration: a calibration file beside the scenario, checked as the [plant] table is


@pytest.mark.parametrize(("entry", "key", "text", "tail"), BAD_CALIBRATIONS, ids=IDS)
def test_a_bad_calibration_file_is_refused_naming_the_file_and_key(
    tmp_path, entry, key, text, tail
):
    cal = write_calibration(tmp_path / "cal.toml", entry, key, text)
    with pytest.raises(InputError) as e:
        load_scenario(scenario_beside(tmp_path))
    assert str(e.value) == f"{cal.resolve()}: {tail}"


def test_a_value_the_plant_table_refuses_the_calibration_file_refuses_alike(tmp_path):
    scn = tmp_path / "plant.toml"
    scn.write_text('[plant]\npreset = "solo"\nmotor_time_constant_s = -0.5\n')
    with pytest.raises(InputError) as in_table:
        load_scenario(scn)
    write_calibration(tmp_path / "cal.toml", "motor_time_constant_s", "value", "-0.5")
    with pytest.raises(InputError) as in_file:
        load_scenario(scenario_beside(tmp_path))
    table_tail = str(in_table.value).removeprefix(f"{scn}: plant.motor_time_constant_s: ")
    file_tail = str(in_file.value).split("motor_time_constant_s.value: ")[1]
    assert table_tail == file_tail == "must be >= 0 and <= 1, got -0.5"


def test_the_calibration_path_is_relative_to_the_scenario_file(tmp_path, monkeypatch):
    folder, elsewhere = tmp_path / "scenarios", tmp_path / "elsewhere"
    folder.mkdir(), elsewhere.mkdir()
    cal = write_calibration(folder / "cal.toml", "motor_time_constant_s", "value", "0.05")
    monkeypatch.chdir(elsewhere)
    scn = load_scenario(scenario_beside(folder))
    assert scn.plant.motor_time_constant_s == 0.05 and scn.plant.calibration == str(cal.resolve())
    # --plant solo re-reads the table: the same file, from the same folder.
    again = with_overrides(scn, plant="solo")
    assert again.plant.motor_time_constant_s == 0.05


def test_a_missing_calibration_file_names_the_scenario_file_and_key(tmp_path):
    scn = scenario_beside(tmp_path, "nope.toml")
    with pytest.raises(InputError) as e:
        load_scenario(scn)
    assert str(e.value) == (
        f"{scn}: plant.calibration: no such calibration file {(tmp_path / 'nope.toml').resolve()} "
        "(a relative path is from the scenario file's folder)"
    )


def test_a_calibration_file_edited_between_loads_is_read_again(tmp_path):
    write_calibration(tmp_path / "cal.toml", "motor_time_constant_s", "value", "0.05")
    scn = scenario_beside(tmp_path)
    assert load_scenario(scn).plant.motor_time_constant_s == 0.05
    write_calibration(tmp_path / "cal.toml", "motor_time_constant_s", "value", "0.125")
    assert load_scenario(scn).plant.motor_time_constant_s == 0.125
