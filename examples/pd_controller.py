"""A plain-Python PD attitude controller: the smallest thing solo-sim can fly.

Run it from the command line::

    solo-sim run nominal --controller examples/pd_controller.py:PD
    solo-sim compare --controllers atsmc,examples/pd_controller.py:PD --duration 3

or from Python (``examples/run_from_python.py``). ``state`` and ``ref`` are in the paper's frames
(radians, FRD body rates); the return is the three body torques in N m.
"""

import math


class PD:
    """τ = I (k_p e + k_d ė + θ̈_ref) per axis, with Table 1's inertia (kg m²).

    The keyword arguments are the gains: ``[controller.gains] kp = [...]`` in a scenario.
    """

    def __init__(
        self,
        kp: list = [36.0, 36.0, 16.0],  # noqa: B006  1/s², a 6 and 4 rad/s natural frequency
        kd: list = [12.0, 12.0, 8.0],  # noqa: B006  1/s, critical damping
        inertia: list = [8.85e-3, 15.5e-3, 23.09e-3],  # noqa: B006  kg m², Table 1
    ):
        self.kp, self.kd, self.inertia = kp, kd, inertia

    def __call__(self, t, state, ref):
        e = (ref.roll - state.roll, ref.pitch - state.pitch,
             math.remainder(ref.yaw - state.yaw, 2.0 * math.pi))  # fmt: skip
        de = (ref.roll_rate - state.roll_rate, ref.pitch_rate - state.pitch_rate,
              ref.yaw_rate - state.yaw_rate)  # fmt: skip
        acc = (ref.roll_acc, ref.pitch_acc, ref.yaw_acc)
        return tuple(self.inertia[i] * (self.kp[i] * e[i] + self.kd[i] * de[i] + acc[i])
                     for i in range(3))  # fmt: skip
