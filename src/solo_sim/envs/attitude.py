"""``SoloAttitudeEnv``: one vehicle, one control tick of the compiled loop per step."""

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..errors import ActionError, InputError, shown
from ..sim import STATUS_OK
from ..trace import Trace
from .episode import Episode
from .kernels import RATE_LIMIT_RAD_S, apply_action, crash_reward, observe_row
from .task import Task, TaskConfig

_STATUS_TEXT = {1: "a state became NaN or infinite", 2: "|roll| or |pitch| > 90 deg"}
_NUMERIC = "iuf"  # numpy's dtype kinds an action may be made of: integers and floats


def observation_space(task: Task) -> spaces.Box:
    """Error (rad, ±π), body rates (rad/s, clipped to ±100), reference (rad, ±π), action."""
    pi, r = np.pi, RATE_LIMIT_RAD_S
    low = [-pi] * 3 + [-r] * 3 + [-pi] * 3 + [task.low] * task.n_act
    high = [pi] * 3 + [r] * 3 + [pi] * 3 + [1.0] * task.n_act
    return spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)


def action_space(task: Task) -> spaces.Box:
    return spaces.Box(task.low, 1.0, (task.n_act,), dtype=np.float32)


def as_action(value: Any, space: spaces.Box, where: str) -> np.ndarray:
    """``value`` as a float64 array of ``space``'s shape; anything else (a string, an object, a
    complex number, ragged lists, the wrong shape) is one ``ActionError`` line naming ``where``,
    the space and what came. Finiteness is left to the caller's own pass over the values."""
    try:
        a = np.asarray(value)
    except ValueError:  # ragged lists
        a = None
    if a is None or a.dtype.kind not in _NUMERIC:
        got = shown(value)
    elif a.shape != space.shape:
        got = f"shape {a.shape}: {shown(a.tolist())}"
    else:
        return a.astype(np.float64, copy=False)
    raise ActionError(f"{where}: expected numbers of shape {space.shape} in {space}, got {got}")


def status_text(code: int, reason: str | None) -> str:
    return reason or _STATUS_TEXT.get(code, "MuJoCo reported a problem")


def make_task(**kwargs: Any) -> Task:
    """A ``Task`` from the environment's keyword arguments (``TaskConfig``'s fields)."""
    try:
        return Task(TaskConfig(**kwargs))
    except TypeError as exc:  # an unknown keyword
        raise InputError(f"SoloAttitude: {exc}") from None


