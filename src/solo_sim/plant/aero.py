"""Rotor drag and blade flapping: lumped models of the rotors' in-plane aerodynamics (RotorPy's
form), acting at the centre of mass, in the FRD body frame.

With v the velocity of the vehicle relative to the air in body axes and s the mean rotor speed
over its hover value (thrust ∝ speed², so s = mean √(T_i / T_hover)):

* rotor drag (the H-force): F = -k_d s (v_x, v_y, 0), linear in the airspeed in the rotor plane
  and opposing it (``rotor_drag_n_s_m``, fitted by ``solo-sim calibrate`` from the in-plane
  specific force in Loiter);
* blade flapping: the advancing blade flaps up, tilting the rotor discs away from the relative
  wind, so flying forward (v_x > 0) pitches the nose up and flying right (v_y > 0) rolls left:
  M = k_f s (-v_y, v_x, 0) (``flapping_n_m_s_m``, assumed: the log cannot determine it).
"""

from ..jit import njit
from .config import PlantConfig
from .layout import PARAMS

P_K_DRAG = PARAMS.claim("aero.rotor_drag_n_s_m")
P_K_FLAP = PARAMS.claim("aero.flapping_n_m_s_m")


def pack(cfg: PlantConfig, pp) -> None:
    pp[P_K_DRAG], pp[P_K_FLAP] = cfg.rotor_drag_n_s_m, cfg.flapping_n_m_s_m


@njit(cache=True)
def drag_force(k_drag, speed_ratio, vx, vy) -> tuple[float, float, float]:
    """Rotor drag force (N, FRD) at body airspeed (vx, vy) m/s."""
    return -k_drag * speed_ratio * vx, -k_drag * speed_ratio * vy, 0.0


@njit(cache=True)
def flapping_moment(k_flap, speed_ratio, vx, vy) -> tuple[float, float, float]:
    """Blade-flapping moment (N m, FRD) at body airspeed (vx, vy) m/s."""
    return -k_flap * speed_ratio * vy, k_flap * speed_ratio * vx, 0.0
