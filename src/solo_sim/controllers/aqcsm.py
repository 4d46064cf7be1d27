"""AQCSM: adaptive quasi-continuous second-order sliding mode (the paper's reference [Hoang 2017]).

Hoang 2017's text is not available here, so this is the form built from its two named parts:
Levant's quasi-continuous second-order law and Plestan et al. (2010)'s gain adaptation:

    u_D = -α (σ̇ + β |σ|^½ sign σ) / (|σ̇| + β |σ|^½)        (u_D = 0 when σ = σ̇ = 0)
    α̇  = ω̄ |σ| sign(|σ| - ε)  if α > α_m,   η  otherwise      (Plestan 2010)

with α kept within [α_m, α_M]. Defaults: Table 2's λ, ω̄, ε, η, α_m and α_M (ε is Plestan's
threshold on |σ| here); β = 100 (rad/s)^½, which the paper does not give, from the comparison's
tuning rule (``tuning.py``: nominal scenario, grid 0.1, 1, 10, 100, smallest IAE). The IAE falls
monotonically over that grid: σ here has relative degree one, the backward-difference σ̇ carries
the switching, and the law tracks best when β|σ|^½ outweighs it, i.e. as it tends to a relay.
σ̇ is the same backward difference as for every sliding-mode controller here.
"""

import math
from dataclasses import dataclass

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
    sign,
)


@dataclass(frozen=True)
class AQCSMGains:
    lambda_: Vec3 = params.ATSMC_LAMBDA  # 1/s
    beta: Vec3 = (100.0, 100.0, 100.0)  # (rad/s)^½, from paper/tuning.py
    omega_bar: Vec3 = params.ATSMC_OMEGA_BAR
    epsilon: Vec3 = params.ATSMC_EPSILON  # rad/s, threshold on |σ|
    alpha_min: Vec3 = params.ATSMC_ALPHA_MIN  # N m
    alpha_max: Vec3 = params.ATSMC_ALPHA_MAX  # N m
    eta: Vec3 = params.ATSMC_ETA  # N m/s

    def problems(self) -> list[tuple[str, str]]:
        return positive(self, "lambda_", "beta", "omega_bar", "epsilon", "eta") + bounded_gain(self)


@njit(cache=True)
def _switch(i, sigma, sigma_dot, prm, st):
    beta, wbar, eps = law(prm, 0, i), law(prm, 1, i), law(prm, 2, i)
    a_min, a_max, eta = law(prm, 3, i), law(prm, 4, i), law(prm, 5, i)
    alpha = st[3 + i]
    root = beta * math.sqrt(abs(sigma))
    den = abs(sigma_dot) + root
    u = -alpha * (sigma_dot + root * sign(sigma)) / den if den > 0.0 else 0.0
    st[3 + i] = adapted_gain(alpha, sigma, abs(sigma), wbar, eps, a_min, a_max, eta, prm[0])
    return u, alpha


class AQCSM(SlidingModeController):
    """Adaptive quasi-continuous second-order sliding mode control."""

    name = "aqcsm"
    Gains = AQCSMGains
    kernel = make_kernel(_switch)
    law_params = ("beta", "omega_bar", "epsilon", "alpha_min", "alpha_max", "eta")
    initial_gain = "alpha_min"
