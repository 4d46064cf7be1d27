"""The rate response on an ArduCopter 4.x log: thrust slope and lag per axis, output error in
closed loop through 4.x's rate PID and mixer.

The same fit as 3.3's (``rate_response.py``: its Levenberg-Marquardt, block jackknife and
checks, ``fit_rate_response``), with 4.x's firmware in the loop in place of 3.3's:

* the rate PID, ``AC_PID::update_all`` (libraries/AC_PID/AC_PID.cpp) as
  ``AC_AttitudeControl_Multi::rate_controller_run_dt`` calls it per axis at the 400 Hz loop, in
  rad/s: the target low-passed at FLTT, the error at FLTE, the error's derivative at FLTD
  (first order, ``calc_lowpass_alpha_dt``; 0 Hz: unfiltered), P and I on the filtered error, I
  clamped to ±IMAX, output P + D + I, plus FF x the filtered target (``get_ff``, the motors'
  ``_roll_in_ff``). The solo's SMAX, PDMX, D_FF and notch filters are 0 (off) and refused
  otherwise (:func:`pid_vector_4x`); the integrator's freeze at a mixer limit is not modelled
  (the log's ACRO windows never reach one: the fit's quality says how often);
* the mixer, ``mixer4x.py`` (output_armed_stabilizing, the compensation gain 1 / (lift_max x
  air density ratio), the thrust curve, MOT_SPIN_MIN/MAX, the PWM);
* the plant's side as 3.3's fit has it: ``plant/motors.py``'s ``thrust_from_pwm`` at the logged
  voltage and the frame's torques (``wrench_of_layout``: X, or ArduCopter's + from FRAME_TYPE
  0), over the airframe's inertia (Table 1's unless calibrate is told otherwise; u, rad/s²:
  what the thrust model alone would accelerate the body by), each axis lagged with its own τ
  and scaled by its thrust slope s, ω̇ = s (lag_τ(u) - u_trim), on yaw with the rotors'
  spin-up reaction (:func:`spin_up_lead_s`); the body rate through the gyro's
  ``INS_GYRO_FILTER`` Butterworth and back into the PID.

Its inputs: RATE's targets (RDes/PDes/YDes, deg/s; each used a loop after its record's time,
see ``Segment4x.of``) and throttle (AOut), at up to 50 Hz, interpolated to the loop; MOTB's
ThrAvMx, ThLimit, LiftMax and BatVolt (10 Hz); BARO's altitude above sea level (the air density
ratio). The measurement: the rate loop's gyro (IMU instance 0, 50 Hz snapshots). The trim: the
integrator starts at the window's mean logged output (RATE.ROut/POut/YOut) and u_trim is the
thrust model's acceleration at those outputs, so the constant moment they balance is -s u_trim
and the loop starts settled (3.3's fit's reasoning).

Why closed loop and not the logged outputs driving the plant open loop: the outputs answer the
turbulence's moments (the PID feeds the gyro back), so regressing the rate's change on them is
biased towards zero. On the committed SITL log, equation error in 0.2 s shots from the measured
rate gave the roll slope 0.31 against the plant's 0.379 on its own burst and 0.018 in Loiter
(docs/sitl.md); the closed loop's input is the rate target, which the turbulence reaches only
through the attitude controller.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..jit import njit
from ..params import GRAVITY_M_S2
from ..plant.imu import biquad_coefficients, biquad_prime, biquad_step
from ..plant.motors import LAYOUT_CODES, thrust_from_pwm, wrench_of_layout
from .airframe import Airframe
from .entries import Calibration, Entry
from .frame import frame_of
from .mixer4x import FACTORS_4X, air_density_ratio, compensation_gain, mix_4x
from .rate_response import (
    AXES,
    GYRO,
    LOOP_HZ,
    SERVO,
    TARGET,
    RateFit,
    fit_rate_response,
    lag_alphas,
)
from .signals import RATE_IMU, _interp, _volt
from .thrust import ThrustModel
from .windows import Records, Window, Windows, fit_samples

DEG_PER_RAD = 180.0 / np.pi  # 4.x logs RATE's rates in deg/s
SOLO = Airframe()  # Table 1's, unless calibrate's --mass, --arm, --inertia say otherwise
PID_AXES = ("RLL", "PIT", "YAW")
# The AC_PID terms modelled (per axis, ATC_RAT_<axis>_<term>) and those that must be 0.
PID_TERMS = ("P", "I", "D", "IMAX", "FLTT", "FLTE", "FLTD", "FF")
PID_OFF = ("SMAX", "PDMX", "D_FF", "NTF", "NEF")
N_PID = len(PID_TERMS)
# The mixer's inputs per tick in ``Segment4x.mixer_in``' columns.
M_THROTTLE, M_AVG_MAX, M_THR_MAX, M_GAIN, M_LIFT, M_BATT, M_VOLT = range(7)


@njit(cache=True)
def _alpha_dt(dt, hz) -> float:
    """``calc_lowpass_alpha_dt``: a first-order low pass's alpha; 1 (no filter) at 0 Hz."""
    if hz <= 0.0:
        return 1.0
    rc = 1.0 / (2.0 * np.pi * hz)
    return min(max(dt / (dt + rc), 0.0), 1.0)


