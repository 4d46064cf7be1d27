"""Eq. 6: rotor thrusts ↔ body torques and total thrust, and rotor saturation.

    [τφ, τθ, τψ, F]ᵀ = M [F1, F2, F3, F4]ᵀ,   M = [[0, l, 0, -l], [-l, 0, l, 0],
                                                   [-c, c, -c, c], [1, 1, 1, 1]]

Torques are about the paper's FRD body axes (N m), thrusts in N. ``l`` and ``c`` are read from the
compiled model (rotor site positions and actuator gears), so the mixer always matches the vehicle.
"""

import numpy as np

from .jit import njit


def mixer_matrix(l_m: float, c_m: float) -> np.ndarray:
    """The 4x4 matrix M of Eq. 6."""
    return np.array(
        [[0.0, l_m, 0.0, -l_m], [-l_m, 0.0, l_m, 0.0], [-c_m, c_m, -c_m, c_m], [1.0, 1.0, 1.0, 1.0]]
    )


@njit(cache=True)
def thrusts_from_wrench(
    tau_phi: float, tau_theta: float, tau_psi: float, thrust: float, l_m: float, c_m: float
) -> tuple[float, float, float, float]:
    """The inverse of Eq. 6: the rotor thrusts (N) that deliver (τ, F) exactly, unclamped."""
    base = 0.25 * thrust
    roll = tau_phi / (2.0 * l_m)
    pitch = tau_theta / (2.0 * l_m)
    yaw = tau_psi / (4.0 * c_m)
    return base - pitch - yaw, base + roll + yaw, base + pitch - yaw, base - roll + yaw


@njit(cache=True)
def wrench_from_thrusts(
    f1: float, f2: float, f3: float, f4: float, l_m: float, c_m: float
) -> tuple[float, float, float, float]:
    """Eq. 6 forward: (τφ, τθ, τψ, F) from the rotor thrusts."""
    return l_m * (f2 - f4), l_m * (f3 - f1), c_m * (-f1 + f2 - f3 + f4), f1 + f2 + f3 + f4


@njit(cache=True)
def clamp(f: float, lo: float, hi: float) -> float:
    return min(hi, max(lo, f))
