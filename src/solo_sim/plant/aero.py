"""Rotor drag and blade flapping: lumped models of the rotors' in-plane aerodynamics (RotorPy's
form), acting at the centre of mass, in the FRD body frame.

With v the velocity of the vehicle relative to the air in body axes and s the mean rotor speed
over its hover value (thrust ∝ speed², so s = mean √(T_i / T_hover)):

* rotor drag (the H-force): F = -k_d s (v_x, v_y, 0), linear in the airspeed in the rotor plane
  and opposing it (``rotor_drag_n_s_m``, fitted by ``solo-sim calibrate`` from the in-plane
  specific force in Loiter);
* blade flapping: the advancing blade flaps up, tilting the rotor discs away from the relative
  wind, so flying forward (v_x > 0) pitches the nose up and flying right (v_y > 0) rolls left:
  M = k_f s (-v_y, v_x, 0) (``flapping_n_m_s_m``, fitted by ``solo-sim calibrate`` from the
  moment the motors hold against it, ``calibration/flapping.py``);
* the air's rotation (Dryden's p_g, q_g, r_g, ``wind.py``): a roll or pitch rate of the air is a
  vertical air velocity varying across the rotors, w_i = p_g y_i - q_g x_i at rotor i, which
  changes each rotor's thrust by -k_w s w_i (k_w = -dT/dV_c at hover,
  ``rotor_thrust_per_inflow_n_s_m``), a moment k_w s Σy_i² (p_g, q_g) = 2 k_w s l² (p_g, q_g) for
  the X and + frames alike; a yaw rate of the air moves it past each rotor at r_g l, and each
  rotor's share of the drag, k_d / 4, turns that into a yaw moment k_d s l² r_g. Only the air's
  rotation is modelled here, not the same damping of the body's own rotation through still air,
  which the actuation fit's identified dynamics already contain.
"""

import math

from ..jit import njit
from .config import PlantConfig
from .layout import PARAMS

P_K_DRAG = PARAMS.claim("aero.rotor_drag_n_s_m")
P_K_FLAP = PARAMS.claim("aero.flapping_n_m_s_m")
P_K_GUST_PQ = PARAMS.claim("aero.gust_roll_pitch_n_m_s_rad")  # 2 k_w l²
P_K_GUST_R = PARAMS.claim("aero.gust_yaw_n_m_s_rad")  # k_d l²


def gust_span_m(frame: str, arm_m: float) -> float:
    """b of the rotational gusts, m: the distance between a left and a right rotor's centres
    (l √2 on the X frame, 2 l on the + frame)."""
    return arm_m * (math.sqrt(2.0) if frame == "x" else 2.0)


def pack(cfg: PlantConfig, arm_m: float, pp) -> None:
    pp[P_K_DRAG], pp[P_K_FLAP] = cfg.rotor_drag_n_s_m, cfg.flapping_n_m_s_m
    pp[P_K_GUST_PQ] = 2.0 * cfg.rotor_thrust_per_inflow_n_s_m * arm_m**2
    pp[P_K_GUST_R] = cfg.rotor_drag_n_s_m * arm_m**2


@njit(cache=True)
def drag_force(k_drag, speed_ratio, vx, vy) -> tuple[float, float, float]:
    """Rotor drag force (N, FRD) at body airspeed (vx, vy) m/s."""
    return -k_drag * speed_ratio * vx, -k_drag * speed_ratio * vy, 0.0


@njit(cache=True)
def flapping_moment(k_flap, speed_ratio, vx, vy) -> tuple[float, float, float]:
    """Blade-flapping moment (N m, FRD) at body airspeed (vx, vy) m/s."""
    return -k_flap * speed_ratio * vy, k_flap * speed_ratio * vx, 0.0


@njit(cache=True)
def gust_moment(k_pq, k_r, speed_ratio, p_g, q_g, r_g) -> tuple[float, float, float]:
    """Moment (N m, FRD) of the air's rotation (p_g, q_g, r_g) rad/s in body axes."""
    return k_pq * speed_ratio * p_g, k_pq * speed_ratio * q_g, k_r * speed_ratio * r_g
