"""The in-flight noise fit (calibration/noise.py): known white noise through the firmware's
filter plus a known smooth motion, sampled as the log samples; the motion must not count."""

import math

import numpy as np
import pytest

from solo_sim import calibration as cal
from solo_sim.plant.imu import BUTTERWORTH2_ENBW

from .test_calibration import _butterworth

FC_HZ = 20.0
DENSITY = 0.002  # rad/s/√Hz


def _logged(density, motion_amp, seconds=20.0, seed=3):
    """(N, 3) 50 Hz snapshots of white noise at 1 kHz through the Butterworth, plus a hover-like
    motion: sinusoids of 0.5-6 Hz with ``motion_amp`` (rad/s) each, different per axis."""
    rng = np.random.default_rng(seed)
    dt = 0.001
    tf = np.arange(0.0, seconds + 0.2, dt)
    out = []
    for axis in range(3):
        w = density * math.sqrt(0.5 / dt) * rng.standard_normal(len(tf))
        freqs = (0.5, 1.7, 3.1, 6.0)
        motion = sum(motion_amp * np.sin(2 * np.pi * f * tf + axis + f) for f in freqs)
        out.append(_butterworth(w, dt, FC_HZ) + motion)
    return np.stack(out, -1)[200::20][: int(seconds * 50)]


def test_folded_response_holds_all_the_filtered_power():
    # Every frequency up to the sensor's Nyquist folds onto 0-25 Hz, so the folded power
    # response integrates to the filter's noise bandwidth, 1.1107 f_c.
    f = np.linspace(0.0, 25.0, 5001)
    g = cal.folded_response(f, FC_HZ)
    # At 0 Hz: the pass band plus both images of 50 Hz, |H(50)|² = 1 / (1 + (50/20)⁴) each.
    assert g[0] == pytest.approx(1.0 + 2.0 / (1.0 + (50.0 / FC_HZ) ** 4), abs=0.005)
    assert np.sum(0.5 * (g[1:] + g[:-1]) * np.diff(f)) == pytest.approx(
        BUTTERWORTH2_ENBW * FC_HZ, rel=0.01
    )


@pytest.mark.parametrize("motion_amp", [0.0, 0.05])
def test_density_is_recovered_within_its_error(motion_amp):
    d = cal.densities(_logged(DENSITY, motion_amp), FC_HZ)
    err = DENSITY / math.sqrt(2.0 * d["dof"])  # χ² error of √S
    for est in (d["spectral"], d["residual"]):
        assert np.all(np.abs(est - DENSITY) < np.maximum(3 * err, 0.1 * DENSITY)), est


def test_motion_no_longer_inflates_the_density():
    calm = cal.densities(_logged(DENSITY, 0.0), FC_HZ)["spectral"]
    moving = cal.densities(_logged(DENSITY, 0.05), FC_HZ)["spectral"]
    np.testing.assert_allclose(moving, calm, rtol=0.05)
    # The same motion against a 0.42 s moving-average trend, the method before this one:
    # it is counted as noise many times over, so the data can tell the two methods apart.
    x = _logged(DENSITY, 0.05)
    k = 21
    trend = np.stack([np.convolve(x[:, i], np.ones(k) / k, "valid") for i in range(3)], -1)
    old = np.std(x[k // 2 : -(k // 2)] - trend, axis=0) / math.sqrt(BUTTERWORTH2_ENBW * FC_HZ)
    assert np.all(old > 3 * DENSITY), old
