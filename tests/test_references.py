"""References: steps and sampled set-points."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solo_sim.references import SampledReference, Step, StepReference
from solo_sim.trace import AXES


def test_step_reference_holds_after_the_step():
    ref = StepReference((Step("pitch", 1.0, 0.2),))
    out = ref.sample(np.array([0.0, 0.999, 1.0, 7.0]))
    np.testing.assert_array_equal(out[:, 1], [0.0, 0.0, 0.2, 0.2])
    assert not out[:, [0, 2, *range(3, 9)]].any()


def test_sampled_reference_interpolates_and_gives_the_slope():
    t = np.array([0.0, 0.1, 0.2])
    v = np.array([[0.0, 0.0, 0.0], [0.1, -0.2, 3.0], [0.1, -0.2, 3.2]])
    out = SampledReference(t, v).sample(np.array([0.05, 0.1, 0.15, 0.3]))
    np.testing.assert_allclose(out[:, 0], [0.05, 0.1, 0.1, 0.1])
    np.testing.assert_allclose(out[:, 2], [1.5, 3.0, 3.1, 3.2])
    np.testing.assert_allclose(out[:, 3], [1.0, 0.0, 0.0, 0.0])  # roll rate
    np.testing.assert_allclose(out[:, 5], [30.0, 2.0, 2.0, 0.0])  # yaw rate; held after the end
    assert not out[:, 6:].any()
    assert out[1, 2] == pytest.approx(3.0) and math.isfinite(out[:, 3:6].sum())


def _sample_by_masks(steps, t_s):
    # The straightforward implementation (one mask per step, steps x ticks) that
    # StepReference.sample must match exactly.
    out = np.zeros((t_s.size, 9))
    for step in sorted(steps, key=lambda s: s.time_s):
        out[t_s >= step.time_s - 1e-12, AXES.index(step.axis)] = step.value_rad
    return out


# Few distinct times, so that steps share a time, sit within the 1e-12 tolerance of a tick, or
# of each other; and the odd non-finite one.
TIMES = st.one_of(
    st.sampled_from([0.0, 0.5, 1.0, 1.0 - 1e-12, 1.0 + 1e-12, 1.0 - 2e-12, 2.0, 1e-13]),
    st.floats(-1.0, 3.0),
    st.sampled_from([math.inf, -math.inf, math.nan]),
)
STEPS = st.lists(
    st.builds(Step, st.sampled_from(AXES), TIMES, st.floats(-3.0, 3.0) | st.just(math.nan)),
    max_size=12,
)


@settings(max_examples=500)
@given(STEPS, st.lists(TIMES, max_size=30), st.sampled_from([np.float64, np.float32]))
def test_step_reference_matches_one_mask_per_step(steps, ticks, dtype):
    t = np.array(ticks, dtype=dtype)
    np.testing.assert_array_equal(StepReference(tuple(steps)).sample(t),
                                  _sample_by_masks(steps, t))  # fmt: skip


@settings(max_examples=50)
@given(STEPS)
def test_step_reference_matches_one_mask_per_step_on_a_run_grid(steps):
    t = np.arange(3001) * 1e-3  # a 1 kHz run: ticks land on the step times within rounding
    np.testing.assert_array_equal(StepReference(tuple(steps)).sample(t),
                                  _sample_by_masks(steps, t))  # fmt: skip


def test_of_steps_at_the_same_time_the_last_given_wins():
    ref = StepReference((Step("roll", 1.0, 0.1), Step("roll", 0.5, 0.3), Step("roll", 1.0, 0.2)))
    np.testing.assert_array_equal(ref.sample(np.array([0.7, 1.0 - 1e-13, 5.0]))[:, 0],
                                  [0.3, 0.2, 0.2])  # fmt: skip
