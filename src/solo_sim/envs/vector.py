"""``SoloAttitudeVec``: many vehicles stepped together, one compiled call per step.

Each vehicle is an ``Episode`` (its own MjData and ``Prepared`` run, reset exactly as the single
environment resets). A step hands every vehicle's loop arguments (a numba typed list) to
``step_vehicles``, which for each vehicle applies its action, calls the very same compiled loop
``Prepared.loop`` calls for one tick, and builds its observation and reward, with no Python in
between. The vehicles are split over threads, by default one per core the process may use
(``threads`` lowers it): the loop releases the GIL, and the worker threads wait for the next
step spinning, not sleeping (``crew.py``).

Autoreset is gymnasium's ``NEXT_STEP``: the step after a vehicle's episode ended resets it (its
action is ignored) and returns its first observation with reward 0.
"""

import math
from typing import Any, ClassVar

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numba import njit, typed

from ..cores import checked_threads
from ..errors import ActionError, InputError, shown
from ..sim import STATUS_OK, WARNING_FLAG, MujocoWarnings, loop_for
from .attitude import action_space, as_action, make_task, observation_space
from .crew import Crew
from .episode import Episode
from .injected import ActionController
from .kernels import apply_action, crash_reward, observe_row

_LOOP = loop_for(ActionController)  # the compiled loop Prepared.loop runs for this kernel


@njit(nogil=True)
def step_vehicles(items, actions, i0, i1, flag, resetting, ticks, n_steps, decim, rotors, scale,
                  geom, weights, k_rate, crash, low, high, applied, obs, rew, terminated,
                  truncated):  # fmt: skip
    """One tick for vehicles ``i0 .. i1 - 1`` not ``resetting``: action, loop tick, observation,
    reward, whether it terminated (a loop status other than OK, or no tick left: nothing ran)
    or was truncated; returns how many of them did (they reset next step). On termination the
    reward is ``crash_reward``'s. ``flag`` is this thread's MuJoCo warning flag. Actions must
    be finite (the caller checks)."""
    ended = 0
    for i in range(i0, i1):
        terminated[i] = False
        truncated[i] = False
        if resetting[i]:
            continue
        mp, dp, qpos, qvel, qacc, ctrl, qfrc, refs, dist, cp, cs, vp, pp, ps, noise, wind, rows, \
            t = items[i]  # fmt: skip
        j = ticks[i] + 1
        if j >= rows.shape[0]:  # past the episode's last tick (the caller resets it first)
            terminated[i] = True
            ended += 1
            continue
        rate = apply_action(actions[i], rotors, scale, geom, applied[i], cs)
        flag[0] = 0.0  # a MuJoCo warning stops only the vehicle it came from
        _, code = _LOOP(mp, dp, qpos, qvel, qacc, ctrl, qfrc, refs, dist, cp, cs, vp, pp, ps,
                        noise, wind, rows, t, j, j + 1, decim, flag)  # fmt: skip
        ticks[i] = j
        r = -(observe_row(rows[j], applied[i], weights, obs[i]) + k_rate * rate)
        if code != STATUS_OK:
            terminated[i] = True
            r = crash_reward(obs[i], r, crash, low, high)
        elif j >= n_steps:
            truncated[i] = True
        if terminated[i] or truncated[i]:
            ended += 1
        rew[i] = r
    return ended


@njit(nogil=True)
def _all_finite(a):
    for v in a.flat:
        if not math.isfinite(v):
            return False
    return True


def _items_of(ep: Episode) -> tuple:
    run = ep.run
    return (run.vehicle.model._address, ep.data._address, *run.args, run.rows, run.t)


