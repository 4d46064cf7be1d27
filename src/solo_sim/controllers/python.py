"""Plain-Python controllers: the design's "controller callback", in the same compiled loop.

A callback is a function ``control(t, state, ref)`` or a class whose instances are such
callables (``[controller.gains]`` become the class's keyword arguments; an optional
``reset(seed)`` is called before each run with the run's seed). Conventions, the paper's
throughout:

* ``t``: simulation time, s;
* ``state`` (:class:`State`): ``roll, pitch, yaw`` (rad, ZYX Euler angles of the FRD body in
  NED), ``p, q, r`` (rad/s, FRD body rates), ``roll_rate, pitch_rate, yaw_rate`` (Euler rates,
  rad/s); on the ``solo`` plant, what its IMU and estimator give, not the truth;
* ``ref`` (:class:`Reference`): ``roll, pitch, yaw`` (rad), ``roll_rate, ...`` (rad/s) and
  ``roll_acc, ...`` (rad/s²);
* the return: three body torques ``(tau_roll, tau_pitch, tau_yaw)`` in N m, FRD (positive roll
  torque rolls right side down), which the plant's mixer turns into rotor thrusts; or, for a
  controller that allocates itself and says so with ``output = "rotor_thrusts"`` (a class or
  function attribute), four rotor thrusts in N in the model's rotor order, which are delivered
  as the plant's mixer would deliver the torques and total thrust they make.

The loop calls the callback through numba's object mode from the same compiled loop that runs
compiled controllers, so logs, metrics and reports are the same; a call costs about 9 µs on top
of the callback itself (``benchmarks/results_api.md``). A wrong return (wrong length, a string,
NaN) or an exception stops the run with one line naming the controller and the tick. A stop
(Ctrl-C, SIGTERM) raises inside the callback at once (``interrupts.at_once``), however long it
takes, and the run ends at that tick with every tick before it kept.
"""

import dataclasses
import inspect
import math
import weakref
from collections.abc import Callable
from typing import Any, ClassVar, NamedTuple

import numpy as np

from .. import interrupts, params
from ..errors import InputError, RunFailed, number_problem
from ..jit import njit
from .base import Controller, as_vector


class State(NamedTuple):
    """What the controller sees, in the paper's frames (rad, rad/s)."""

    roll: float
    pitch: float
    yaw: float
    p: float
    q: float
    r: float
    roll_rate: float
    pitch_rate: float
    yaw_rate: float


class Reference(NamedTuple):
    """The reference and its derivatives (rad, rad/s, rad/s²)."""

    roll: float
    pitch: float
    yaw: float
    roll_rate: float
    pitch_rate: float
    yaw_rate: float
    roll_acc: float
    pitch_acc: float
    yaw_acc: float


OUTPUTS = ("torques", "rotor_thrusts")


class ControllerError(RunFailed):
    """A controller returned something that is not its output, or raised: the run stops."""

    def __init__(self, message: str, tick: int) -> None:
        super().__init__(message)
        self.tick = tick


# The controllers of the runs in progress, by the id in their parameter vector: object mode
# looks them up here (a compiled kernel cannot hold a Python object). An entry leaves with its
# controller (weakref.finalize), so long sweeps do not accumulate them.
_LIVE: dict[float, "PythonController"] = {}


def _step(cid: float, t: float, st) -> None:
    # st: the tick, then x (9), ref (9), and the four output slots the kernel copies out.
    ctl = _LIVE[cid]
    v = st.tolist()
    tick = int(v[0])
    try:
        # A stop raises inside the callback, which may take seconds; the KeyboardInterrupt ends
        # the loop at this tick, and ticks_done says how many came before it.
        with interrupts.at_once():
            res = ctl.callback(t, State._make(v[1:10]), Reference._make(v[10:19]))
    except Exception as exc:
        raise ControllerError(
            f"controller {ctl.name}: raised {type(exc).__name__}: {exc} at tick {tick} "
            f"(t = {t:.4f} s)",
            tick,
        ) from exc
    values = _floats(res, ctl.n_out)
    if values is None:
        what = "4 rotor thrusts in N" if ctl.n_out == 4 else "3 torques in N m (roll, pitch, yaw)"
        shown = repr(res)
        shown = shown if len(shown) <= 60 else shown[:57] + "..."
        raise ControllerError(
            f"controller {ctl.name}: returned {shown} at tick {tick} (t = {t:.4f} s); "
            f"expected {what}, finite",
            tick,
        )
    if ctl.n_out == 3:
        st[19], st[20], st[21] = values
    else:
        st[19], st[20], st[21], st[22] = ctl.wrench(values)


def _floats(res: Any, n: int) -> tuple[float, ...] | None:
    if isinstance(res, str | bytes):
        return None
    try:
        values = tuple(map(float, res))
    except (TypeError, ValueError):
        return None
    if len(values) != n:
        return None
    for v in values:
        if not math.isfinite(v):
            return None
    return values


