"""SMC: conventional first-order sliding mode control on the paper's surface.

    u = u_eq - K sign(σ)            (Φ = 0, the default)
    u = u_eq - K sat(σ / Φ)         (boundary layer of width Φ > 0, rad/s)

Defaults, by the comparison's controller-independent rule (README, "The comparison study"): the
same surface slope λ as ATSMC (Table 2) and a switching gain equal to ATSMC's lower bound,
K = α_m = 2.001 N m, which exceeds the disturbance bound Ξ_M = 0.5 N m of Table 2. No boundary
layer, so it is the textbook discontinuous law; set ``boundary_layer`` to smooth it.
"""

from dataclasses import dataclass

from .. import params
from ..jit import njit
from .sliding import SlidingModeController, Vec3, law, make_kernel, positive, sign


@dataclass(frozen=True)
class SMCGains:
    lambda_: Vec3 = params.ATSMC_LAMBDA  # 1/s
    k: Vec3 = params.ATSMC_ALPHA_MIN  # N m
    boundary_layer: Vec3 = (0.0, 0.0, 0.0)  # rad/s; 0 = sign()

    def problems(self) -> list[tuple[str, str]]:
        out = positive(self, "lambda_", "k")
        if min(self.boundary_layer) < 0.0:
            out.append(("boundary_layer", f"must be >= 0, got {self.boundary_layer}"))
        return out


@njit(cache=True)
def _switch(i, sigma, sigma_dot, prm, st):
    k, phi = law(prm, 0, i), law(prm, 1, i)
    s = min(1.0, max(-1.0, sigma / phi)) if phi > 0.0 else sign(sigma)
    return -k * s, k


class SMC(SlidingModeController):
    """Conventional sliding mode control."""

    name = "smc"
    Gains = SMCGains
    kernel = make_kernel(_switch)
    law_params = ("k", "boundary_layer")
    initial_gain = "k"
