"""The true state into a Trace row: the one definition the closed loop (``loop_template.py``)
and the SITL bridge (``sitl/physics.py``) both record with."""

from ..frames import body_rates_to_euler_rates, mj_quat_to_paper_euler, mj_to_paper_vec
from ..jit import njit
from ..trace import I_POS, I_QUAT, I_T, I_X


@njit(cache=True, nogil=True)
def record_true_state(qpos, qvel, row, t) -> None:
    """Time, the MuJoCo pose (z-up world, FLU body), and the paper's (φ, θ, ψ), body rates
    (p, q, r, FRD) and Euler rates into ``row[I_X:I_X + 9]``."""
    row[I_T] = t
    for k in range(3):
        row[I_POS + k] = qpos[k]
    for k in range(4):
        row[I_QUAT + k] = qpos[3 + k]
    phi, theta, psi = mj_quat_to_paper_euler(qpos[3], qpos[4], qpos[5], qpos[6])
    p, q, r = mj_to_paper_vec(qvel[3], qvel[4], qvel[5])
    dphi, dtheta, dpsi = body_rates_to_euler_rates(phi, theta, p, q, r)
    x = row[I_X : I_X + 9]
    x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8] = (
        phi, theta, psi, p, q, r, dphi, dtheta, dpsi,
    )  # fmt: skip