@njit(from_numba=("objmode",))
def python_kernel(x, ref, prm, st, out):
    # The state and the reference travel in the controller's own state vector, so object mode
    # boxes one array, not three; the tick count and the time are kept here.
    cid, tick = prm[1], st[0]
    t = tick * prm[0]
    for k in range(9):
        st[1 + k] = x[k]
        st[10 + k] = ref[k]
    st[22] = math.nan
    with objmode():  # noqa: F821 (numba's, set when compiled: from_numba)
        _step(cid, t, st)
    st[0] = tick + 1.0
    # σ and α (out[3:9]) stay NaN: rows start NaN and a callback has neither. out[9], the total
    # thrust, stays NaN too unless the callback allocated itself.
    out[0], out[1], out[2] = st[19], st[20], st[21]
    if not math.isnan(st[22]):
        out[9] = st[22]


@dataclasses.dataclass(frozen=True)
class NoGains:
    """A callback function takes no gains."""

    def problems(self) -> list[tuple[str, str]]:
        return []


class PythonController(Controller):
    """Base of the classes :func:`python_controller` makes; ``target`` is the user's object."""

    kernel = python_kernel
    target: ClassVar[Any]
    source: ClassVar[str]
    n_out: ClassVar[int]  # 3 torques, or 4 rotor thrusts

    def __init__(
        self,
        control_period_s: float,
        inertia_kg_m2: tuple[float, float, float] = params.INERTIA_KG_M2,
        gains: Any = None,
    ) -> None:
        super().__init__(control_period_s, inertia_kg_m2, gains)
        if inspect.isclass(self.target):
            with interrupts.at_once():  # the user's code, which may take long
                self.callback: Callable[..., Any] = self.target(**dataclasses.asdict(self.gains))
        else:
            self.callback = self.target
        self._geometry = (0.0, 0.0, 0.0)  # arm (m), yaw coefficient (m), LAYOUT_CODES

    def bind_plant(self, arm_m: float, yaw_coefficient_m: float, frame: str) -> None:
        from ..plant.motors import LAYOUT_CODES

        self._geometry = (arm_m, yaw_coefficient_m, LAYOUT_CODES[frame])

    def reset(self, seed: int) -> None:
        reset = getattr(self.callback, "reset", None)
        if callable(reset):
            with interrupts.at_once():
                reset(seed)

    def wrench(self, f: tuple[float, ...]) -> tuple[float, float, float, float]:
        """(τ_roll, τ_pitch, τ_yaw, total thrust) of four rotor thrusts on this plant."""
        from ..plant.motors import wrench_of_layout

        arm, c, layout = self._geometry
        return wrench_of_layout(f[0], f[1], f[2], f[3], arm, c, layout)

    def parameter_vector(self) -> np.ndarray:
        key = float(id(self))  # exact: ids are below 2^53
        if key not in _LIVE:
            _LIVE[key] = self
            weakref.finalize(self, _LIVE.pop, key, None)
        return as_vector(self.control_period_s, key)

    def initial_state(self) -> np.ndarray:
        # The tick counter, then the exchange with the callback: x (9), ref (9), outputs (4).
        return np.zeros(23)

    @staticmethod
    def ticks_done(state: np.ndarray) -> int:
        """The ticks finished when an exception left the loop, read from the kernel's ``state``:
        the loop runs Python only in ``_step``, so the exception came from tick ``state[0]``
        (the count moves on once a callback returns), and every tick before it is whole."""
        return int(state[0])


def _gains_class(target: Any, name: str) -> type:
    if not inspect.isclass(target):
        return NoGains
    fields = []
    for p in inspect.signature(target).parameters.values():
        if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        default = p.default
        if isinstance(default, list):
            default = tuple(default)
        numbers = default if isinstance(default, tuple) else (default,)
        if not all(_fits_float(v) for v in numbers):
            raise InputError(
                f"{name}: parameter {p.name!r} needs a number or a list of numbers as its "
                "default, each within the float range (it becomes a gain of [controller.gains])"
            )
        value = tuple(float(v) for v in default) if isinstance(default, tuple) else float(default)
        fields.append((p.name, type(value), dataclasses.field(default=value)))
    ns = {"problems": lambda self: []}
    return dataclasses.make_dataclass(f"{target.__name__}Gains", fields, frozen=True, namespace=ns)


def _fits_float(v: Any) -> bool:
    # A bool is no gain; an integer past the float range has no float value (OverflowError).
    if isinstance(v, bool) or not isinstance(v, int | float):
        return False
    return isinstance(v, float) or number_problem(v) is None


def python_controller(target: Any, name: str, source: str) -> type[PythonController]:
    """A controller class around the callable ``target`` (a function, or a class of callables)."""
    output = getattr(target, "output", "torques")
    if output not in OUTPUTS:
        raise InputError(f"{name}: output must be one of {', '.join(OUTPUTS)}; got {output!r}")
    ns = {
        "name": name,
        "target": staticmethod(target),  # not bound as a method when it is a function
        "source": source,
        "n_out": 4 if output == "rotor_thrusts" else 3,
        "Gains": _gains_class(target, name),
        "__doc__": inspect.getdoc(target) or "",
    }
    return type(f"Python_{getattr(target, '__name__', 'callback')}", (PythonController,), ns)
