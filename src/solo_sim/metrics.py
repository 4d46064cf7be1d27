"""Step-response and control metrics, computed from a Trace.

Definitions (python-control's names; thresholds fixed here and in the README):

* the *step* of an axis is its last reference change, from r0 to r1 at time t0; the step
  metrics look at [t0, end of run] and are ``None`` for an axis without a step;
* ``rise_time_s``: from the first time the response covers 10 % of r1 - r0 to the first time it
  covers 90 % (relative to the commanded step, not to the final measured value);
* ``settling_time_s``: time after t0 from which |y - r1| stays within 2 % of |r1 - r0| to the
  end of the run; ``None`` when the last sample is still outside the band (never settled);
* ``overshoot_pct``: the largest excursion beyond r1, in the step's direction, in % of |r1 - r0|;
* ``steady_state_error_rad``: the mean of y - r over the last 0.5 s of the run;
* ``iae_rad_s``: ∫|e| dt over the whole run; ``rms_after_settling_rad``: RMS of e from the
  settling time on (``None`` if not settled);
* ``control_effort_n2m2s``: ∫ τ² dt; ``torque_tv_n_m``: Σ|τ_k+1 - τ_k|, the total variation of
  the torque command, a chattering index (a smooth 2 N m step contributes 2 N m);
* ``alpha_min``/``alpha_max`` (N m): the switching gain's range (NaN-free controllers only);
* ``saturation_fraction``: ticks in which a rotor was clamped to [0, F_max] (``rotor`` mode);
  ``out_of_range_fraction``: ticks in which the mixer asked any rotor for thrust outside
  [0, F_max], whether or not it was clamped (in ``ideal`` mode it is delivered anyway).
* On the firmware's mixer (the ``solo`` plant) the PWMs are within their range by construction,
  so nothing is clamped after it and no command is out of range; instead ``saturation_fraction``
  counts the ticks in which a limit of the firmware acted (the rate controller's output clamp,
  the throttle range, yaw cut to its headroom, roll, pitch and yaw scaled down to fit the PWM
  range: the torques or thrust delivered are not those commanded), ``pwm_floor_fraction`` and
  ``pwm_top_fraction`` the ticks with a motor at its lowest PWM (no thrust) or its highest
  (``MOT_THST_MAX``), and ``rotor_max_thrust_n`` is the top PWM's thrust at the run's highest
  battery voltage, F_ref lift(V / V_max), the most a rotor could give in that run.

e = y - r, with the yaw error wrapped to (-π, π].
"""

import math
from typing import Any

import numpy as np

from .plant.config import FirmwareMotors
from .plant.motors import thrust_from_pwm
from .trace import AXES, Trace

SETTLING_BAND = 0.02
# A PWM within this of a limit is at it: the firmware clamps to the limit's exact value, and
# the limit here is computed as the firmware's stage does.
PWM_TOLERANCE_US = 1e-6
RISE_LOW, RISE_HIGH = 0.1, 0.9
STEADY_WINDOW_S = 0.5


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def axis_error(trace: Trace, axis: str) -> np.ndarray:
    e = trace[axis] - trace[f"{axis}_ref"]
    return _wrap(e) if axis == "yaw" else e


def _opt(v: float | None) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)


