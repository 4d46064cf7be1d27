"""The comparison's one tuning rule, the same for every comparator.

The paper gives no value for some comparators' parameters (ATSM's γ, AQCSM's β). Each such
parameter is chosen from the same grid of decades, on the nominal scenario only (never on the
disturbance or parametric scenarios the claims are judged on), as the value with the smallest
IAE summed over the three axes among runs that do not diverge. The gains' defaults are the result;
``tests/test_tuning.py`` reruns the rule and fails if the defaults and the rule disagree.
Everything else in the comparators comes from Table 2 or the real Solo's parameters.
"""

import dataclasses
from dataclasses import dataclass

from ..controllers import controller_class
from ..runner import run_scenario
from ..scenario import ControllerConfig, Scenario, resolve_rates

GRID = (0.1, 1.0, 10.0, 100.0)
FREE_PARAMETERS = {"atsm": "gamma", "aqcsm": "beta"}


@dataclass(frozen=True)
class Tuning:
    controller: str
    parameter: str
    chosen: float
    iae_by_value: tuple[tuple[float, float | None], ...]  # None: diverged


def tune(controller: str, nominal: Scenario) -> Tuning:
    """Apply the rule to ``controller``'s free parameter on the ``nominal`` scenario."""
    cls = controller_class(controller)
    name = FREE_PARAMETERS[controller]
    rows: list[tuple[float, float | None]] = []
    for value in GRID:
        gains = dataclasses.replace(cls.default_gains(), **{name: (value,) * 3})
        scn = dataclasses.replace(
            nominal,
            controller=ControllerConfig(controller, gains),
            sim=resolve_rates(nominal.sim, controller),
        )
        out = run_scenario(scn, None)
        iae = sum(m["iae_rad_s"] for m in out.metrics["axes"].values())
        rows.append((value, iae if out.result.status == "ok" else None))
    ok = [(iae, v) for v, iae in rows if iae is not None]
    return Tuning(controller, name, min(ok)[1], tuple(rows))