@njit(cache=True)
def _accel(out, mixer_in, n, k, mix, factors, pwm, thrust, accel) -> float:
    """The three outputs (±1) at tick ``n`` through 4.x's mixer and the thrust model to the
    three accelerations (rad/s²) in ``accel``; returns ``mix_4x``'s limit flag. ``k``: (pwm_min,
    pwm_max, expo, s_max, v_max, F_ref, arm, c, Ixx, Iyy, Izz, layout code) of the plant's
    thrust model and frame (``plant.motors.LAYOUT_CODES``), ``mix``: (expo, spin_min, spin_max,
    pwm_min, pwm_max, yaw headroom µs) of the firmware's mixer, ``factors`` its frame's
    (``mixer4x.FACTORS_4X``)."""
    m = mixer_in
    limited = mix_4x(out[0], out[1], out[2], m[n, M_THROTTLE], m[n, M_AVG_MAX], m[n, M_THR_MAX],
                     m[n, M_GAIN], m[n, M_LIFT], m[n, M_BATT], mix[0], mix[1], mix[2], mix[3],
                     mix[4], mix[5], factors, pwm)  # fmt: skip
    for j in range(4):
        thrust[j] = thrust_from_pwm(pwm[j], m[n, M_VOLT], k[0], k[1], k[2], k[3], k[4], k[5])
    t_r, t_p, t_y, _ = wrench_of_layout(thrust[0], thrust[1], thrust[2], thrust[3], k[6], k[7],
                                        k[11])  # fmt: skip
    accel[0], accel[1], accel[2] = t_r / k[8], t_p / k[9], t_y / k[10]
    return limited


