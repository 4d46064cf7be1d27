"""The plant's two flat vectors, laid out by the stages themselves.

``pp`` holds a run's parameters (fixed for the run), ``ps`` its state (changed in place). Each
stage module claims its own slots by name when it is imported
(``P_LAG_ALPHA = PARAMS.claim("motors.lag_alpha")``): the offset is a module-level int, which
numba compiles in as a constant, so a stage reads ``pp[P_LAG_ALPHA]``, never a bare number. The
slots here, the time steps and the per-step switch, are the pipeline's own, shared by the stages.

Claims are made in the order of ``STAGES``, which ``solo_sim.plant`` imports before any of its
modules can be used, so the layout is the same in every process whichever module is imported
first (``tests/test_plant.py`` checks it). A new effect is a module of its own: its slots, its
``pack`` (configuration to slots), its compiled step, and its name in ``STAGES``; its user-facing
keys are fields of ``PlantConfig``, which validates them. Compiled code bakes the offsets in and
a new slot moves those of every later stage, so numba's cache is kept per solo-sim source
(``jit.lazy.numba``), not per file.
"""

import numpy as np

# Import (and claim) order; also the order ``pipeline.plant_vectors`` packs them in: the motors'
# initial PWM needs the battery's initial voltage, the firmware's voltage estimate both.
STAGES = ("battery", "resting_voltage", "motors", "imu", "estimator", "aero")


class Layout:
    """Named slots of one flat float64 vector, claimed once each."""

    def __init__(self, what: str) -> None:
        self.what = what
        self.slots: dict[str, tuple[int, int]] = {}  # name -> (offset, length)
        self.size = 0

    def claim(self, name: str, n: int = 1) -> int:
        """The offset of ``n`` new slots called ``name``."""
        if name in self.slots:
            raise ValueError(f"{self.what}: slot {name!r} claimed twice")
        self.slots[name] = (self.size, n)
        self.size += n
        return self.slots[name][0]

    def zeros(self) -> np.ndarray:
        return np.zeros(self.size)


PARAMS = Layout("plant parameters (pp)")
STATE = Layout("plant state (ps)")

P_DT_C = PARAMS.claim("dt_control_s")
P_DT_P = PARAMS.claim("dt_physics_s")
# 1.0 when the per-physics-step stage runs (firmware actuation or air); the paper plant skips it.
P_ACTUATE = PARAMS.claim("actuate")
