"""A compiled controller from a template: the same PD as ``pd_controller.py``, at numba speed.

Copy this file to start your own. A compiled controller is a ``Controller`` subclass with

* ``name``: how tables and logs call it;
* ``Gains``: a frozen dataclass of its parameters (``[controller.gains]`` keys are its field
  names; 3-tuples are per axis roll, pitch, yaw), with ``problems()`` naming bad values;
* ``kernel(x, ref, prm, st, out)``: a numba function called once per control tick, with
  ``x`` = (φ, θ, ψ, p, q, r, φ̇, θ̇, ψ̇) (rad, rad/s; FRD), ``ref`` = (φd, θd, ψd, their rates,
  their accelerations), ``prm`` = ``parameter_vector()`` (``prm[0]`` is the control period in
  s), ``st`` = its memory (``initial_state()``), and ``out`` to write: ``out[0:3]`` the body
  torques in N m (FRD); ``out[3:9]`` σ and α for sliding-mode controllers (leave NaN
  otherwise); ``out[9]`` the total thrust in N only if it allocates itself (leave NaN).

Run it with ``solo-sim run nominal --controller examples/compiled_pd.py:CompiledPD``.
"""

from dataclasses import dataclass

import numpy as np
from numba import njit

from solo_sim.controllers.base import Controller, as_vector
from solo_sim.frames import wrap_angle

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class PDGains:
    kp: Vec3 = (36.0, 36.0, 16.0)  # 1/s²
    kd: Vec3 = (12.0, 12.0, 8.0)  # 1/s

    def problems(self) -> list[tuple[str, str]]:
        return [(k, "must be >= 0") for k in ("kp", "kd") if min(getattr(self, k)) < 0.0]


@njit(cache=True)
def pd_kernel(x, ref, prm, st, out):
    # prm: dt, kp (3), kd (3), inertia (3)
    for i in range(3):
        e = ref[i] - x[i]
        if i == 2:
            e = wrap_angle(e)
        de = ref[3 + i] - x[6 + i]
        out[i] = prm[7 + i] * (prm[1 + i] * e + prm[4 + i] * de + ref[6 + i])


class CompiledPD(Controller):
    """PD attitude control with Table 1's inertia, compiled."""

    name = "compiled_pd"
    Gains = PDGains
    kernel = pd_kernel

    def parameter_vector(self):
        g = self.gains
        return as_vector(self.control_period_s, g.kp, g.kd, self.inertia_kg_m2)

    def initial_state(self):
        return np.zeros(0)  # no memory