@njit(cache=True)
def _simulate_4x(targets, mixer_in, trim_out, trim_accel, k, mix, factors, pid, dt, b, alpha,
                 omega0, k_gyro, yaw_lead_s, gyro_out, servo_out) -> None:  # fmt: skip
    """The closed rate loop per 400 Hz tick (the module's docstring); ``pid`` (3, N_PID) the
    PID_TERMS per axis; ``yaw_lead_s`` (s) adds that lead to the yaw mode's lagged torque
    (:func:`simulate_4x`). Fills ``gyro_out`` and ``servo_out`` (n, 3): the filtered gyro the
    PID reads at each tick and the output (±1) it writes, which reaches the motors the next
    tick."""
    z = np.zeros(6)
    target_f = np.zeros(3)
    error_f = np.zeros(3)
    deriv = np.zeros(3)
    integ = trim_out.copy()
    omega = omega0.copy()
    lag = trim_accel.copy()
    applied = trim_accel.copy()
    out = np.zeros(3)
    pwm = np.zeros(4)
    thrust = np.zeros(4)
    for i in range(3):
        biquad_prime(omega0[i], k_gyro, z, 2 * i)
    for n in range(targets.shape[0]):
        for i in range(3):
            g = biquad_step(omega[i], k_gyro, z, 2 * i)
            gyro_out[n, i] = g
            p = pid[i]
            if n == 0:  # the filters' reset: the first target and error as they are
                target_f[i] = targets[n, i]
                error_f[i] = target_f[i] - g
            else:
                target_f[i] += _alpha_dt(dt, p[4]) * (targets[n, i] - target_f[i])
                last = error_f[i]
                error_f[i] += _alpha_dt(dt, p[5]) * (target_f[i] - g - error_f[i])
                deriv[i] += _alpha_dt(dt, p[6]) * ((error_f[i] - last) / dt - deriv[i])
            integ[i] = min(max(integ[i] + error_f[i] * p[1] * dt, -p[3]), p[3])
            out[i] = p[0] * error_f[i] + p[2] * deriv[i] + integ[i] + p[7] * target_f[i]
            servo_out[n, i] = out[i]
        for i in range(3):
            new = lag[i] + alpha[i] * (applied[i] - lag[i])
            lead = yaw_lead_s * (new - lag[i]) / dt if i == 2 else 0.0
            omega[i] += dt * b[i] * (0.5 * (lag[i] + new) - trim_accel[i] + lead)
            lag[i] = new
        _accel(out, mixer_in, n, k, mix, factors, pwm, thrust, applied)


