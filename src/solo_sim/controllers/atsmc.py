"""ATSMC: the adaptive twisting sliding mode controller of the paper (Eqs. 10-24, Table 2).

The surface, u_eq and the discretisation are shared with the other sliding-mode controllers
(``sliding.py``). The switching law, per axis:

    u_T = -μ α sign(σ)  if σ σ̇ <= 0,   -α sign(σ)  if σ σ̇ > 0      (Eq. 17)
    α̇  = ω̄ |σ| sign(|σ|^ρ - ε)  if α > α_m,   η  otherwise         (Eq. 24)

α is integrated by forward Euler and kept within [α_m, α_M] = [2.001, 2.12] N m, the bounds the
paper states; it starts at α_m (assumed: the paper gives no initial value). The torque at tick k
uses α_k. I is Table 1's inertia: the controller's model, whatever the simulated vehicle carries.
"""

import math
from dataclasses import dataclass

import numpy as np

from .. import params
from ..jit import njit
from .sliding import (
    SlidingModeController,
    Vec3,
    adapted_gain,
    bounded_gain,
    law,
    make_kernel,
    positive,
    twisting,
    twisting_ratio,
)


@dataclass(frozen=True)
class ATSMCGains:
    """Table 2, per axis (roll, pitch, yaw). α values in N m, λ in 1/s, η in N m/s."""

    lambda_: Vec3 = params.ATSMC_LAMBDA
    mu: Vec3 = params.ATSMC_MU
    rho: Vec3 = params.ATSMC_RHO
    epsilon: Vec3 = params.ATSMC_EPSILON
    omega_bar: Vec3 = params.ATSMC_OMEGA_BAR
    alpha_min: Vec3 = params.ATSMC_ALPHA_MIN
    alpha_max: Vec3 = params.ATSMC_ALPHA_MAX
    eta: Vec3 = params.ATSMC_ETA

    def problems(self) -> list[tuple[str, str]]:
        names = ("lambda_", "rho", "epsilon", "omega_bar", "eta")
        return positive(self, *names) + bounded_gain(self) + twisting_ratio(self)


@njit(cache=True)
def _switch(i, sigma, sigma_dot, prm, st):
    mu, rho, eps, wbar = law(prm, 0, i), law(prm, 1, i), law(prm, 2, i), law(prm, 3, i)
    a_min, a_max, eta = law(prm, 4, i), law(prm, 5, i), law(prm, 6, i)
    alpha = st[3 + i]
    u = twisting(sigma, sigma_dot, mu, alpha)
    measure = abs(sigma) ** rho
    st[3 + i] = adapted_gain(alpha, sigma, measure, wbar, eps, a_min, a_max, eta, prm[0])
    return u, alpha


class ATSMC(SlidingModeController):
    """The paper's adaptive twisting sliding mode controller."""

    name = "atsmc"
    Gains = ATSMCGains
    kernel = make_kernel(_switch)
    law_params = ("mu", "rho", "epsilon", "omega_bar", "alpha_min", "alpha_max", "eta")
    initial_gain = "alpha_min"


def alpha_without_cap(sigma: np.ndarray, dt_s: float, gains: ATSMCGains) -> np.ndarray:
    """Eq. 24 integrated along a logged σ history, kept above α_m but without the cap α_M.

    A diagnostic for the report: the gain the adaptation law itself would reach on the same σ
    trajectory, which shows how much of "α stays in [2.001, 2.12]" is the cap's doing. (Without
    the floor too, α undershoots α_m on the first negative step and then creeps back at η, which
    says nothing about the cap.) ``sigma`` is (n, 3); the result is (n, 3), α at each tick.
    """
    alpha = np.empty_like(sigma)
    g = gains
    for i in range(3):
        a = g.alpha_min[i]
        for k, s in enumerate(sigma[:, i].tolist()):
            alpha[k, i] = a
            a = adapted_gain.python(a, s, abs(s) ** g.rho[i], g.omega_bar[i], g.epsilon[i],
                                    g.alpha_min[i], math.inf, g.eta[i], dt_s)  # fmt: skip
    return alpha
