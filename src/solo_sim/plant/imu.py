"""The IMU: gyro and accelerometer with white noise, a gyro bias and the firmware's low-pass.

Each control tick the IMU samples the true body rate (rad/s, FRD) and the specific force (m/s²,
FRD: what an accelerometer reads, (0, 0, -g) level at rest), adds white noise and, on the gyro,
the run's bias, then filters both with ArduPilot's ``LowPassFilter2p`` (a 2-pole Butterworth
biquad, ``INS_GYRO_FILTER`` / ``INS_ACCEL_FILTER`` = 20 Hz on the Solo). The firmware filters at
the sensor's rate (about 1 kHz) and reads the result at 400 Hz; here the filter runs at the
control rate, which keeps the noise (given as a density) and the filter's response the same
below the control rate's Nyquist frequency.

Noise is a one-sided density S (units/√Hz): a sample at rate f_s has standard deviation
S √(f_s / 2), so the filtered noise has variance S² · ENBW whatever the rate (ENBW = 1.1107 f_c for
this filter), which is how ``solo-sim calibrate`` measures S from the logged, filtered signal.
"""

import math

import numpy as np

from ..jit import njit

BUTTERWORTH2_ENBW = (math.pi / 4.0) / math.sin(math.pi / 4.0)  # noise bandwidth / f_c, 1.1107


def biquad_coefficients(cutoff_hz: float, rate_hz: float) -> np.ndarray:
    """(b0, b1, b2, a1, a2) of ArduPilot's ``LowPassFilter2p``; identity for ``cutoff_hz`` <= 0."""
    if cutoff_hz <= 0.0:
        return np.array([1.0, 0.0, 0.0, 0.0, 0.0])
    ohm = math.tan(math.pi * cutoff_hz / rate_hz)
    c = 1.0 + 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm
    b0 = ohm * ohm / c
    a1 = 2.0 * (ohm * ohm - 1.0) / c
    a2 = (1.0 - 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm) / c
    return np.array([b0, 2.0 * b0, b0, a1, a2])


@njit(cache=True)
def biquad_step(x: float, k: np.ndarray, z: np.ndarray, i: int) -> float:
    """One sample through the biquad ``k`` with delay elements ``z[i]``, ``z[i + 1]``
    (ArduPilot's direct form II; :func:`biquad_prime` starts a filter settled)."""
    d0 = x - z[i] * k[3] - z[i + 1] * k[4]
    out = d0 * k[0] + z[i] * k[1] + z[i + 1] * k[2]
    z[i + 1] = z[i]
    z[i] = d0
    return out


@njit(cache=True)
def biquad_prime(x: float, k: np.ndarray, z: np.ndarray, i: int) -> None:
    """Delay elements of a filter that has seen the constant ``x`` forever."""
    d = x / (1.0 + k[3] + k[4])
    z[i] = d
    z[i + 1] = d


def noise_std_per_sample(density: float, rate_hz: float) -> float:
    """Standard deviation of one white-noise sample at ``rate_hz`` for a one-sided density."""
    return density * math.sqrt(rate_hz / 2.0)
