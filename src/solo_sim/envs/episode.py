"""One vehicle's episodes on the compiled loop: its MjData, and per episode one ``Prepared`` run.

``start`` prepares the episode's scenario (reusing the MjData) and runs tick 0 with the neutral
action, which gives the first observation; ``advance`` writes an action's wrench into the action
controller's state and runs one more tick with ``Prepared.loop(j, j + 1, flag)``.
"""

import mujoco
import numpy as np

from ..sim import ARG_CSTATE, STATUS_OK, MujocoWarnings, Prepared, prepare
from .injected import ST_SIZE
from .kernels import apply_action, observe_row
from .task import Task


class Episode:
    """A vehicle flying the task: ``tick`` is the last tick run, ``rows`` the episode's rows."""

    def __init__(self, task: Task, applied: np.ndarray | None = None) -> None:
        self.task = task
        self.data = mujoco.MjData(task.vehicle.model)
        self.run: Prepared | None = None
        # The normalised action in effect (a row of the vectorised form's array, if given).
        self.applied = task.neutral.copy() if applied is None else applied
        self.tick = -1
        self.code = STATUS_OK
        self.reason: str | None = None
        self._warnings = MujocoWarnings()

    def start(self, rng: np.random.Generator, obs: np.ndarray) -> float:
        """A new episode from ``rng``; tick 0 runs, ``obs`` gets the first observation. Returns
        the weighted squared error of that observation."""
        task = self.task
        self.scenario = task.episode_scenario(rng)
        self.run = prepare(self.scenario, self.data)
        self.st = self.run.args[ARG_CSTATE]
        if self.st.shape != (ST_SIZE,):  # pragma: no cover - sim.prepare's layout changed
            raise RuntimeError("solo_sim.envs: Prepared.args no longer holds the controller state")
        self.rows = self.run.rows
        self.applied[:] = task.neutral
        apply_action(task.neutral, task.rotors, task.scale, task.geom, self.applied, self.st)
        self.tick = -1
        self.code = STATUS_OK
        self.reason = None
        self.advance_prepared()
        return observe_row(self.rows[0], self.applied, task.weights, obs)

    def advance_prepared(self) -> int:
        """Run the next tick with the wrench already in ``st``; returns the loop's status code."""
        j = self.tick + 1
        with self._warnings as (texts, flag):
            _, code = self.run.loop(j, j + 1, flag, per_tick=True)
        self.tick = j
        self.code = code
        if texts:
            self.reason = f"MuJoCo: {texts[0].strip()}"
        return code