@dataclass(frozen=True)
class Segment4x:
    """One fit window's inputs on the 400 Hz grid, its measurements and the mixer's constants
    (the attributes ``fit_rate_response`` reads are 3.3's ``Segment``'s)."""

    window: Window
    t0: float
    targets: np.ndarray  # (n, 3) rad/s, body-rate targets
    mixer_in: np.ndarray  # (n, 7) the mixer's inputs per tick (M_* columns; volts in M_VOLT)
    trim_out: np.ndarray  # (3,) the window's mean logged output (±1)
    trim_accel: np.ndarray  # (3,) rad/s², the thrust model's acceleration at trim_out
    k: np.ndarray  # (12,) the thrust model, the airframe's arm, c, inertia, frame (``_accel``)
    mix: np.ndarray  # (6,) the firmware mixer's constants (``_accel``)
    factors: np.ndarray  # (12,) the firmware mixer's roll, pitch, yaw factors (``_accel``)
    limited: float  # fraction of ticks where a mixer limit acted on the logged outputs
    omega0: np.ndarray  # (3,) rad/s, the gyro at t0
    t_gyro: np.ndarray  # (m,) s
    gyro: np.ndarray  # (m, 3) rad/s
    t_rate: np.ndarray  # (j,) s, RATE's times
    rate: np.ndarray  # (j, 3) rad/s, RATE R/P/Y
    servo: np.ndarray  # (j, 3) RATE ROut/POut/YOut (±1)

    @classmethod
    def of(
        cls,
        records: Records,
        window: Window,
        windows: Windows,
        params: Mapping[str, float],
        f_ref_n: float,
        frame: Airframe = SOLO,
    ) -> Segment4x:
        """``window`` one of ``windows.fit``; ``params`` the log's PARMs in 4.x's names (and
        3.3's, ``compat.params_as_33``), ``f_ref_n`` the thrust fit's F_ref (N), ``frame`` the
        arm, yaw coefficient and inertia the torques are turned into accelerations with."""
        return cls.from_samples(fit_samples(records, window, windows), window, params, f_ref_n,
                                frame)  # fmt: skip

    @classmethod
    def from_samples(
        cls,
        seg: Mapping[str, Mapping[str, np.ndarray]],
        window: Window,
        params: Mapping[str, float],
        f_ref_n: float,
        frame: Airframe = SOLO,
        model: ThrustModel | None = None,
        plant_frame: str | None = None,
    ) -> Segment4x:
        """:meth:`of` on samples already selected: a fit window's (``windows.fit_samples``),
        or a held-out window's for validation only (``windows.validation_samples``). The
        plant's side is the log's thrust model (its PARMs) and frame unless ``model`` and
        ``plant_frame`` (``"x"`` or ``"plus"``) say otherwise: a twin's own, in validation."""
        rt, g = seg["RATE"], seg[RATE_IMU]
        t0 = float(max(rt["t_s"][0], g["t_s"][0]))
        t1 = float(min(rt["t_s"][-1], g["t_s"][-1]))
        grid = t0 + np.arange(int((t1 - t0) * LOOP_HZ) + 1) / LOOP_HZ
        # A RATE record's target is the one the PID uses a loop later: Copter's fast tasks
        # (Copter.cpp) run the rate controller, then the motors, then update_flight_mode (the
        # attitude controller's new target), and loop_rate_logging logs that new target with
        # this loop's gyro and output.
        t_used = rt["t_s"] + 1.0 / LOOP_HZ
        targets = np.stack([np.interp(grid, t_used, rt[c]) for c in TARGET], -1) / DEG_PER_RAD
        lift = _interp(seg, "MOTB", "LiftMax", grid)
        mixer_in = np.empty((len(grid), 7))
        mixer_in[:, M_THROTTLE] = np.interp(grid, rt["t_s"], rt["AOut"])
        mixer_in[:, M_AVG_MAX] = _interp(seg, "MOTB", "ThrAvMx", grid)
        mixer_in[:, M_THR_MAX] = _interp(seg, "MOTB", "ThLimit", grid)
        rho = air_density_ratio(_interp(seg, "BARO", "AltAMSL", grid))
        mixer_in[:, M_GAIN] = compensation_gain(lift, rho)
        mixer_in[:, M_LIFT] = lift
        mixer_in[:, M_BATT] = _interp(seg, "MOTB", "BatVolt", grid)  # filtered V / V_max
        mixer_in[:, M_VOLT] = _volt(seg, grid)
        m = model or ThrustModel.from_params(params)
        log_frame = frame_of(params, "log")
        layout = LAYOUT_CODES["x" if (plant_frame or log_frame) == "x" else "arducopter_plus"]
        k = np.array([m.pwm_min_us, m.pwm_max_us, m.expo, m.s_max, m.v_max, f_ref_n,
                      frame.arm_m, frame.yaw_coefficient_m, *frame.inertia_kg_m2,
                      layout])  # fmt: skip
        factors = FACTORS_4X[log_frame]  # the firmware mixes for the log's own frame
        mix = np.array([params["MOT_THST_EXPO"], params["MOT_SPIN_MIN"], params["MOT_SPIN_MAX"],
                        params["MOT_PWM_MIN"], params["MOT_PWM_MAX"],
                        params["MOT_YAW_HEADROOM"]])  # fmt: skip
        servo = np.stack([rt[c] for c in SERVO], -1)
        logged = np.stack([np.interp(grid, rt["t_s"], servo[:, a]) for a in range(3)], -1)
        accel, limited = model_acceleration(logged, mixer_in, k, mix, factors)
        keep = (g["t_s"] >= t0) & (g["t_s"] <= grid[-1])
        gyro = np.stack([g[c] for c in GYRO], -1)
        return cls(
            window,
            t0,
            targets,
            mixer_in,
            servo.mean(0),
            accel.mean(0),
            k,
            mix,
            factors,
            float(limited.mean()),
            np.array([np.interp(t0, g["t_s"], gyro[:, a]) for a in range(3)]),
            g["t_s"][keep],
            gyro[keep],
            rt["t_s"],
            np.stack([rt[c] for c in ("R", "P", "Y")], -1) / DEG_PER_RAD,
            servo,
        )


