"""The action controller: a compiled controller whose output is whatever the environment wrote.

The environment writes the wrench of its action into the controller's state vector ``st`` before
each control tick; the kernel copies it to the loop's output, so an environment step is one tick
of the very same compiled loop that flies every other controller (sense, estimate, this kernel,
allocate, physics). ``st`` layout: ``st[0:3]`` body torques (N m, FRD), ``st[3]`` total thrust
(N), NaN for the loop's own u_z = m g / (cos φ cos θ) (torque actions).
"""

import dataclasses
import math

import numpy as np

from ..controllers import register
from ..controllers.base import Controller, as_vector
from ..jit import njit

# Importable by this name in any process (``package.module:Name``); registered in memory too.
CONTROLLER_NAME = "solo_sim.envs.injected:ActionController"
ST_SIZE = 4  # torques (3), total thrust


@njit(cache=True)
def action_kernel(x, ref, prm, st, out):
    out[0] = st[0]
    out[1] = st[1]
    out[2] = st[2]
    if math.isfinite(st[3]):  # rotor actions: their own total thrust
        out[9] = st[3]


@dataclasses.dataclass(frozen=True)
class NoGains:
    """The action controller has no gains."""

    def problems(self) -> list[tuple[str, str]]:
        return []


class ActionController(Controller):
    """Delivers the wrench in its state vector (written by ``solo_sim.envs``) each tick."""

    name = CONTROLLER_NAME
    Gains = NoGains
    kernel = action_kernel

    def parameter_vector(self) -> np.ndarray:
        return as_vector(self.control_period_s)

    def initial_state(self) -> np.ndarray:
        st = np.zeros(ST_SIZE)
        st[3] = np.nan
        return st


register(ActionController, CONTROLLER_NAME)
