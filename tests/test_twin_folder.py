"""The folder ``solo-sim calibrate`` writes is a twin: its vehicle.xml is the model solo-sim flies
(mass, inertia, rotors, thrust limit) and loads in bare MuJoCo; its README.md is a model card of
every number the twin flies on."""

import math
import re
import tomllib

import mujoco
import numpy as np
import pytest

from solo_sim import calibration as cal
from solo_sim.calibration.airframe import TABLE_1, airframe
from solo_sim.calibration.entries import Entry
from solo_sim.calibration.model_card import model_card
from solo_sim.params import ARM_LENGTH_M, MASS_KG, YAW_COEFFICIENT_M
from solo_sim.resources import resolve_file, solo_dir
from solo_sim.scenario import load_scenario
from solo_sim.sim import scenario_vehicle
from solo_sim.vehicle_file import load_vehicle, with_vehicle

from .conftest import REPO

# (log, --mass, --arm, --inertia, the plant's frame): the two known-truth 4.x vehicles.
FOUR_X = {
    "quad-x-heavy": ("sitl-quad-x-heavy/quad_x_heavy_sitl_seed23.bin", 2.5, 0.3,
                     "0.0321,0.0385,0.0675", "x"),
    "quad-plus": ("sitl-quad-plus/quad_plus_sitl_seed23.bin", 1.2, 0.25, None, "plus"),
}  # fmt: skip
# Per motor, ArduCopter's direction of its rotor from the centre in FLU (x forward, y left) and
# its spin: CCW (seen from above) yaws the body clockwise, a -c reaction about z-up.
LAYOUT = {
    "x": (((1, -1), -1), ((-1, 1), -1), ((1, 1), 1), ((-1, -1), 1)),
    "plus": (((0, -1), -1), ((0, 1), -1), ((1, 0), 1), ((-1, 0), 1)),
}
MJCF_DIGITS = 1e-5  # MuJoCo's XML writer keeps 6 significant digits
T = np.diag([1.0, -1.0, -1.0])  # MuJoCo's FLU body axes as the paper's FRD (frames.py)


@pytest.fixture(scope="module", params=["solo", *sorted(FOUR_X)])
def twin(request, tmp_path_factory):
    """A twin folder, its mass (kg), arm (m) and frame: the committed models/solo/ (Table 1's
    Solo, X frame), or a 4.x known-truth log's, calibrated here."""
    if request.param == "solo":
        return solo_dir(), MASS_KG, ARM_LENGTH_M, "x"
    log, mass, arm, inertia, frame = FOUR_X[request.param]
    out = tmp_path_factory.mktemp(request.param)
    cal.calibrate(REPO / "data" / log, out, progress=lambda _: None,
                  frame=airframe(mass, arm, inertia))  # fmt: skip
    return out, mass, arm, frame


def _inertia_frd(model: mujoco.MjModel) -> np.ndarray:
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.body("base_link").iquat)
    rot = rot.reshape(3, 3)
    return T @ rot @ np.diag(model.body("base_link").inertia) @ rot.T @ T


def test_vehicle_xml_is_the_twin_solo_sim_flies(twin):
    out, mass, arm, frame = twin
    model = mujoco.MjModel.from_xml_path(str(out / "vehicle.xml"))
    vf = load_vehicle(out / "vehicle.toml")
    flown = scenario_vehicle(with_vehicle(load_scenario(resolve_file("nominal")), vf)).model
    body = model.body("base_link")
    assert body.mass[0] == pytest.approx(mass, rel=MJCF_DIGITS)
    assert body.mass[0] == pytest.approx(flown.body("base_link").mass[0], rel=MJCF_DIGITS)
    np.testing.assert_allclose(np.diag(_inertia_frd(model)), vf.plant["inertia_kg_m2"],
                               rtol=MJCF_DIGITS)  # fmt: skip
    np.testing.assert_allclose(_inertia_frd(model), _inertia_frd(flown), rtol=MJCF_DIGITS,
                               atol=1e-12)  # fmt: skip
    f_ref = tomllib.loads((out / "calibration.toml").read_text())["rotor_ref_thrust_n"]["value"]
    for k, ((sx, sy), spin) in enumerate(LAYOUT[frame]):
        pos = model.site(f"rotor{k + 1}").pos
        assert math.hypot(pos[0], pos[1]) == pytest.approx(arm, rel=MJCF_DIGITS), k
        np.testing.assert_array_equal(np.sign(pos[:2]), [sx, sy])
        np.testing.assert_allclose(pos, flown.site(f"rotor{k + 1}").pos, rtol=MJCF_DIGITS)
        act = model.actuator(f"thrust{k + 1}")
        assert act.gear[5] == pytest.approx(spin * YAW_COEFFICIENT_M), k
        # Clamped at the most one rotor gives: bare MuJoCo has no firmware mixer to limit it.
        assert model.actuator_ctrllimited[k] == 1
        np.testing.assert_allclose(act.ctrlrange, [0.0, f_ref], rtol=MJCF_DIGITS)
    assert model.opt.timestep == flown.opt.timestep


