"""ATSM: the accelerated twisting sliding mode of Dvir & Levant (2015), one-stage form.

The twisting law of Eq. 17 with the gain the paper quotes (Section III):

    u_T = -μ α sign(σ) if σ σ̇ <= 0,  -α sign(σ) otherwise,   α = max{α*, γ |σ|^ρ}

Defaults: Table 2's λ, μ and ρ; α* equal to ATSMC's lower bound α_m = 2.001 N m (the same
switching gain for every sliding-mode comparator); γ = 1 N m (rad/s)^-ρ, which the paper does not
give, from the comparison's tuning rule (``tuning.py``: nominal scenario, grid 0.1, 1, 10, 100,
smallest IAE; γ = 10 and 100 diverge). Unlike ATSMC, the gain is not capped.
"""

from dataclasses import dataclass

from .. import params
from ..jit import njit
from .sliding import (
    SlidingModeController,
    Vec3,
    law,
    make_kernel,
    positive,
    twisting,
    twisting_ratio,
)


@dataclass(frozen=True)
class ATSMGains:
    lambda_: Vec3 = params.ATSMC_LAMBDA  # 1/s
    mu: Vec3 = params.ATSMC_MU
    alpha_star: Vec3 = params.ATSMC_ALPHA_MIN  # N m
    gamma: Vec3 = (1.0, 1.0, 1.0)  # N m (rad/s)^-ρ, from paper/tuning.py
    rho: Vec3 = params.ATSMC_RHO

    def problems(self) -> list[tuple[str, str]]:
        return positive(self, "lambda_", "alpha_star", "gamma", "rho") + twisting_ratio(self)


@njit(cache=True)
def _switch(i, sigma, sigma_dot, prm, st):
    mu, a_star, gamma, rho = law(prm, 0, i), law(prm, 1, i), law(prm, 2, i), law(prm, 3, i)
    alpha = max(a_star, gamma * abs(sigma) ** rho)
    return twisting(sigma, sigma_dot, mu, alpha), alpha


class ATSM(SlidingModeController):
    """Accelerated twisting sliding mode control."""

    name = "atsm"
    Gains = ATSMGains
    kernel = make_kernel(_switch)
    law_params = ("mu", "alpha_star", "gamma", "rho")
    initial_gain = "alpha_star"