class SoloAttitudeEnv(gym.Env):
    """``solo_sim/SoloAttitude-v0``: attitude tracking of random step references.

    Keyword arguments: those of ``TaskConfig`` (``plant`` or ``vehicle``, ``action_mode``,
    ``episode_s``, ``max_torque_n_m``, ``reference``, ``scenario``, the reward's weights) and
    ``render_mode`` (None or ``"rgb_array"``), ``render_size`` (width, height) in pixels.

    * **Step**: one control period (1 ms at the default 1 kHz): the action's wrench is written
      into the compiled action controller, then one ``Prepared.loop(j, j + 1)`` tick runs
      (sense, estimate, controller, allocate, physics).
    * **Action**, ``action_mode="torque"``: Box(-1, 1, (3,)), body torques τ = a ⊙
      ``max_torque_n_m`` (N m, FRD; default l F_max, l F_max, 2 c F_max = 2.04, 2.04, 0.326);
      the loop adds its thrust u_z = m g / (cos φ cos θ). ``"rotors"``: Box(0, 1, (4,)), rotor
      thrusts F_i = a_i F_max (N, the model's rotor order; F_max the plant's rotor limit), which
      the plant's mixer delivers as the torques and total thrust they make. Actions outside the
      box are clipped; an action that is not numbers of that shape, or not finite, is an
      ``ActionError`` (an ``InputError`` and a ``ValueError``) naming the space.
    * **Observation**, float32 (12 values, 13 for rotors): e = wrap(ref - att) (3, rad, in
      [-π, π)); p, q, r (3, rad/s, FRD, clipped to ±100); the reference φd, θd, ψd (3, rad); the
      action in effect during the tick the observation was sensed at (3 or 4, normalised). The
      attitude and rates are what the controller sees: the truth on the ``paper`` plant, the
      IMU's rates and the estimator's angles (``est_*`` columns) on ``solo``.
    * **Timing**: the observation returned by ``step(a)`` was sensed at the start of the tick
      in which ``a`` acts; ``a`` shows in the next observation (one control period from sensing
      to actuation, as a flight computer computing during a tick has).
    * **Reward**: -(Σ wᵢ eᵢ²) - k_Δ |a - a_prev|², w = ``error_weights`` (1, 1, 0.5),
      k_Δ = ``action_rate_penalty`` (0.01), minus ``crash_penalty`` (100) on termination.
    * **End**: terminated when roll or pitch leaves ±90 deg (or a state goes non-finite, or
      MuJoCo warns); truncated after ``episode_s`` x the control rate steps.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 1000}

    def __init__(
        self,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (320, 240),
        **task_options: Any,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise InputError(f"SoloAttitude: render_mode: None or 'rgb_array', got {render_mode!r}")
        self.task = make_task(**task_options)
        self.render_mode = render_mode
        self.render_size = (int(render_size[0]), int(render_size[1]))
        self.metadata = {**self.metadata, "render_fps": self.task.control_rate_hz}
        self.observation_space = observation_space(self.task)
        self.action_space = action_space(self.task)
        self._episode = Episode(self.task)
        self._obs = np.zeros(self.task.n_obs, np.float32)
        self._done = True
        self._renderer = None

    @property
    def scenario(self):
        """The current episode's ``Scenario`` (its reference and seed; any controller can fly
        it with ``solo_sim.simulate``)."""
        return self._episode.scenario

    def trace(self) -> Trace:
        """The current episode's rows so far, as a Trace (tick 0 .. the last step)."""
        ep = self._episode
        return Trace(ep.rows[: ep.tick + 1], self.task.control_rate_hz)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._episode.start(self.np_random, self._obs)
        self._done = False
        return self._obs.copy(), {"t_s": 0.0}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._done:
            raise RuntimeError("SoloAttitude: step() after the episode ended; call reset()")
        task, ep = self.task, self._episode
        a = as_action(action, self.action_space, "SoloAttitude: action")
        rate = apply_action(a, task.rotors, task.scale, task.geom, ep.applied, ep.st)
        if rate != rate:
            raise ActionError(f"SoloAttitude: action: must be finite, in {self.action_space}; "
                              f"got {shown(action)}")  # fmt: skip
        code = ep.advance_prepared()
        row = ep.rows[ep.tick]
        cost = observe_row(row, ep.applied, task.weights, self._obs)
        reward = -(cost + task.cfg.action_rate_penalty * rate)
        info: dict[str, Any] = {"t_s": float(row[0])}
        terminated = code != STATUS_OK
        if terminated:
            space = self.observation_space
            reward = crash_reward(self._obs, reward, task.cfg.crash_penalty, space.low,
                                  space.high)  # fmt: skip
            info["reason"] = status_text(code, ep.reason)
        truncated = not terminated and ep.tick >= task.n_steps
        self._done = terminated or truncated
        return self._obs.copy(), float(reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The current pose (the last row's) as an (H, W, 3) uint8 frame, in ``rgb_array`` mode."""
        if self.render_mode != "rgb_array":
            return None
        ep = self._episode
        if ep.run is None:
            raise RuntimeError("SoloAttitude: render() before reset()")
        if self._renderer is None:
            from .rendering import FrameRenderer

            self._renderer = FrameRenderer(self.task.vehicle.model, *self.render_size)
        return self._renderer.frame(ep.rows[ep.tick])

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
