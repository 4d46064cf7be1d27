"""Every model file compiles and steps without warnings, and matches Table 1 and Eqs. 3-6."""

import mujoco
import numpy as np
import pytest

from solo_sim import params
from solo_sim.mixer import mixer_matrix
from solo_sim.resources import models_dir

MODELS = sorted(models_dir().glob("*.xml"))


def test_both_models_are_found():
    assert {p.name for p in MODELS} == {"scene.xml", "solo_quad.xml"}


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.name)
def test_model_compiles_and_hovers_without_warnings(path):
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
    for _ in range(2000):
        mujoco.mj_step(m, d)
    assert [w.number for w in d.warning] == [0] * len(d.warning)
    # The hover keyframe's thrusts balance gravity exactly: the vehicle stays put.
    np.testing.assert_allclose(d.qpos[:3], [0.0, 0.0, 2.0], atol=1e-9)
    np.testing.assert_allclose(d.qvel, 0.0, atol=1e-9)


@pytest.fixture(scope="module")
def quad():
    return mujoco.MjModel.from_xml_path(str(models_dir() / "solo_quad.xml"))


def test_mass_and_inertia_are_table_1(quad):
    body = quad.body("base_link")
    assert body.mass[0] == pytest.approx(params.MASS_KG)
    np.testing.assert_allclose(body.inertia, params.INERTIA_KG_M2, rtol=1e-12)
    np.testing.assert_allclose(body.ipos, 0.0)
    # Visual and collision geoms carry no mass: the explicit inertial is the whole body.
    assert quad.nbody == 2


def test_actuators_are_thrust1_to_4(quad):
    names = [quad.actuator(i).name for i in range(quad.nu)]
    assert names == ["thrust1", "thrust2", "thrust3", "thrust4"]


def test_rotor_arms_are_table_1(quad):
    for i in range(1, 5):
        pos = quad.site(f"rotor{i}").pos
        assert np.hypot(pos[0], pos[1]) == pytest.approx(params.ARM_LENGTH_M)
        assert pos[2] == 0.0


def test_each_rotor_produces_its_column_of_eq_6(quad):
    """Drive one rotor at 1 N and read MuJoCo's generalized force in the paper's FRD frame."""
    d = mujoco.MjData(quad)
    c = abs(quad.actuator("thrust1").gear[5])
    expected = mixer_matrix(params.ARM_LENGTH_M, c)
    for i in range(4):
        d.ctrl[:] = 0.0
        d.ctrl[i] = 1.0
        mujoco.mj_forward(quad, d)
        force_world = d.qfrc_actuator[:3]
        torque_flu = d.qfrc_actuator[3:6]
        torque_frd = torque_flu * np.array([1.0, -1.0, -1.0])
        np.testing.assert_allclose(torque_frd, expected[:3, i], atol=1e-12)
        np.testing.assert_allclose(force_world, [0.0, 0.0, 1.0], atol=1e-12)  # thrust is up


def test_yaw_coefficient_and_rotor_limit_are_the_model_card_values(quad):
    c = params.YAW_COEFFICIENT_M
    gears = [quad.actuator(f"thrust{i}").gear[5] for i in range(1, 5)]
    assert gears == [c, -c, c, -c]
    assert c == 0.0164
    f_max = params.MASS_KG * params.GRAVITY_M_S2 / (4 * 0.37)  # MOT_THST_HOVER 0.37
    assert params.ROTOR_MAX_THRUST_N == pytest.approx(f_max, abs=0.005)
    for i in range(4):
        assert list(quad.actuator_ctrlrange[i]) == [0.0, params.ROTOR_MAX_THRUST_N]
        assert quad.actuator_ctrllimited[i]


def test_model_card_names_the_mujoco_that_pyproject_requires_and_a_licence():
    import re
    import tomllib

    from .conftest import REPO

    deps = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]
    (spec,) = [d for d in deps if re.match(r"mujoco\b", d)]
    low, high = re.fullmatch(r"mujoco>=([\d.]+),<([\d.]+)", spec).groups()
    card = (REPO / "models" / "README.md").read_text()
    assert f"(≥ {low}, < {high})" in card
    assert "## Licence" in card and (REPO / "LICENSE").read_text().lstrip().startswith(
        "Apache License"
    )
