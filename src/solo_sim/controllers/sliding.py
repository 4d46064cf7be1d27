"""What the sliding-mode controllers share: the surface, the equivalent control, σ̇.

Per axis i, with e = Θ - Θd (yaw wrapped to (-π, π]) and Table 1's inertia I:

    σ    = ė + λ e                                   (Eq. 10)
    u    = u_eq + u_D                                (Eq. 11)
    u_eq = I (Θ̈d - λ ė) - f(X),  f(X) from the body rates p, q, r (Eqs. 8, 16)

u_D is each controller's switching law. Discretisation (not in the paper, chosen here and the same
for every sliding-mode controller): the kernel runs once per control period T and its output is
held until the next tick; σ̇ is the backward difference (σ_k - σ_{k-1}) / T, zero on the first tick;
adaptive gains are integrated by forward Euler and used at the tick they were reached.

Kernel layout: ``params = [T, Ixx, Iyy, Izz, λ (3), then each law parameter, 3 values each]`` and
``state = [σ_{k-1} (3), gain (3), started flag]``. A switching law is a numba function
``switch(i, sigma, sigma_dot, params, state) -> (u_D, gain_used)`` that may update ``state[3 + i]``.
"""

from typing import ClassVar

import numpy as np

from ..frames import wrap_angle
from ..jit import njit
from .base import Controller, as_vector

Vec3 = tuple[float, float, float]
LAW_OFFSET = 7  # params index of the first law parameter


@njit(cache=True)
def sign(v: float) -> float:
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


@njit(cache=True)
def twisting(sigma: float, sigma_dot: float, mu: float, alpha: float) -> float:
    """Eq. 17: -μα sign(σ) while σ is being driven back (σσ̇ <= 0), -α sign(σ) otherwise."""
    s = sign(sigma)
    return -mu * alpha * s if sigma * sigma_dot <= 0.0 else -alpha * s


@njit(cache=True)
def adapted_gain(alpha, sigma, measure, wbar, eps, a_min, a_max, eta, dt) -> float:
    """One forward-Euler step of the Plestan-style adaptation both adaptive laws use:
    α̇ = ω̄ |σ| sign(measure - ε) above α_m (measure: |σ|^ρ in Eq. 24, |σ| in Plestan 2010),
    η at or below it; the result kept within [α_m, α_M]."""
    rate = wbar * abs(sigma) * sign(measure - eps) if alpha > a_min else eta
    return min(a_max, max(a_min, alpha + dt * rate))


@njit(cache=True)
def law(prm, j: int, i: int) -> float:
    """Law parameter number ``j`` (in the controller's ``law_params`` order) for axis ``i``."""
    return prm[LAW_OFFSET + 3 * j + i]


def make_kernel(switch):
    """The controller kernel (interface in base.py) around the switching law ``switch``."""

    def kernel(x, ref, prm, st, out):
        dt = prm[0]
        ixx, iyy, izz = prm[1], prm[2], prm[3]
        p, q, r = x[3], x[4], x[5]
        f = ((iyy - izz) * q * r, (izz - ixx) * p * r, (ixx - iyy) * p * q)  # Eq. 8
        first = st[6] == 0.0
        for i in range(3):
            lam = prm[4 + i]
            e = x[i] - ref[i]
            if i == 2:
                e = wrap_angle(e)
            edot = x[6 + i] - ref[3 + i]
            sigma = edot + lam * e
            sigma_dot = 0.0 if first else (sigma - st[i]) / dt
            u_d, gain = switch(i, sigma, sigma_dot, prm, st)
            out[i] = prm[1 + i] * (ref[6 + i] - lam * edot) - f[i] + u_d
            out[3 + i] = sigma
            out[6 + i] = gain
            st[i] = sigma
        st[6] = 1.0

    # A name of its own per law: numba names compiled code after the function's qualified name
    # (and a per-process counter), so four kernels all called make_kernel.<locals>.kernel would
    # share symbols, and a loop loaded from the disk cache could link to another law's kernel.
    kernel.__qualname__ = f"kernel_{switch.__module__.rsplit('.', 1)[-1]}"
    return njit(kernel)


class SlidingModeController(Controller):
    """A controller made of the shared surface and one switching law.

    Subclasses set ``law_params`` (Gains field names, in the order the law indexes them) and
    ``initial_gain`` (the Gains field whose values start the gain state, or a constant field).
    Their Gains have a ``lambda_`` field (the surface slope, 1/s).
    """

    law_params: ClassVar[tuple[str, ...]]
    initial_gain: ClassVar[str]

    def parameter_vector(self) -> np.ndarray:
        g = self.gains
        return as_vector(
            self.control_period_s,
            self.inertia_kg_m2,
            g.lambda_,
            *(getattr(g, name) for name in self.law_params),
        )

    def initial_state(self) -> np.ndarray:
        st = np.zeros(7)
        st[3:6] = getattr(self.gains, self.initial_gain)
        return st


def positive(gains, *names: str) -> list[tuple[str, str]]:
    """(name, message) for each named per-axis gain that is not > 0 on every axis."""
    return [
        (n, f"must be > 0 on every axis, got {getattr(gains, n)}")
        for n in names
        if min(getattr(gains, n)) <= 0.0
    ]


def twisting_ratio(gains) -> list[tuple[str, str]]:
    """(name, message) unless 0 < mu < 1 on every axis (Eq. 17)."""
    if all(0.0 < m < 1.0 for m in gains.mu):
        return []
    return [("mu", f"must be in (0, 1) on every axis (Eq. 17), got {gains.mu}")]


def bounded_gain(gains) -> list[tuple[str, str]]:
    """(name, message) unless 0 < alpha_min < alpha_max on every axis."""
    lo, hi = gains.alpha_min, gains.alpha_max
    if min(lo) <= 0.0:
        return [("alpha_min", f"must be > 0 on every axis, got {lo}")]
    if all(a < b for a, b in zip(lo, hi, strict=True)):
        return []
    return [("alpha_max", f"must exceed alpha_min on every axis, got {hi}")]
