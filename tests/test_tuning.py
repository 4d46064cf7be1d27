"""The comparators' paper-silent parameters are what the documented rule picks."""

import pytest

from solo_sim.controllers import REGISTRY
from solo_sim.paper.tuning import FREE_PARAMETERS, GRID, tune


@pytest.mark.parametrize("name", sorted(FREE_PARAMETERS))
def test_default_equals_the_rules_choice(name, paper_scenarios):
    result = tune(name, paper_scenarios["nominal"])
    default = getattr(REGISTRY[name].default_gains(), result.parameter)
    assert default == (result.chosen,) * 3
    assert [v for v, _ in result.iae_by_value] == list(GRID)
    finished = [iae for _, iae in result.iae_by_value if iae is not None]
    assert min(finished) == dict(result.iae_by_value)[result.chosen]
