"""The battery: open-circuit voltage falling with the charge drawn, sagging with the current.

V = V0 - k_dis · used - R · I and I = I0 + k_I Σ T^1.5 (T per rotor, N; the electrical power of a
rotor grows as thrust^1.5 in momentum theory), each coefficient fitted by ``solo-sim calibrate``
from the log's BATT records (``Battery`` in ``config.py``). Off (``battery`` = None), the
voltage is the firmware's V_max throughout.
"""

from ..jit import njit
from .config import PlantConfig
from .layout import P_DT_P, PARAMS, STATE

P_BATTERY = PARAMS.claim("battery.on")
P_V0 = PARAMS.claim("battery.open_circuit_v")
P_R = PARAMS.claim("battery.internal_resistance_ohm")
P_KDIS = PARAMS.claim("battery.discharge_v_per_mah")
P_I_IDLE = PARAMS.claim("battery.current_idle_a")
P_K_CURRENT = PARAMS.claim("battery.current_coefficient_a_per_n1p5")
S_V = STATE.claim("battery.voltage_v")
S_I = STATE.claim("battery.current_a")
S_MAH = STATE.claim("battery.used_mah")


def pack(cfg: PlantConfig, thrust_hover_n: float, pp, ps) -> None:
    """The battery's parameters and its state at t = 0, hovering."""
    b = cfg.battery
    if b is None:
        ps[S_V] = cfg.motors.battery_v_max
        return
    pp[P_BATTERY] = 1.0
    pp[P_V0], pp[P_R], pp[P_KDIS] = (
        b.open_circuit_v,
        b.internal_resistance_ohm,
        b.discharge_v_per_mah,
    )
    pp[P_I_IDLE], pp[P_K_CURRENT] = b.current_idle_a, b.current_coefficient_a_per_n1p5
    ps[S_MAH] = b.used_mah
    current = b.current_idle_a + 4.0 * b.current_coefficient_a_per_n1p5 * thrust_hover_n**1.5
    ps[S_I] = current
    ps[S_V] = (
        b.open_circuit_v - b.discharge_v_per_mah * b.used_mah - b.internal_resistance_ohm * current
    )


@njit(cache=True)
def battery_step(pp, ps, thrust_32_sum: float) -> None:
    """One physics step of drain and sag, given Σ T^1.5 over the rotors (N^1.5)."""
    current = pp[P_I_IDLE] + pp[P_K_CURRENT] * thrust_32_sum
    ps[S_I] = current
    ps[S_MAH] += current * pp[P_DT_P] / 3.6
    ps[S_V] = pp[P_V0] - pp[P_KDIS] * ps[S_MAH] - pp[P_R] * current
