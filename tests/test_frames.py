"""Frame conversions: round trips (property-based) and the rotation matrix of Eq. 2."""

import math

import mujoco
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from solo_sim import frames

angle = st.floats(-math.pi + 1e-6, math.pi - 1e-6)
pitch = st.floats(-math.pi / 2 + 1e-3, math.pi / 2 - 1e-3)
rate = st.floats(-20.0, 20.0)


def eq2(phi, theta, psi):
    """The paper's Eq. 2 written out, body to earth."""
    s, c = math.sin, math.cos
    return np.array([
        [c(psi) * c(theta), c(psi) * s(theta) * s(phi) - s(psi) * c(phi),
         c(psi) * s(theta) * c(phi) + s(psi) * s(phi)],
        [s(psi) * c(theta), s(psi) * s(theta) * s(phi) + c(psi) * c(phi),
         s(psi) * s(theta) * c(phi) - c(psi) * s(phi)],
        [-s(theta), c(theta) * s(phi), c(theta) * c(phi)],
    ])  # fmt: skip


@given(angle, pitch, angle)
def test_euler_quaternion_round_trip(phi, theta, psi):
    q = frames.euler_to_quat(phi, theta, psi)
    assert abs(np.linalg.norm(q) - 1.0) < 1e-12
    np.testing.assert_allclose(frames.quat_to_euler(*q), (phi, theta, psi), atol=1e-9)


@given(angle, pitch, angle)
def test_mujoco_quaternion_is_eq2_turned_by_pi_about_x(phi, theta, psi):
    q_mj = np.array(frames.paper_euler_to_mj_quat(phi, theta, psi))
    r_mj = np.zeros(9)
    mujoco.mju_quat2Mat(r_mj, q_mj)
    t = np.diag([1.0, -1.0, -1.0])
    np.testing.assert_allclose(t @ r_mj.reshape(3, 3) @ t, eq2(phi, theta, psi), atol=1e-12)
    np.testing.assert_allclose(frames.mj_quat_to_paper_euler(*q_mj), (phi, theta, psi), atol=1e-9)


@given(angle, pitch, rate, rate, rate)
def test_eq1_and_its_inverse_round_trip(phi, theta, p, q, r):
    rates = frames.body_rates_to_euler_rates(phi, theta, p, q, r)
    np.testing.assert_allclose(
        frames.euler_rates_to_body_rates(phi, theta, *rates),
        (p, q, r),
        atol=1e-9 * (1 + abs(p) + abs(q) + abs(r)) / math.cos(theta) ** 2,
    )


def test_eq1_is_the_paper_matrix():
    phi, theta = 0.3, -0.4
    m = np.array([[1, 0, -math.sin(theta)],
                  [0, math.cos(phi), math.cos(theta) * math.sin(phi)],
                  [0, -math.sin(phi), math.cos(theta) * math.cos(phi)]])  # fmt: skip
    d = np.array([0.1, -0.2, 0.3])
    np.testing.assert_allclose(frames.euler_rates_to_body_rates(phi, theta, *d), m @ d)


def test_inverse_is_exact_not_small_angle():
    # At 30 deg roll and pitch, ω ≈ Θ̇ would be off by tens of per cent.
    phi = theta = math.radians(30.0)
    dphi, dtheta, dpsi = frames.body_rates_to_euler_rates(phi, theta, 0.0, 1.0, 0.0)
    assert dtheta == math.cos(phi)
    assert dphi == math.sin(phi) * math.tan(theta)
    assert dpsi == math.sin(phi) / math.cos(theta)


def test_vector_conversion_flips_y_and_z():
    assert frames.mj_to_paper_vec(1.0, 2.0, 3.0) == (1.0, -2.0, -3.0)


@given(st.floats(-50.0, 50.0))
def test_wrap_angle_lands_in_half_open_interval(a):
    w = frames.wrap_angle(a)
    assert -math.pi < w <= math.pi
    assert abs(math.remainder(w - a, 2 * math.pi)) < 1e-9


def test_wrap_angle_edges():
    assert frames.wrap_angle(math.pi) == math.pi
    assert frames.wrap_angle(-math.pi) == math.pi
    assert abs(frames.wrap_angle(math.radians(350.0)) - math.radians(-10.0)) < 1e-12


@given(angle, pitch, angle, st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5))
def test_world_to_body_by_quaternion_is_the_transpose_of_eq2(phi, theta, psi, n, e, d):
    # MuJoCo's own rotation of the pose, against Eq. 2 on the paper's Euler angles.
    q = np.array(frames.paper_euler_to_mj_quat(phi, theta, psi))
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, q)
    v_mj = np.array(frames.mj_to_paper_vec(n, e, d))  # NED -> MuJoCo world (T is self-inverse)
    flu = mat.reshape(3, 3).T @ v_mj
    want = frames.mj_to_paper_vec(*flu)
    got = frames.mj_world_to_paper_body(*q, *v_mj)
    np.testing.assert_allclose(got, want, atol=1e-9)
    np.testing.assert_allclose(frames.ned_to_body(phi, theta, psi, n, e, d), want, atol=1e-9)
    np.testing.assert_allclose(frames.paper_body_to_mj_world(*q, *got), v_mj, atol=1e-9)
