"""Attitude references: what the controller is asked to track, in the paper's convention."""

from dataclasses import dataclass

import numpy as np

from .trace import AXES


@dataclass(frozen=True)
class Step:
    """At ``time_s`` the reference of ``axis`` jumps to ``value_rad`` and holds it."""

    axis: str
    time_s: float
    value_rad: float


@dataclass(frozen=True)
class StepReference:
    """Piecewise-constant references from hover (all zero at t = 0).

    The derivatives of a step are Dirac impulses at the step and zero elsewhere; they are taken as
    zero, so the controller sees the jump only through the error. After the last step each
    reference holds its value (a run longer than the scenario keeps tracking it).
    """

    steps: tuple[Step, ...] = ()

    def sample(self, t_s: np.ndarray) -> np.ndarray:
        """(n, 9): (φd, θd, ψd) rad, their rates (rad/s) and accelerations (rad/s²) at ``t_s``.

        A step holds from ``t >= time_s - 1e-12`` (a tick that lands on the step time within
        rounding sees it); of the steps of one axis that hold, the last in time order wins (of
        several at the same time, the last given). O((ticks + steps) log steps)."""
        out = np.zeros((t_s.size, 9))
        by_axis: list[list[Step]] = [[] for _ in AXES]
        for step in sorted(self.steps, key=lambda s: s.time_s):  # stable: ties keep their order
            by_axis[AXES.index(step.axis)].append(step)
        for i, steps in enumerate(by_axis):
            if steps:
                out[:, i] = _held(steps, t_s)
        return out


def _held(steps: list[Step], t_s: np.ndarray) -> np.ndarray:
    """The value of the last of ``steps`` (sorted by time) that holds at each of ``t_s``; 0 where
    none does."""
    # Where a step starts, in the dtype the comparison ``t_s >= start`` would use.
    starts = np.array([s.time_s for s in steps]) - 1e-12
    starts = starts.astype(np.result_type(t_s.dtype, 0.0), copy=False)
    # The last step that holds at t is the last k with starts[k] <= t, which is the last k whose
    # suffix minimum is <= t; the suffix minimum is sorted, so a binary search finds it even
    # where the starts are not (a NaN time, which never holds: fmin skips it).
    earliest_after = np.fmin.accumulate(starts[::-1])[::-1]
    k = np.searchsorted(earliest_after, t_s, side="right")
    values = np.concatenate(([0.0], [s.value_rad for s in steps]))
    # numpy sorts NaN after every number, so a NaN tick lands past every start; no step holds
    # there (a comparison with NaN is false).
    return np.where(np.isnan(t_s), 0.0, values[k])


@dataclass(frozen=True)
class SampledReference:
    """References given at sample times, interpolated linearly between them.

    Interpolated, not held: a logged set-point is a sample of a target the autopilot moved
    continuously, so a straight line between samples is closer to what its controller saw than a
    staircase, and it gives the reference rate that the sliding surfaces and the PID's feed-forward
    use (constant between samples; the acceleration is taken as zero). Before the first sample and
    after the last the values hold. ``t_s`` is relative to the run's start.
    """

    t_s: np.ndarray  # (m,) strictly increasing
    values_rad: np.ndarray  # (m, 3): φd, θd, ψd (ψd unwrapped: no 2π jumps)
    # Optional (m,) yaw-rate command (rad/s) held from each sample to the next, replacing the
    # yaw slope: what a pilot's yaw stick commands in Loiter (the PID's loiter_mode steers by it).
    yaw_rate_rad_s: np.ndarray | None = None

    def sample(self, t_s: np.ndarray) -> np.ndarray:
        out = np.zeros((t_s.size, 9))
        slopes = np.diff(self.values_rad, axis=0) / np.diff(self.t_s)[:, None]
        seg = np.clip(np.searchsorted(self.t_s, t_s, side="right") - 1, 0, len(self.t_s) - 2)
        inside = (t_s >= self.t_s[0]) & (t_s < self.t_s[-1])
        for i in range(3):
            out[:, i] = np.interp(t_s, self.t_s, self.values_rad[:, i])
            out[:, 3 + i] = np.where(inside, slopes[seg, i], 0.0)
        if self.yaw_rate_rad_s is not None:
            out[:, 5] = np.where(inside, self.yaw_rate_rad_s[seg], 0.0)
        return out


@dataclass(frozen=True)
class BodyRateReference:
    """Body-rate targets (p, q, r in rad/s, FRD) at sample times, for a controller's rate loop.

    What ArduCopter's RATE records log (RDes, PDes, YDes: the rate controller's targets, 10 Hz
    snapshots of a 400 Hz signal), interpolated linearly between samples and held outside them,
    as :class:`SampledReference` does. They fill the reference's rate columns; the angle columns
    are zero. Only a controller with a rate mode reads them as body rates (the PID's
    ``rate_mode = 1``); any other would take them for Euler-angle rates.
    """

    t_s: np.ndarray  # (m,) strictly increasing, relative to the run's start
    rates_rad_s: np.ndarray  # (m, 3)

    def sample(self, t_s: np.ndarray) -> np.ndarray:
        out = np.zeros((t_s.size, 9))
        for i in range(3):
            out[:, 3 + i] = np.interp(t_s, self.t_s, self.rates_rad_s[:, i])
        return out
