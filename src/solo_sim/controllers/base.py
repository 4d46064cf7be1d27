"""The controller interface every attitude controller meets.

A controller is a small Python object that owns its gains and a numba-compiled ``kernel``. The
simulation loop calls the kernel once per control tick, with no Python in between::

    kernel(x, ref, params, state, out) -> None

* ``x``: float64[9], the measured state in the paper's frames:
  (φ, θ, ψ) rad, (p, q, r) rad/s body rates (FRD), (φ̇, θ̇, ψ̇) rad/s Euler rates (inverse Eq. 1);
* ``ref``: float64[9], (φd, θd, ψd) rad, their first and their second derivatives;
* ``params``: float64[:], from ``parameter_vector()``; ``params[0]`` is the control period (s);
* ``state``: float64[:], the controller's memory, from ``initial_state()``, updated in place;
* ``out``: float64[10], written by the kernel: the body torques (τφ, τθ, τψ) in N m (FRD), then
  the sliding variables σ (rad/s) and the switching gains α (N m); a controller without them
  writes NaN there. ``out[9]`` is the total thrust (N): it arrives NaN, and a kernel that leaves
  it so gets the loop's u_z = m g / (cos φ cos θ); one that allocates itself writes it.

The kernel holds no Python objects, so a controller costs the loop about one function call.
"""

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import numpy as np

from .. import params
from ..errors import InputError, cut, number_problem, shown

OUT_SIZE = 10
_FLOAT32_MAX = float(np.finfo(np.float32).max)


class Controller(ABC):
    """Base class: subclasses set ``name``, ``Gains`` (a frozen dataclass) and ``kernel``.

    ``native_rate_hz``: a controller that only exists at one loop rate (the Solo's PID at 400 Hz)
    names it, and runs at it whatever the scenario says (see ``scenario.resolve_rates``).
    """

    native_rate_hz: ClassVar[int | None] = None

    name: ClassVar[str]
    Gains: ClassVar[type]
    kernel: ClassVar[Callable[..., None]]

    def __init__(
        self,
        control_period_s: float,
        inertia_kg_m2: tuple[float, float, float] = params.INERTIA_KG_M2,
        gains: Any = None,
    ) -> None:
        self.control_period_s = float(control_period_s)
        self.inertia_kg_m2 = tuple(float(v) for v in inertia_kg_m2)
        self.gains = self.default_gains() if gains is None else gains

    @classmethod
    def default_gains(cls) -> Any:
        """The gains a scenario gets when it names none."""
        return cls.Gains()

    def bind_plant(self, arm_m: float, yaw_coefficient_m: float, frame: str) -> None:  # noqa: B027
        """The plant's geometry, for controllers that need it (rotor-thrust outputs): ``frame``
        is its rotor layout, ``"plus"`` (the paper's order), ``"x"`` (ArduCopter's Quad X) or
        ``"arducopter_plus"`` (ArduCopter's Quad +; ``vehicle.ROTOR_LAYOUTS``)."""

    def reset(self, seed: int) -> None:  # noqa: B027
        """Called before each run with the run's seed (compiled controllers keep no Python
        state; their memory is ``initial_state``)."""

    @classmethod
    def on_servo_scale(cls, gains: Any, rp_n_m: float, yaw_n_m: float) -> Any:
        """``gains`` for a plant whose mixer takes ArduCopter's servo units, ``rp_n_m`` and
        ``yaw_n_m`` N m per unit (the ``solo`` plant). Torque controllers do not care."""
        return gains

    @classmethod
    def gains_from_mapping(cls, values: Mapping[str, Any], where: str) -> Any:
        """Gains from a scenario's ``[controller.gains]`` table: unknown keys are errors.

        Keys are the Gains field names without a trailing underscore (``lambda`` for
        ``lambda_``). The Gains' own ``problems()`` names values that are out of range.
        """
        fields = {f.name.rstrip("_"): f.name for f in dataclasses.fields(cls.Gains)}
        defaults = cls.default_gains()
        out = {}
        for key, value in values.items():
            if key not in fields:
                known = ", ".join(sorted(fields))
                raise InputError(
                    f"{where}: controller.gains.{cut(key)}: unknown gain for {cls.name} "
                    f"(known: {known})"
                )
            default = getattr(defaults, fields[key])
            out[fields[key]] = _coerce_like(value, default, f"{where}: controller.gains.{key}")
        gains = dataclasses.replace(defaults, **out)
        for key, message in gains.problems():
            raise InputError(f"{where}: controller.gains.{key.rstrip('_')}: {message}")
        return gains

    @abstractmethod
    def parameter_vector(self) -> np.ndarray:
        """float64 parameters for the kernel; element 0 is the control period in s."""

    @abstractmethod
    def initial_state(self) -> np.ndarray:
        """A fresh float64 state vector (the controller's memory at t = 0)."""


def _coerce_like(value: Any, default: Any, where: str) -> Any:
    """``value`` checked against the shape of ``default``: a finite number or a 3-vector of them."""
    if isinstance(default, tuple):
        if not isinstance(value, list) or len(value) != len(default):
            raise InputError(
                f"{where}: expected a list of {len(default)} numbers, got {shown(value)}"
            )
        return tuple(_coerce_like(v, default[0], where) for v in value)
    if (problem := number_problem(value)) is not None:
        raise InputError(f"{where}: {problem}")
    return float(value)


def gain_text(value: Any) -> str:
    """A gain (a number or a tuple of them) as a user would write it: each number the shortest
    decimal that reads back as the stored value. A value that is a float32 widened (the PID's
    gains, from the flight log's PARM records) is read back at float32 precision: 0.1288, not
    the 0.12880000472068787 its float64 repr gives."""
    if isinstance(value, tuple):
        return "(" + ", ".join(gain_text(v) for v in value) + ")"
    if not isinstance(value, float) or not abs(value) <= _FLOAT32_MAX:  # NaN, inf, too big
        return repr(value)
    single = np.float32(value)
    if float(single) != value:
        return repr(value)
    # Both read back as the gain; numpy writes large float32s in exponent form (1.000001e+06),
    # where float64's repr (1000001.0) can be the shorter.
    return min(str(single), repr(value), key=len)


def as_vector(*groups: tuple[float, ...] | float) -> np.ndarray:
    """Flatten scalars and tuples into one float64 parameter vector."""
    flat: list[float] = []
    for g in groups:
        flat.extend(g if isinstance(g, tuple) else (g,))
    return np.asarray(flat, dtype=np.float64)