class SoloAttitudeVec(VectorEnv):
    """``num_envs`` vehicles of ``SoloAttitude-v0`` (same keyword arguments, plus ``threads``:
    how many threads step them, None for one per core the process may use, at most
    ``num_envs``).

    Observations (num_envs, 12 or 13) float32, actions (num_envs, 3 or 4); rewards,
    terminations and truncations (num_envs,). ``reset(seed=s)`` seeds vehicle i with s + i, so
    vehicle i flies exactly what ``SoloAttitudeEnv`` flies after ``reset(seed=s + i)``.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": [],
    }

    def __init__(self, num_envs: int, threads: int | None = None, **task_options: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise InputError(
                f"SoloAttitudeVec: num_envs: expected an integer >= 1, got {num_envs!r}"
            )
        threads = checked_threads(threads, "SoloAttitudeVec: threads")
        self.task = task = make_task(**task_options)
        self.num_envs = n = num_envs
        self.single_observation_space = observation_space(task)
        self.single_action_space = action_space(task)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self._applied = np.zeros((n, task.n_act))
        self._episodes = [Episode(task, self._applied[i]) for i in range(n)]
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._items = typed.List()
        self._ticks = np.zeros(n, np.int64)
        self._obs = np.zeros((n, task.n_obs), np.float32)
        self._rew = np.zeros(n)
        self._needs_reset = np.zeros(n, dtype=bool)
        self._resets = 0  # how many vehicles _needs_reset names
        self._terminated = np.zeros(n, dtype=bool)
        self._truncated = np.zeros(n, dtype=bool)
        self._warnings = MujocoWarnings()
        self._started = False
        self.threads = min(threads, n)
        self._chunks = [(k * n // self.threads, (k + 1) * n // self.threads)
                        for k in range(self.threads)]  # fmt: skip
        space = self.single_observation_space
        self._actions = np.zeros((n, task.n_act))
        # What every step passes after (items, actions, i0, i1, flag): the same objects always,
        # so that worker threads can hold them (crew.py).
        self._rest = (self._needs_reset, self._ticks, task.n_steps, task.base.sim.decimation,
                      task.rotors, task.scale, task.geom, task.weights,
                      task.cfg.action_rate_penalty, task.cfg.crash_penalty, space.low,
                      space.high, self._applied, self._obs, self._rew,
                      self._terminated, self._truncated)  # fmt: skip
        self._crew: Crew | None = None
        if self.threads > 1:
            flags = [np.zeros(1) for _ in self._chunks[1:]]

            def own_flag(k: int) -> None:  # MuJoCo's warnings on thread k stop its vehicle only
                WARNING_FLAG.flag = flags[k]

            shares = [(self._items, self._actions, i0, i1, f, *self._rest)
                      for (i0, i1), f in zip(self._chunks[1:], flags, strict=True)]  # fmt: skip
            self._crew = Crew(step_vehicles, shares, own_flag)

    def _start(self, i: int) -> None:
        ep = self._episodes[i]
        ep.start(self._rngs[i], self._obs[i])
        self._ticks[i] = ep.tick
        if len(self._items) < self.num_envs:
            self._items.append(_items_of(ep))
        else:
            self._items[i] = _items_of(ep)

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        n = self.num_envs
        if isinstance(seed, int):
            super().reset(seed=seed)
            seeds: list[int | None] = [seed + i for i in range(n)]
        elif seed is None:
            seeds = [None] * n
        else:
            if len(seed) != n:
                raise InputError(f"SoloAttitudeVec: reset: {len(seed)} seeds for {n} vehicles")
            seeds = list(seed)
        for i in range(n):
            if seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
            self._start(i)
        self._needs_reset[:] = False
        self._resets = 0
        self._started = True
        return self._obs.copy(), {}

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._started:
            raise RuntimeError("SoloAttitudeVec: step() before reset()")
        a = as_action(actions, self.action_space, "SoloAttitudeVec: actions")
        if not _all_finite(a):
            bad = int(np.flatnonzero(~np.isfinite(a).all(axis=1))[0])
            raise ActionError(
                f"SoloAttitudeVec: actions: must be finite, in {self.action_space}; vehicle "
                f"{bad} got {shown(a[bad].tolist())}"
            )
        self._actions[:] = a
        crew = self._crew
        i0, i1 = self._chunks[0]
        with self._warnings as (texts, flag):
            if crew is not None:
                crew.start()
            ended = step_vehicles(self._items, self._actions, i0, i1, flag, *self._rest)
            if crew is not None:
                ended += crew.finish()
        terminated, truncated, rew = self._terminated.copy(), self._truncated.copy(), self._rew
        infos: dict[str, Any] = {}
        if texts and terminated.any():
            infos["mujoco_warnings"] = list(texts)
        if self._resets:
            for i in np.flatnonzero(self._needs_reset):
                self._start(i)
                rew[i] = 0.0
        np.logical_or(terminated, truncated, out=self._needs_reset)
        self._resets = ended
        return self._obs.copy(), rew.copy(), terminated, truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        if self._crew is not None:
            self._crew.close()
            self._crew = None


def make_vec(num_envs: int, threads: int | None = None, **task_options: Any) -> SoloAttitudeVec:
    """``num_envs`` vehicles of ``SoloAttitude-v0`` stepped together (``SoloAttitudeVec``).

    Parameters
    ----------
    num_envs : int
        The vehicles, each with its own MuJoCo data and random stream.
    threads : int, optional
        Threads that step them (>= 1); default: one per core the process may use, at most
        ``num_envs``. Each vehicle's steps are the same whatever the number.
    **task_options
        The single environment's options (:class:`TaskConfig`: ``plant``, ``action_mode``,
        ``episode_s``, ``reference`` ...).

    Raises
    ------
    InputError
        A bad option or thread count, in one line naming it.
    """
    return SoloAttitudeVec(num_envs, threads=threads, **task_options)
