"""A trained policy is a controller: ``policy(obs) -> action`` as a plain-Python callback.

``policy_controller(policy, **env_kwargs)`` returns ``control(t, state, ref)`` for
``solo_sim.simulate`` (and anything else that takes a controller). It builds the environment's
observation from ``state`` and ``ref`` with the same compiled function, and keeps the
environment's timing: the action computed from tick k's observation acts at tick k + 1, and the
neutral action (no torque, or hover thrust) at tick 0. Flown on the same scenario, it therefore
reproduces the environment's episode exactly.
"""

from collections.abc import Callable
from typing import Any

import numpy as np

from .attitude import make_task
from .kernels import observe

_RENDER_KEYS = ("render_mode", "render_size")


class PolicyController:
    """``control(t, state, ref)``: torques in N m, or (``action_mode="rotors"``) rotor thrusts
    in N (``output = "rotor_thrusts"``)."""

    def __init__(self, policy: Callable[[np.ndarray], Any], **env_kwargs: Any) -> None:
        task = make_task(**{k: v for k, v in env_kwargs.items() if k not in _RENDER_KEYS})
        self.policy = policy
        self.task = task
        self.output = "rotor_thrusts" if task.rotors else "torques"
        self.obs = np.zeros(task.n_obs, np.float32)
        self.reset(0)

    def reset(self, seed: int) -> None:
        self.applied = self.task.neutral.copy()  # the action in effect this tick
        self.pending = self.task.neutral.copy()  # the action for the next tick

    def __call__(self, t: float, state: Any, ref: Any) -> tuple[float, ...]:
        task = self.task
        self.applied = self.pending
        observe(np.array(state[0:3]), np.array(state[3:6]), np.array(ref[0:3]), self.applied,
                task.weights, self.obs)  # fmt: skip
        action = np.asarray(self.policy(self.obs.copy()), dtype=np.float64).reshape(-1)
        if action.shape != (task.n_act,):
            raise ValueError(f"policy: expected an action of shape ({task.n_act},), got "
                             f"{action.shape}")  # fmt: skip
        if not np.all(np.isfinite(action)):
            raise ValueError(f"policy: the action must be finite, got {action}")
        self.pending = np.clip(action, task.low, 1.0)
        # As the environment scales it: torques a ⊙ scale (N m), or rotor thrusts a F_max (N).
        scale = task.scale[0] if task.rotors else task.scale
        return tuple((self.applied * scale).tolist())


def policy_controller(policy: Callable[[np.ndarray], Any], **env_kwargs: Any) -> PolicyController:
    """The controller that flies ``policy`` as the environment made with ``env_kwargs`` does.

    ``env_kwargs`` are the environment's keyword arguments; what matters here is the plant (its
    rotor limit and mass), ``action_mode`` and ``max_torque_n_m``; the reward's and the
    reference's options are checked and otherwise unused. Fly it on the same plant:
    ``simulate(scenario, controller=ctl, plant=...)``."""
    return PolicyController(policy, **env_kwargs)