@njit(cache=True)
def _open_loop(outputs, mixer_in, k, mix, factors, accel_out, limited_out) -> None:
    pwm = np.zeros(4)
    thrust = np.zeros(4)
    a = np.zeros(3)
    for n in range(outputs.shape[0]):
        limited_out[n] = _accel(outputs[n], mixer_in, n, k, mix, factors, pwm, thrust, a)
        accel_out[n] = a


def model_acceleration(
    outputs: np.ndarray, mixer_in: np.ndarray, k: np.ndarray, mix: np.ndarray,
    factors: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(n, 3) rad/s²: the outputs (n, 3, ±1) through 4.x's mixer and the thrust model; and
    (n,) 1 where a mixer limit acted."""
    accel, limited = np.empty((len(outputs), 3)), np.empty(len(outputs))
    _open_loop(np.ascontiguousarray(outputs, float), mixer_in, k, mix, factors, accel, limited)
    return accel, limited


def simulate_4x(
    seg: Segment4x, prm: np.ndarray, gyro_hz: float, b, tau, yaw_lead_s: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Filtered gyro (n, 3) and output (n, 3) on ``seg``'s 400 Hz grid; ``prm`` (3, N_PID).

    ``yaw_lead_s``: the rotors' spin-up reaction on yaw as a lead on the yaw mode's torque
    (:func:`spin_up_lead_s`; 0: none)."""
    n = len(seg.targets)
    gyro, servo = np.empty((n, 3)), np.empty((n, 3))
    alpha = lag_alphas(tau)
    k = biquad_coefficients(gyro_hz, LOOP_HZ)
    _simulate_4x(seg.targets, seg.mixer_in, seg.trim_out, seg.trim_accel, seg.k, seg.mix,
                 seg.factors, prm, 1.0 / LOOP_HZ, np.asarray(b, float), alpha, seg.omega0, k,
                 yaw_lead_s, gyro, servo)  # fmt: skip
    return gyro, servo


def pid_vector_4x(params: Mapping[str, float]) -> np.ndarray:
    """(3, N_PID): the log's ATC_RAT_* terms per axis (P, I, D per rad/s; IMAX; FLTT, FLTE,
    FLTD in Hz; FF). A term this model leaves out that is not 0 is refused (InputError)."""
    on = [f"ATC_RAT_{a}_{t}" for a in PID_AXES for t in PID_OFF if params.get(f"ATC_RAT_{a}_{t}")]
    if on:
        raise InputError(f"rate fit on a 4.x log: {', '.join(on)} not 0 (not modelled)")
    return np.array([[params[f"ATC_RAT_{a}_{t}"] for t in PID_TERMS] for a in PID_AXES])


def spin_up_lead_s(frame: Airframe) -> float:
    """The rotors' spin-up reaction on yaw as a lead on the yaw mode's drag torque, s.

    A rotor sped up by dω reacts on the body with -I_r dω/dt (plant/motors.py's ``motors_step``:
    ω = ω_hover √(T / T_hover)); linearised at hover, dω/dT = ω_hover / (2 T_hover), so the yaw
    torque c ΔT gains I_r (dω/dT) d(ΔT)/dt: a lead of I_r ω_hover / (2 T_hover c) on it, the
    same sign (the rotor that speeds up to yaw the body spins against it, its reaction with it).
    T_hover = m g / 4. On the Solo 0.11 s, longer than its motors' lag: left out, the yaw fit's
    τ goes to 0 and its slope is 15 % high (docs/sitl.md), so the fit includes it, from the
    airframe's rotor inertia and hover speed (what a log cannot give: ``calibration.airframe``).
    """
    t_hover_n = frame.mass_kg * GRAVITY_M_S2 / 4.0
    d_omega_d_thrust = frame.hover_rotor_speed_rad_s / (2.0 * t_hover_n)
    return frame.rotor_inertia_kg_m2 * d_omega_d_thrust / frame.yaw_coefficient_m


def fit_rate_4x(
    records: Records,
    params: Mapping[str, float],
    f_ref_n: float,
    windows: Windows,
    frame: Airframe = SOLO,
) -> Calibration:
    """The rate fit on the excitation (ACRO) windows together (the entries) and on the hover
    window alone (the comparison in each entry's quality), as 3.3's entries, with the rotors'
    spin-up reaction on yaw (:func:`spin_up_lead_s`), so the yaw mode's τ is identified too: the
    plant's collective and yaw modes share it (``motor_time_constant_s``)."""
    gyro_hz = params["INS_GYRO_FILTER"]
    prm = pid_vector_4x(params)
    excite = [Segment4x.of(records, w, windows, params, f_ref_n, frame) for w in windows.acro]
    hover = [Segment4x.of(records, windows.loiter, windows, params, f_ref_n, frame)]
    ones = np.ones(3)  # b is the slope itself: u is already the thrust model's acceleration
    lead_s = spin_up_lead_s(frame)
    sim = functools.partial(simulate_4x, yaw_lead_s=lead_s)
    f = fit_rate_response(excite, prm, gyro_hz, ones, sim=sim)
    h = fit_rate_response(hover, prm, gyro_hz, ones, sim=sim)
    limited = np.mean([s.limited for s in excite])
    method = (
        "output error, closed loop: RATE RDes/PDes/YDes (50 Hz, interpolated) through the log's "
        "4.x rate PID (AC_PID with FLTT, FLTE, FLTD, 400 Hz), one loop, ArduCopter 4.x's mixer "
        "(mixer4x.py: compensation gain 1 / (MOTB.LiftMax x air density ratio from "
        "BARO.AltAMSL), thrust curve, MOT_SPIN_MIN/MAX), the thrust model to torque over the "
        f"airframe's inertia ({frame.sources['inertia_kg_m2']}), lag τ, slope s, on yaw the "
        f"rotors' spin-up reaction (a {lead_s:.3f} s lead: rotor inertia "
        f"{frame.rotor_inertia_kg_m2:g} kg m^2, {frame.sources['rotor_inertia_kg_m2']}; hover "
        f"speed {frame.hover_rotor_speed_rad_s:g} rad/s, "
        f"{frame.sources['hover_rotor_speed_rad_s']}), the gyro's {gyro_hz:g} Hz Butterworth, "
        "fed back; s and τ per axis by Levenberg-Marquardt against the rate loop's gyro "
        "(rate_response4x.py)"
    )
    wins = tuple(windows.acro)
    e: dict[str, Entry] = {}
    for a, axis in enumerate(AXES):
        quality = (
            f"ACRO: R² {f.r2[a]:.2f} (gyro, n {f.n}), output R² {f.r2_servo[a]:.2f}, corr(s, τ) "
            f"{f.corr_b_tau[a]:.2f}, mixer limited at {100 * limited:.1f} % of ticks; Loiter "
            f"alone: {_pair(h, a)}"
        )
        name = "motor_time_constant_s" if axis == "yaw" else f"motor_time_constant_{axis}_s"
        shared = " (the plant's collective mode shares it)" if axis == "yaw" else ""
        e[name] = Entry(f.tau[a], "s", f"τ of the {axis} mode{shared}: {method}", quality,
                        f.tau_se[a], wins)  # fmt: skip
        e[f"thrust_slope_{axis}"] = Entry(
            f.b[a],
            "1",
            f"s_{axis}: the {axis} differential's thrust relative to the thrust model's; {method}",
            quality,
            f.b_se[a],
            wins,
        )
    return Calibration(e, {"rate": {"fits": {"acro": f, "loiter": h}}})


def _pair(f: RateFit, a: int) -> str:
    return f"slope {f.b[a]:.3f} ± {f.b_se[a]:.3f}, τ {f.tau[a]:.3f} ± {f.tau_se[a]:.3f} s"
