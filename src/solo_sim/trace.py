"""The Trace: every recorded quantity of a run, one row per control tick.

Columns (units in the names or below; angles in the paper's frames, radians):

* ``t_s``; ``x_m, y_m, z_m`` and ``qw, qx, qy, qz``: the body pose in MuJoCo's z-up world (FLU);
* ``roll, pitch, yaw``; ``p, q, r`` (rad/s, FRD body rates); ``roll_rate, pitch_rate, yaw_rate``;
* ``*_ref``, ``*_ref_rate``, ``*_ref_acc``: the reference and its derivatives;
* ``tau_roll, tau_pitch, tau_yaw`` (N m, requested), ``sigma_*`` (rad/s), ``alpha_*`` (N m);
* ``thrust`` (N, requested total), ``rotor_cmd1..4`` (N, from the mixer before any clamp),
  ``rotor_thrust1..4`` (N, applied), ``saturated`` (1 when a rotor was clamped);
* ``dist_roll, dist_pitch, dist_yaw`` (N m, applied disturbance torque, FRD);
* ``est_*``: the state the controller saw (the estimator's angles and the IMU's rates on the
  ``solo`` plant, the truth on the ``paper`` plant), in the order of the true state;
* ``gyro_x..z`` (rad/s) and ``accel_x..z`` (m/s², specific force), FRD, as the controller
  received them; ``wind_n, wind_e, wind_d`` (m/s, NED, the air's velocity);
* ``rotor_pwm1..4`` (µs, the firmware's motor outputs; NaN on the paper plant) and
  ``battery_v`` (V at the battery's terminals; NaN where there is no battery model).

Rows are written by the compiled loop; every output (log, metrics, report, plots) reads them.
"""

from dataclasses import dataclass, field
from typing import Any

import numpy as np

AXES = ("roll", "pitch", "yaw")

COLUMNS: tuple[str, ...] = (
    "t_s",
    "x_m", "y_m", "z_m",
    "qw", "qx", "qy", "qz",
    "roll", "pitch", "yaw", "p", "q", "r", "roll_rate", "pitch_rate", "yaw_rate",
    "roll_ref", "pitch_ref", "yaw_ref",
    "roll_ref_rate", "pitch_ref_rate", "yaw_ref_rate",
    "roll_ref_acc", "pitch_ref_acc", "yaw_ref_acc",
    "tau_roll", "tau_pitch", "tau_yaw",
    "sigma_roll", "sigma_pitch", "sigma_yaw",
    "alpha_roll", "alpha_pitch", "alpha_yaw",
    "thrust",
    "rotor_cmd1", "rotor_cmd2", "rotor_cmd3", "rotor_cmd4",
    "rotor_thrust1", "rotor_thrust2", "rotor_thrust3", "rotor_thrust4",
    "saturated",
    "dist_roll", "dist_pitch", "dist_yaw",
    "est_roll", "est_pitch", "est_yaw", "est_p", "est_q", "est_r",
    "est_roll_rate", "est_pitch_rate", "est_yaw_rate",
    "gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z",
    "wind_n", "wind_e", "wind_d",
    "rotor_pwm1", "rotor_pwm2", "rotor_pwm3", "rotor_pwm4",
    "battery_v",
)  # fmt: skip
INDEX = {name: i for i, name in enumerate(COLUMNS)}

# Offsets of the contiguous blocks the compiled loop writes (see sim/loop_template.py).
I_T = INDEX["t_s"]
I_POS = INDEX["x_m"]
I_QUAT = INDEX["qw"]
I_X = INDEX["roll"]  # 9: Euler, body rates, Euler rates
I_REF = INDEX["roll_ref"]  # 9: reference, rate, acceleration
I_OUT = INDEX["tau_roll"]  # 9: torques, σ, α
I_THRUST = INDEX["thrust"]
I_CMD = INDEX["rotor_cmd1"]
I_ROTOR = INDEX["rotor_thrust1"]
I_SAT = INDEX["saturated"]
I_DIST = INDEX["dist_roll"]
I_EST = INDEX["est_roll"]  # 9: the state the controller saw
I_IMU = INDEX["gyro_x"]  # 6: gyro, accelerometer
I_WIND = INDEX["wind_n"]
I_PWM = INDEX["rotor_pwm1"]
I_BATT = INDEX["battery_v"]
N_COLUMNS = len(COLUMNS)


@dataclass
class Trace:
    """A run's rows (``data``, shape (n, N_COLUMNS)) and what produced them (``meta``)."""

    data: np.ndarray
    control_rate_hz: int
    meta: dict[str, Any] = field(default_factory=dict)
    first_tick: int = 0  # tick number of row 0 (a block of a longer run starts later)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, INDEX[name]]

    def __len__(self) -> int:
        return self.data.shape[0]

    @property
    def log_time_ns(self) -> np.ndarray:
        """Simulation time of each row in integer nanoseconds, exact (no float rounding)."""
        ticks = np.arange(self.first_tick, self.first_tick + len(self), dtype=np.int64)
        return ticks * 1_000_000_000 // self.control_rate_hz
