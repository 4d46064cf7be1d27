"""The firmware's own estimate of the battery's resting voltage, for its voltage compensation.

The battery compensation of the log's firmware (3drobotics/ardupilot-solo at ae3192b8,
``libraries/AP_Motors/AP_Motors_Class.cpp``) does not know the battery's internal resistance: it
estimates it. ``AP_Motors::update_battery_resistance`` keeps the voltage and current last seen
with the throttle at zero (the resting pair, here the battery before takeoff: open-circuit
voltage less the sag at the idle current) and, while the current is more than twice the resting
current, for its first 400 updates (1 s at the 400 Hz loop) with the throttle at or above
hover, moves its resistance 0.05 of the way to (V_rest - V) / (I - I_rest) per update; below
hover it sets it to that ratio outright. ``update_lift_max_from_batt_voltage`` then compensates
for V + I R_est, not for the plant's true open-circuit voltage.

Simplifications: the firmware's throttle-at-or-above-hover test (``servo_out >= _hover_out``,
THR_MID) is read as the commanded thrust at or above the hover thrust m g; the firmware's
voltage and current are the battery monitor's 10 Hz readings, here the plant's own at every
tick; the rates of the firmware's 400 Hz loop are kept per second at other control rates.
"""

from ..jit import njit
from .battery import S_I, S_V
from .config import PlantConfig
from .layout import P_DT_C, PARAMS, STATE

FIRMWARE_DT_S = 0.0025  # the Solo's 400 Hz loop, which calls AP_Motors::output
FIRMWARE_GAIN = 0.05  # per update: "filter reaches 90% in 1/4 the test time"
FIRMWARE_UPDATES = 400  # _batt_timer's limit

P_GAIN = PARAMS.claim("resting_voltage.gain_per_tick")
P_UPDATES = PARAMS.claim("resting_voltage.learning_ticks")
P_HOVER_THRUST = PARAMS.claim("resting_voltage.hover_thrust_n")
S_R = STATE.claim("resting_voltage.resistance_ohm")
S_V_REST = STATE.claim("resting_voltage.resting_v")
S_I_REST = STATE.claim("resting_voltage.resting_a")
S_TICKS = STATE.claim("resting_voltage.learning_ticks_used")


def pack(cfg: PlantConfig, thrust_hover_n: float, pp, ps) -> None:
    """The estimator's constants, and its state at t = 0 (after the battery's ``pack``): just
    taken off, resistance not yet learnt (the firmware's 0), the resting pair the battery's on
    the ground."""
    dt_c = pp[P_DT_C]
    pp[P_GAIN] = 1.0 - (1.0 - FIRMWARE_GAIN) ** (dt_c / FIRMWARE_DT_S)
    pp[P_UPDATES] = round(FIRMWARE_UPDATES * FIRMWARE_DT_S / dt_c)
    pp[P_HOVER_THRUST] = 4.0 * thrust_hover_n
    b = cfg.battery
    if b is None:
        ps[S_V_REST], ps[S_I_REST] = ps[S_V], ps[S_I]
    else:
        ps[S_I_REST] = b.current_idle_a
        ps[S_V_REST] = (b.open_circuit_v - b.discharge_v_per_mah * b.used_mah
                        - b.internal_resistance_ohm * b.current_idle_a)  # fmt: skip
    ps[S_R], ps[S_TICKS] = 0.0, 0.0


def learnt_voltage(ps) -> float:
    """V + I R_est with R_est the ratio the estimator settles on from the state in ``ps`` (the
    start of the firmware's voltage filter: the estimator settles within 0.1 s, the 0.5 Hz
    filter would take seconds the real vehicle had spent in the air)."""
    v, i = ps[S_V], ps[S_I]
    if 2.0 * ps[S_I_REST] < i:
        return v + i * (ps[S_V_REST] - v) / (i - ps[S_I_REST])
    return v + i * ps[S_R]


@njit(cache=True)
def resting_voltage(pp, ps, thrust_n: float) -> float:
    """One update of ``update_battery_resistance``; returns the firmware's resting-voltage
    estimate V + I R_est (V) for ``update_lift_max_from_batt_voltage``."""
    v, i = ps[S_V], ps[S_I]
    if ps[S_TICKS] < pp[P_UPDATES] and 2.0 * ps[S_I_REST] < i:
        ratio = (ps[S_V_REST] - v) / (i - ps[S_I_REST])
        if thrust_n >= pp[P_HOVER_THRUST]:
            ps[S_R] += pp[P_GAIN] * (ratio - ps[S_R])
            ps[S_TICKS] += 1.0
        else:
            ps[S_R] = ratio
    return v + i * ps[S_R]
