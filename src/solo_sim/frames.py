"""Frames: the paper's z-down frames and MuJoCo's z-up world, converted in one place.

The paper (Section II) uses a z-down inertial frame (NED: x north, y east, z down) and a z-down
body frame (FRD: x forward along arm 3, y right along arm 4, z down). MuJoCo's world is z-up.
solo-sim's MuJoCo frames are the paper's frames turned by π about their x axis:

* world: x north, y west, z up (``world``);
* body: x forward, y left, z up (FLU, ``base_link``).

Both conversions are the same constant matrix T = diag(1, -1, -1) (a proper rotation), so

* a vector (position, velocity, body rate, torque) converts as (x, y, z) -> (x, -y, -z);
* a rotation matrix converts as R_paper = T R_mujoco T;
* a unit quaternion (w, x, y, z) converts as (w, x, -y, -z).

Euler angles are the paper's ZYX angles (Eq. 2: R = Rz(ψ) Ry(θ) Rx(φ), body to earth), in
radians. Eq. 1 maps Euler rates to body rates; its exact inverse is used, never ω ≈ Θ̇.
The functions are scalar and compiled with numba because they run every control tick.
"""

import math

from .jit import njit


@njit(cache=True)
def mj_to_paper_vec(x: float, y: float, z: float) -> tuple[float, float, float]:
    """A MuJoCo-frame vector in the paper's frame (also the inverse: T is its own inverse)."""
    return x, -y, -z


@njit(cache=True)
def mj_to_paper_quat(w: float, x: float, y: float, z: float) -> tuple[float, float, float, float]:
    """A MuJoCo body-to-world quaternion as the paper's FRD-to-NED one (self-inverse)."""
    return w, x, -y, -z


@njit(cache=True)
def quat_to_euler(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """ZYX Euler angles (φ, θ, ψ) of a unit quaternion, same frames in and out (Eq. 2)."""
    phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    s = min(1.0, max(-1.0, s))
    theta = math.asin(s)
    psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return phi, theta, psi


@njit(cache=True)
def euler_to_quat(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """The unit quaternion of ZYX Euler angles, q = q_z(ψ) q_y(θ) q_x(φ)."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


@njit(cache=True)
def mj_quat_to_paper_euler(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """The paper's (φ, θ, ψ) from a MuJoCo body quaternion."""
    pw, px, py, pz = mj_to_paper_quat(w, x, y, z)
    return quat_to_euler(pw, px, py, pz)


@njit(cache=True)
def paper_euler_to_mj_quat(
    phi: float, theta: float, psi: float
) -> tuple[float, float, float, float]:
    """A MuJoCo body quaternion from the paper's (φ, θ, ψ)."""
    w, x, y, z = euler_to_quat(phi, theta, psi)
    return mj_to_paper_quat(w, x, y, z)


@njit(cache=True)
def euler_rates_to_body_rates(
    phi: float, theta: float, dphi: float, dtheta: float, dpsi: float
) -> tuple[float, float, float]:
    """Eq. 1: body rates (p, q, r) from Euler rates (φ̇, θ̇, ψ̇)."""
    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    p = dphi - sth * dpsi
    q = cphi * dtheta + cth * sphi * dpsi
    r = -sphi * dtheta + cth * cphi * dpsi
    return p, q, r


@njit(cache=True)
def body_rates_to_euler_rates(
    phi: float, theta: float, p: float, q: float, r: float
) -> tuple[float, float, float]:
    """The exact inverse of Eq. 1: Euler rates (φ̇, θ̇, ψ̇) from body rates (p, q, r).

    Singular at θ = ±π/2 (gimbal lock), outside the paper's envelope A.4.
    """
    sphi, cphi = math.sin(phi), math.cos(phi)
    cth = math.cos(theta)
    tth = math.tan(theta)
    dphi = p + sphi * tth * q + cphi * tth * r
    dtheta = cphi * q - sphi * r
    dpsi = (sphi * q + cphi * r) / cth
    return dphi, dtheta, dpsi


@njit(cache=True)
def wrap_angle(a: float) -> float:
    """An angle wrapped into (-π, π]."""
    w = (a + math.pi) % (2.0 * math.pi)  # in [0, 2π), Python's sign convention
    if w == 0.0:
        w = 2.0 * math.pi
    return w - math.pi


@njit(cache=True)
def ned_to_body(
    phi: float, theta: float, psi: float, n: float, e: float, d: float
) -> tuple[float, float, float]:
    """Rᵀ v: a NED vector in the FRD body frame, R = Rz(ψ) Ry(θ) Rx(φ) (Eq. 2)."""
    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    sps, cps = math.sin(psi), math.cos(psi)
    x = cth * cps * n + cth * sps * e - sth * d
    y = (sphi * sth * cps - cphi * sps) * n + (sphi * sth * sps + cphi * cps) * e + sphi * cth * d
    z = (cphi * sth * cps + sphi * sps) * n + (cphi * sth * sps - sphi * cps) * e + cphi * cth * d
    return x, y, z


@njit(cache=True)
def _quat_rotate(w, x, y, z, vx, vy, vz) -> tuple[float, float, float]:
    # v + 2 w (u × v) + 2 u × (u × v), u = (x, y, z): no trigonometry.
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
    ccx, ccy, ccz = y * cz - z * cy, z * cx - x * cz, x * cy - y * cx
    return vx + 2.0 * (w * cx + ccx), vy + 2.0 * (w * cy + ccy), vz + 2.0 * (w * cz + ccz)


@njit(cache=True)
def mj_world_to_paper_body(w, x, y, z, vx, vy, vz) -> tuple[float, float, float]:
    """A MuJoCo world vector in the paper's FRD body frame, body pose the MuJoCo quaternion
    (w, x, y, z): Rᵀ v in FLU, then FLU -> FRD. The same as ned_to_body on the Euler angles of
    the pose and the vector in NED, without their trigonometry (the per-physics-step path)."""
    bx, by, bz = _quat_rotate(w, -x, -y, -z, vx, vy, vz)
    return bx, -by, -bz


@njit(cache=True)
def paper_body_to_mj_world(w, x, y, z, fx, fy, fz) -> tuple[float, float, float]:
    """The inverse of :func:`mj_world_to_paper_body`: an FRD body vector in MuJoCo's world."""
    return _quat_rotate(w, x, y, z, fx, -fy, -fz)
