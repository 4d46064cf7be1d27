"""Compiled pieces shared by the environment, its vectorised form and the policy wrapper.

One definition of the observation, the error cost and the action-to-wrench map, so the three
build bit-identical numbers (``observe`` is what ``policy_controller`` calls on ``state``/``ref``
and what the environments call on the loop's rows).
"""

import math

import numpy as np

from ..jit import njit
from ..plant.motors import wrench_of_layout
from ..trace import I_EST, I_REF

RATE_LIMIT_RAD_S = 100.0  # body rates are clipped to ±this in the observation
N_BASE_OBS = 9  # error (3), body rates (3), reference (3); the previous action follows


@njit(cache=True)
def observe(att, rates, ref, applied, weights, out) -> float:
    """Write the observation into ``out`` (float32) and return Σ wᵢ eᵢ² (rad², float64).

    ``att``, ``rates``, ``ref``: (φ, θ, ψ) rad, (p, q, r) rad/s FRD, (φd, θd, ψd) rad; ``applied``:
    the normalised action in effect. The error e = ref - att is wrapped into [-π, π).
    """
    cost = 0.0
    for k in range(3):
        e = (ref[k] - att[k] + math.pi) % (2.0 * math.pi) - math.pi
        cost += weights[k] * e * e
        out[k] = e
        out[3 + k] = min(RATE_LIMIT_RAD_S, max(-RATE_LIMIT_RAD_S, rates[k]))
        out[6 + k] = ref[k]
    for k in range(applied.shape[0]):
        out[N_BASE_OBS + k] = applied[k]
    return cost


@njit(cache=True)
def observe_row(row, applied, weights, out) -> float:
    """``observe`` on a Trace row: the ``est_*`` columns (what the controller saw) and the
    reference columns."""
    return observe(row[I_EST : I_EST + 3], row[I_EST + 3 : I_EST + 6], row[I_REF : I_REF + 3],
                   applied, weights, out)  # fmt: skip


@njit(cache=True)
def apply_action(action, rotors, scale, geom, applied, st) -> float:
    """Clip ``action`` into the action space, store it in ``applied`` and its wrench in ``st``
    (the action controller's state: torques N m, total thrust N or NaN). Returns Σ (a - a_prev)²
    over the normalised action, or NaN (nothing written) when ``action`` is not finite.

    Torques: τ = a ⊙ ``scale`` (N m). Rotors: F_i = a_i ``scale[0]`` (N), and the torques and
    total thrust they make on the plant's frame (``geom``: arm m, yaw coefficient m, 1 for X).
    """
    n = applied.shape[0]
    for k in range(n):
        if not math.isfinite(action[k]):
            return np.nan
    lo = 0.0 if rotors else -1.0
    rate = 0.0
    for k in range(n):
        a = min(1.0, max(lo, action[k]))
        rate += (a - applied[k]) ** 2
        applied[k] = a
    if rotors:
        f_max = scale[0]
        f1, f2, f3, f4 = (
            applied[0] * f_max,
            applied[1] * f_max,
            applied[2] * f_max,
            applied[3] * f_max,
        )
        tr, tp, ty, thrust = wrench_of_layout(f1, f2, f3, f4, geom[0], geom[1], geom[2])
        st[0], st[1], st[2], st[3] = tr, tp, ty, thrust
    else:
        for k in range(3):
            st[k] = applied[k] * scale[k]
        st[3] = np.nan
    return rate


@njit(cache=True)
def crash_reward(obs, reward, crash, low, high) -> float:
    """The reward of a terminating step: ``reward`` less ``crash``. A NaN state (a NaN in
    ``obs`` or ``reward``) gets -``crash`` and ``obs`` with NaN as 0, clipped to [``low``,
    ``high``] (the observation space still holds it)."""
    reward -= crash
    bad = not math.isfinite(reward)
    for k in range(obs.size):
        bad = bad or not math.isfinite(obs[k])
    if not bad:
        return reward
    for k in range(obs.size):
        v = obs[k] if obs[k] == obs[k] else 0.0
        obs[k] = min(high[k], max(low[k], v))
    return -crash