def step_metrics(t: np.ndarray, y: np.ndarray, ref: np.ndarray) -> dict[str, float | None]:
    """Rise, settling and overshoot of the last reference change in ``ref``."""
    changes = np.flatnonzero(np.diff(ref) != 0.0)
    none = {"rise_time_s": None, "settling_time_s": None, "overshoot_pct": None,
            "step_time_s": None, "rms_after_settling_rad": None}  # fmt: skip
    if changes.size == 0:
        return none
    k0 = int(changes[-1]) + 1
    r0, r1, t0 = ref[k0 - 1], ref[k0], t[k0]
    span = r1 - r0
    frac = (y[k0:] - r0) / span
    tw = t[k0:]
    hit_low, hit_high = np.flatnonzero(frac >= RISE_LOW), np.flatnonzero(frac >= RISE_HIGH)
    rise = tw[hit_high[0]] - tw[hit_low[0]] if hit_high.size and hit_low.size else None
    outside = np.flatnonzero(np.abs(y[k0:] - r1) > SETTLING_BAND * abs(span))
    if outside.size == 0:
        k_settle = 0
    elif outside[-1] == frac.size - 1:
        k_settle = None
    else:
        k_settle = int(outside[-1]) + 1
    settle = None if k_settle is None else tw[k_settle] - t0
    rms = None
    if k_settle is not None:
        err = y[k0 + k_settle :] - r1
        rms = float(np.sqrt(np.mean(err**2)))
    return {
        "step_time_s": float(t0),
        "rise_time_s": _opt(rise),
        "settling_time_s": _opt(settle),
        "overshoot_pct": float(max(0.0, frac.max() - 1.0) * 100.0),
        "rms_after_settling_rad": rms,
    }


# A diverged run's torques can be near the float limit (a callback returning 1e300): their
# squares and sums overflow to inf, which is the metric's true value, not a fault to warn of.
@np.errstate(over="ignore", invalid="ignore")
def compute_metrics(
    trace: Trace, rotor_max_thrust_n: float, firmware: FirmwareMotors | None = None
) -> dict[str, Any]:
    """All metrics of a run, as plain JSON-ready values (None where a run of no ticks, one
    stopped at its first by its controller, has nothing to measure). ``firmware``: the motors of
    a plant with the firmware's mixer, whose limits are counted as the module says."""
    if len(trace) == 0:
        keys = [k for _, k, _, _ in _TABLE_ROWS] + ["step_time_s"]
        return {
            "axes": {a: dict.fromkeys(keys) for a in AXES},
            "saturation_fraction": 0.0, "out_of_range_fraction": 0.0,
            "rotor_cmd_min_n": None, "rotor_cmd_max_n": None,
            "rotor_max_thrust_n": float(rotor_max_thrust_n), "simulated_s": 0.0,
            **({} if firmware is None else {"pwm_floor_fraction": 0.0, "pwm_top_fraction": 0.0}),
        }  # fmt: skip
    t = trace["t_s"]
    dt = 1.0 / trace.control_rate_hz
    n_tail = max(1, min(len(trace), round(STEADY_WINDOW_S / dt)))
    axes: dict[str, dict[str, Any]] = {}
    for axis in AXES:
        e = axis_error(trace, axis)
        # The yaw response is unwrapped around the reference so a step across ±π is measured.
        y = trace[f"{axis}_ref"] + e
        tau = trace[f"tau_{axis}"]
        alpha = trace[f"alpha_{axis}"]
        m = step_metrics(t, y, trace[f"{axis}_ref"])
        m.update(
            steady_state_error_rad=float(np.mean(e[-n_tail:])),
            iae_rad_s=float(np.sum(np.abs(e)) * dt),
            control_effort_n2m2s=float(np.sum(tau**2) * dt),
            torque_tv_n_m=float(np.sum(np.abs(np.diff(tau)))),
            alpha_min=_opt(float(np.nanmin(alpha))) if np.isfinite(alpha).any() else None,
            alpha_max=_opt(float(np.nanmax(alpha))) if np.isfinite(alpha).any() else None,
        )
        axes[axis] = m
    out: dict[str, Any] = {}
    if firmware is not None:
        rotor_max_thrust_n, out = _firmware_limits(trace, firmware)
    cmd = np.stack([trace[f"rotor_cmd{i}"] for i in range(1, 5)], axis=1)
    out_of_range = np.any((cmd < 0.0) | (cmd > rotor_max_thrust_n), axis=1)
    return {
        "axes": axes,
        "saturation_fraction": float(np.mean(trace["saturated"])),
        "out_of_range_fraction": float(np.mean(out_of_range)),
        "rotor_cmd_min_n": float(cmd.min()),
        "rotor_cmd_max_n": float(cmd.max()),
        "rotor_max_thrust_n": float(rotor_max_thrust_n),
        **out,
        "simulated_s": float(len(trace) * dt),
    }


