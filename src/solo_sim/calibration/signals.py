"""The log signals the fits read from one segment, interpolated to common times."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..errors import InputError
from ..validation import flightlog

RECORD_TYPES = ("IMU", "IMU2", "IMU3", "RCOU", "CURR", "ATT", "NTUN", "RATE", "GPS", "MAG", "EKF1")
IMUS = ("IMU", "IMU2", "IMU3")
RATE_IMU = "IMU3"  # the IMU whose gyro the 400 Hz rate loop uses
# The accelerometers EKF1 blends (IMU1_weighting, 0.5 unless one is unhealthy:
# AP_NavEKF::UpdateStrapdownEquationsNED); it estimates their z biases only.
EKF_IMUS = ("IMU", "IMU2")


def _pwm(seg: Mapping[str, Mapping[str, np.ndarray]]) -> np.ndarray:
    rc = seg["RCOU"]
    return np.stack([rc[f"Ch{i}"] for i in range(1, 5)], axis=-1)


def _interp(seg: Mapping, rtype: str, col: str, t: np.ndarray) -> np.ndarray:
    """``rtype.col`` at times ``t``, linearly, from the samples of this segment only."""
    src = seg[rtype]
    if len(src["t_s"]) == 0:
        raise InputError(f"no {rtype} records in a fit window")
    return np.interp(t, src["t_s"], src[col])


def _volt(seg: Mapping, t: np.ndarray) -> np.ndarray:
    return _interp(seg, "CURR", "Volt", t) / 100.0


def _accel(seg: Mapping, imus: tuple[str, ...] = IMUS) -> tuple[np.ndarray, np.ndarray]:
    """IMU times and the specific force (N, 3), FRD, the mean of ``imus`` (all three)."""
    t = seg[RATE_IMU]["t_s"]
    acc = np.mean(
        [
            np.stack([_interp(seg, k, c, t) for c in ("AccX", "AccY", "AccZ")], axis=-1)
            for k in imus
        ],
        axis=0,
    )
    return t, acc


def _rotation(seg: Mapping, t: np.ndarray) -> np.ndarray:
    """Body (FRD) to NED rotation matrices (N, 3, 3) from ATT (ZYX Euler), at times ``t``."""
    att = seg["ATT"]
    roll = np.radians(np.interp(t, att["t_s"], att["Roll"]))
    pitch = np.radians(np.interp(t, att["t_s"], att["Pitch"]))
    yaw = np.radians(np.interp(t, att["t_s"], flightlog.unwrap_deg(att["Yaw"])))
    cr, sr, cp, sp, cy, sy = (
        np.cos(roll),
        np.sin(roll),
        np.cos(pitch),
        np.sin(pitch),
        np.cos(yaw),
        np.sin(yaw),
    )
    r = np.empty((len(t), 3, 3))
    r[:, 0, 0], r[:, 0, 1], r[:, 0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    r[:, 1, 0], r[:, 1, 1], r[:, 1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    r[:, 2, 0], r[:, 2, 1], r[:, 2, 2] = -sp, cp * sr, cp * cr
    return r


def _interp_pwm(seg: Mapping, t: np.ndarray) -> np.ndarray:
    rc = seg["RCOU"]
    return np.stack([np.interp(t, rc["t_s"], rc[f"Ch{i}"]) for i in range(1, 5)], axis=-1)
