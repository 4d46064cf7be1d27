"""The closed loop and its pieces.

* ``closed_loop.py``: preparing a run from a scenario (model, controller, references, the plant's
  random streams) and running it in blocks (``run``, ``prepare``, ``RunResult``);
* ``loops.py``: the compiled loop per controller class, built from ``loop_template.py`` (read as
  text, instantiated per class) and cached on disk and as machine code;
* ``record.py``: one tick's row of the Trace (the true state in the paper's frames).

Writing a run's log and metrics is ``runner.py``'s (``run_scenario``), above this package.
"""

from .closed_loop import (
    ARG_CSTATE,
    BLOCK_S,
    STATUS_ENVELOPE,
    STATUS_MUJOCO,
    STATUS_NONFINITE,
    STATUS_OK,
    WARNING_FLAG,
    MujocoWarnings,
    Prepared,
    RunResult,
    controller_for,
    prepare,
    run,
    scenario_vehicle,
    scenario_vehicle_config,
    warm_up,
)
from .loops import loop_entry, loop_for, mj_step

__all__ = [
    "ARG_CSTATE", "BLOCK_S", "STATUS_ENVELOPE", "STATUS_MUJOCO", "STATUS_NONFINITE", "STATUS_OK",
    "WARNING_FLAG", "MujocoWarnings", "Prepared", "RunResult", "controller_for", "loop_entry",
    "loop_for", "mj_step", "prepare", "run", "scenario_vehicle", "scenario_vehicle_config",
    "warm_up",
]  # fmt: skip