def _firmware_limits(trace: Trace, m: FirmwareMotors) -> tuple[float, dict[str, float]]:
    """The top PWM's thrust at the run's highest battery voltage, and the fractions of ticks with
    a motor at the lowest or the highest PWM the firmware writes."""
    top_us = (m.pwm_max_us - m.pwm_min_us) * m.thrust_max_fraction + m.pwm_min_us  # as _curve
    pwm = np.stack([trace[f"rotor_pwm{i}"] for i in range(1, 5)], axis=1)
    # A plant without a battery model holds V_max.
    v = trace["battery_v"]
    v_top = float(np.max(v)) if np.isfinite(v).all() else m.battery_v_max
    f_top = thrust_from_pwm.python(
        top_us,
        v_top,
        m.pwm_min_us,
        m.pwm_max_us,
        m.thrust_expo,
        m.thrust_max_fraction,
        m.battery_v_max,
        m.ref_thrust_n,
    )
    return float(f_top), {
        "pwm_floor_fraction": float(np.mean(np.any(pwm <= m.pwm_min_us + PWM_TOLERANCE_US, 1))),
        "pwm_top_fraction": float(np.mean(np.any(pwm >= top_us - PWM_TOLERANCE_US, 1))),
    }


_TABLE_ROWS = (
    ("rise time (s)", "rise_time_s", "{:.3f}", 1.0),
    ("settling time 2% (s)", "settling_time_s", "{:.3f}", 1.0),
    ("overshoot (%)", "overshoot_pct", "{:.2f}", 1.0),
    ("steady-state error (deg)", "steady_state_error_rad", "{:+.3f}", 180.0 / math.pi),
    ("IAE (deg s)", "iae_rad_s", "{:.3f}", 180.0 / math.pi),
    ("RMS after settling (deg)", "rms_after_settling_rad", "{:.4f}", 180.0 / math.pi),
    ("control effort (N^2 m^2 s)", "control_effort_n2m2s", "{:.4f}", 1.0),
    ("torque TV (N m)", "torque_tv_n_m", "{:.1f}", 1.0),
    ("alpha min (N m)", "alpha_min", "{:.4f}", 1.0),
    ("alpha max (N m)", "alpha_max", "{:.4f}", 1.0),
)


def format_table(metrics: dict[str, Any]) -> str:
    """The metrics as a fixed-width text table (degrees at this edge, said so in the labels)."""
    width = max(len(r[0]) for r in _TABLE_ROWS)
    lines = [f"{'metric':<{width}}  " + "".join(f"{a:>12}" for a in AXES)]
    for label, key, fmt, scale in _TABLE_ROWS:
        cells = []
        for axis in AXES:
            v = metrics["axes"][axis][key]
            cells.append(f"{'-' if v is None else fmt.format(v * scale):>12}")
        lines.append(f"{label:<{width}}  " + "".join(cells))
    if metrics["rotor_cmd_min_n"] is None:
        return "\n".join(lines)
    commands = f"{metrics['rotor_cmd_min_n']:.2f} to {metrics['rotor_cmd_max_n']:.2f} N"
    if "pwm_floor_fraction" in metrics:
        lines += [
            f"firmware limits cut the commanded torques or thrust in "
            f"{metrics['saturation_fraction'] * 100:.1f} % of ticks",
            f"motors at the lowest PWM (0 N) in {metrics['pwm_floor_fraction'] * 100:.1f} % of "
            f"ticks, at the highest (at most {metrics['rotor_max_thrust_n']:.2f} N) in "
            f"{metrics['pwm_top_fraction'] * 100:.1f} %; commands {commands}",
        ]
    else:
        lines.append(
            f"rotors clamped to [0, {metrics['rotor_max_thrust_n']:.2f}] N (rotor actuation) in "
            f"{metrics['saturation_fraction'] * 100:.1f} % of ticks; commands outside it in "
            f"{metrics['out_of_range_fraction'] * 100:.1f} % (range {commands})"
        )
    return "\n".join(lines)