def test_vehicle_xml_hovers_on_its_keyframe_without_warnings(twin):
    out, mass, _, _ = twin
    model = mujoco.MjModel.from_xml_path(str(out / "vehicle.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    g = -model.opt.gravity[2]
    np.testing.assert_allclose(data.ctrl, mass * g / 4.0, rtol=MJCF_DIGITS)
    for _ in range(2000):
        mujoco.mj_step(model, data)
    assert [w.number for w in data.warning] == [0] * len(data.warning)
    # 2 s: thrusts rounded to 6 digits leave at most g 1e-5 t² / 2 = 2e-4 m of drift.
    np.testing.assert_allclose(data.qpos[:3], [0.0, 0.0, 2.0], atol=2e-4)
    np.testing.assert_allclose(data.qpos[3:], [1.0, 0.0, 0.0, 0.0], atol=1e-9)


def test_model_card_names_every_number_with_its_source(twin):
    out, mass, arm, frame = twin
    card = (out / "README.md").read_text(encoding="utf-8")
    doc = tomllib.loads((out / "calibration.toml").read_text(encoding="utf-8"))
    meta = doc.pop("meta")
    for name, e in doc.items():
        row = next(line for line in card.splitlines() if line.startswith(f"| `{name}` |"))
        assert f"| {e['value']:.6g} | {e['unit']} |" in row, name
        if e["quality"] != "assumed" and not e["method"].startswith("PARM "):
            assert e["quality"] in row and e["method"] in row, name  # fit quality and method
    # A 3.3 log is log171's Solo: its [meta] names no airframe, which is Table 1's.
    source = {k: meta.get(f"{k}_source", TABLE_1) for k in ("mass_kg", "arm_m", "inertia_kg_m2")}
    assert f"| mass | {mass:.6g} | kg | {source['mass_kg']} |" in card
    assert f"| {arm:.6g} | m | {source['arm_m']} |" in card
    assert f"| kg m² | {source['inertia_kg_m2']} |" in card
    fit = ", ".join(f"{a:g}-{b:g}" for a, b in meta["fit_windows_s"])
    held = meta.get("holdout_windows_s") or [meta["validation_window_s"]]  # 4.x's, or log171's
    held_text = ", ".join(f"{a:g}-{b:g}" for a, b in held)
    assert f"- Fitted: {fit}." in card and f"- Held out: {held_text};" in card
    assert ("Quad X" if frame == "x" else "Quad +") in card
    bundled = meta["log_file"] == "log171.bin"
    assert ("the bundled log171.bin is CC BY-SA 3.0" in card) == bundled
    assert ("say under which licence you share them" in card) != bundled


def test_model_card_keeps_a_bar_in_a_method_inside_its_cell():
    e = Entry(1.0, "N", "LS of |f| on a window", "R² 0.9")
    meta = {"log_file": "x.bin", "firmware": "ArduCopter V4.7.0", "fit_windows_s": [[1.0, 2.0]],
            "holdout_windows_s": []}  # fmt: skip
    card = model_card({"rotor_ref_thrust_n": e}, meta, airframe(None, None, None), "x", "x.bin")
    row = next(line for line in card.splitlines() if line.startswith("| `rotor_ref_thrust_n`"))
    assert "LS of \\|f\\| on a window" in row
    assert len(re.split(r"(?<!\\)\|", row)) == 7 + 2  # seven cells: the escaped bars end none
    assert "- Held out: none." in card
