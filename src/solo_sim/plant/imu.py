"""The IMU: gyro and accelerometer with white noise, biases and the firmware's low-pass.

Each control tick the IMU samples the true body rate (rad/s, FRD) and the specific force (m/s²,
FRD: what an accelerometer reads, (0, 0, -g) level at rest), adds white noise and, on the gyro,
the run's bias, on the accelerometer the constant offset ``accel_bias_m_s2`` (FRD: that of the
accelerometers EKF1 blends, identified by ``solo-sim calibrate``), then filters both with
ArduPilot's ``LowPassFilter2p`` (a 2-pole Butterworth biquad, ``INS_GYRO_FILTER`` /
``INS_ACCEL_FILTER`` = 20 Hz on the Solo). The firmware filters at the sensor's rate (about
1 kHz) and reads the result at 400 Hz; here the filter runs at the control rate, which keeps the
noise (given as a density) and the filter's response the same below the control rate's Nyquist
frequency.

Noise is a one-sided density S (units/√Hz): a sample at rate f_s has standard deviation
S √(f_s / 2), so the filtered noise has variance S² · ENBW whatever the rate (ENBW = 1.1107 f_c for
this filter), which is how ``solo-sim calibrate`` measures S from the logged, filtered signal.
"""

import math

import numpy as np

from ..jit import njit
from .config import PlantConfig
from .layout import PARAMS, STATE

P_IMU = PARAMS.claim("imu.on")
P_GYRO_K = PARAMS.claim("imu.gyro_filter", 5)  # b0, b1, b2, a1, a2
P_ACCEL_K = PARAMS.claim("imu.accel_filter", 5)
P_ACCEL_BIAS = PARAMS.claim("imu.accel_bias_m_s2", 3)  # FRD, constant
S_GYRO_Z = STATE.claim("imu.gyro_filter_delays", 6)
S_ACCEL_Z = STATE.claim("imu.accel_filter_delays", 6)
S_BIAS = STATE.claim("imu.gyro_bias_rad_s", 3)  # the run's true bias, drawn at the start
S_STARTED = STATE.claim("imu.started")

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


def pack(cfg: PlantConfig, control_rate_hz: int, pp) -> None:
    pp[P_IMU] = 1.0 if cfg.imu else 0.0
    pp[P_GYRO_K : P_GYRO_K + 5] = biquad_coefficients(cfg.gyro_lowpass_hz, control_rate_hz)
    pp[P_ACCEL_K : P_ACCEL_K + 5] = biquad_coefficients(cfg.accel_lowpass_hz, control_rate_hz)
    pp[P_ACCEL_BIAS : P_ACCEL_BIAS + 3] = cfg.accel_bias_m_s2


def draw(cfg: PlantConfig, control_rate_hz: int, n_ticks: int, rng, ps) -> np.ndarray:
    """The run's gyro bias (into ``ps``), then its noise per tick (n, 6: gyro then accel, scaled),
    drawn from ``rng`` in that order; no draws and no rows when the IMU is off."""
    if not cfg.imu:
        return np.zeros((0, 6))
    ps[S_BIAS : S_BIAS + 3] = rng.standard_normal(3) * cfg.gyro_bias_std_rad_s
    sg = noise_std_per_sample(cfg.gyro_noise_density_rad_s_rthz, control_rate_hz)
    sa = noise_std_per_sample(cfg.accel_noise_density_m_s2_rthz, control_rate_hz)
    return rng.standard_normal((n_ticks, 6)) * np.array([sg, sg, sg, sa, sa, sa])


@njit(cache=True)
def sense(pp, ps, noise, p, q, r, fx, fy, fz, imu) -> None:
    """One IMU sample into ``imu``: gyro (rad/s) and specific force (m/s²), FRD, from the true
    body rates and specific force, with the biases, the noise and the firmware's low-pass."""
    b = P_ACCEL_BIAS
    raw = (p + ps[S_BIAS] + noise[0], q + ps[S_BIAS + 1] + noise[1],
           r + ps[S_BIAS + 2] + noise[2],
           fx + pp[b] + noise[3], fy + pp[b + 1] + noise[4],
           fz + pp[b + 2] + noise[5])  # fmt: skip
    kg = pp[P_GYRO_K : P_GYRO_K + 5]
    ka = pp[P_ACCEL_K : P_ACCEL_K + 5]
    if ps[S_STARTED] == 0.0:
        for k in range(3):
            biquad_prime(raw[k], kg, ps, S_GYRO_Z + 2 * k)
            biquad_prime(raw[3 + k], ka, ps, S_ACCEL_Z + 2 * k)
    for k in range(3):
        imu[k] = biquad_step(raw[k], kg, ps, S_GYRO_Z + 2 * k)
        imu[3 + k] = biquad_step(raw[3 + k], ka, ps, S_ACCEL_Z + 2 * k)
    ps[S_STARTED] = 1.0
