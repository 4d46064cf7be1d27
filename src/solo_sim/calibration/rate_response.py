"""Fit 5: the rate response, output error in closed loop: effectiveness and lag per axis.

The logged rate targets (RATE RDes/PDes/YDes, cd/s, 10 Hz) drive the firmware's rate PID
(``controllers/pid.py`` ``_rate_loop``: ArduCopter 3.3 ``AC_AttitudeControl::rate_bf_to_motor_*``,
the log's PARM gains) at 400 Hz. Its three outputs (the mixer's servo unit) and the collective
go, one loop later, through the plant's own mixer stage (``plant/motors.py``: ``firmware_mix``,
then ``slew_limit``, AP_MotorsMatrix::output_armed_stabilizing at the log's commit, 6 µs per
400 Hz update on rising motors above 1330 µs) to four PWMs, through the thrust model at the
logged battery voltage to four thrusts, and to the X frame's roll, pitch and yaw torques,
expressed in servo units again (÷ ``torque_per_servo``: the output itself wherever no limit
acts). Each axis's torque reaches the body through its own first-order lag τ, as ω̇ = b
lag_τ(u_motors); the body rate goes through the gyro's ``LowPassFilter2p`` at
``INS_GYRO_FILTER`` and back into the PID. The simulated filtered gyro is compared with IMU3's
(the rate loop's gyro, 50 Hz snapshots), and b and τ are chosen per axis to minimise the squared
difference (Levenberg-Marquardt, each axis's step judged on its own cost). The mixer couples the
axes (the slew limit acts per motor), so each parameter gets its own simulation for the Jacobian.

The mixer's inputs: the collective is the thrust the four logged PWMs (RCOU) make at the logged
voltage, which is the mixer's input exactly where no limit acted (the roll, pitch and yaw
patterns cancel in the sum) and a little low while a motor is slewed; the battery compensation
is the firmware's, for V + I R (``plant/resting_voltage.py``; R the battery fit's, CURR's V and
I), while the motors get V: the differential thrust is lift(V)/lift(V + I R) of what the firmware
meant, 0.965 on the ACRO window (mean V 15.27 V, V + I R 15.58 V), which the plant does too and b
must not absorb.

A constant disturbance moment d is not a parameter: the PID's integrator cancels it, so it only
shifts the servo output by its trim -d/b and leaves the rates nearly unchanged; the servo trim the
log shows (mean ROut/POut/YOut) gives d = -b · trim, so the simulated motors work about the
logged operating point, and the servo check is on deviations from each window's mean.

b is in rad/s² per servo unit, the unit the firmware's mixer turns into a motor differential
(PWM = servo · 0.1 · roll/pitch factor / lift_max, then ``apply_thrust_curve_and_volt_scaling``,
which makes thrust linear in it), so the plant's b is ``motors.torque_per_servo`` / I times its
mode's thrust slope; the plant's own slew limit and battery compensation then act on it as here.

Standard errors: the block jackknife, linearised (CR3: H⁻¹ Σ_blocks s sᵀ H⁻¹ (G - 1)/G, 1 s
blocks, s = J_blockᵀ (I - H_block)⁻¹ r_block), robust to the residuals' correlation within a
block and to a few blocks carrying most of the information (ACRO's flips), where the plain
sandwich was 1.5-2.5x too small on synthetic logs with turbulence.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..controllers.pid import CDS_PER_RAD_S, PID, PIDGains, _rate_loop
from ..jit import njit
from ..params import ARM_LENGTH_M, INERTIA_KG_M2, YAW_COEFFICIENT_M
from ..plant.imu import biquad_coefficients, biquad_prime, biquad_step
from ..plant.motors import (
    SLEW_PER_STEP_US,
    firmware_mix,
    slew_limit,
    thrust_from_pwm,
    torque_per_servo,
    wrench_from_x_thrusts,
)
from .entries import Calibration, Entry
from .progress import tick
from .signals import RATE_IMU, _interp, _interp_pwm, _volt
from .stats import BLOCK_S
from .thrust import ThrustModel
from .windows import ACRO_WINDOW_S, FIT_WINDOWS_S, LOITER_WINDOW_S, Records, Window, fit_samples

LOOP_HZ = 400  # ArduCopter 3.3's fast loop on a Pixhawk
AXES = ("roll", "pitch", "yaw")
GYRO = ("GyrX", "GyrY", "GyrZ")
TARGET = ("RDes", "PDes", "YDes")
SERVO = ("ROut", "POut", "YOut")
LM_ITERATIONS = 40
TAU_MAX_S = 0.5
SERVO_FULL = 4500.0  # _rate_loop's output range (its torque full scale set to 4500: servo units)


# The mixer's constants in ``Segment.mix``: firmware_mix's and thrust_from_pwm's arguments.
M_ARM, M_YAW_C, M_PWM_MIN, M_PWM_MAX, M_EXPO, M_SMAX, M_FREF, M_HEADROOM, M_VMAX, M_SLEW = range(10)


@njit(cache=True)
def _simulate(targets, thrust_n, volt, v_ratio, trim, mix, prm, b, alpha, omega0, k_gyro,
              gyro_out, servo_out):  # fmt: skip
    """The closed rate loop per 400 Hz tick; ``gyro_out``/``servo_out`` (n, 3) are filled with
    the filtered gyro the PID reads at each tick and the servo output it writes.

    The three outputs and the collective ``thrust_n`` (N) go through the plant's own mixer,
    thrust curve and slew limit (``plant/motors.py`` ``firmware_mix``, ``slew_limit``; the
    battery compensation at ``v_ratio``) to four PWMs, then to four thrusts at ``volt`` (V), and
    the X frame's roll, pitch and yaw torques, in servo units again (``torque_per_servo``: equal
    to the output where no limit acts), are each lagged with their mode's τ and scaled by b. The
    constant moment -b · ``trim`` stands for what the servo trim balances (the module's
    docstring); the integrator starts at the trim, ω at the gyro's value, the lag at rest.
    """
    dt = prm[0]
    st = np.zeros(19)
    x = np.zeros(6)
    out = np.zeros(9)
    z = np.zeros(6)
    pwm = np.zeros(4)
    thrust = np.zeros(4)
    tracker = np.zeros(4)
    omega = omega0.copy()
    lag = np.zeros(3)
    applied = np.zeros(3)
    k_rp, k_yaw = torque_per_servo(mix[M_ARM], mix[M_YAW_C], mix[M_PWM_MIN], mix[M_PWM_MAX],
                                   mix[M_FREF])  # fmt: skip
    for i in range(3):
        biquad_prime(omega0[i], k_gyro, z, 2 * i)
        st[9 + i] = trim[i]
        lag[i] = trim[i]
        applied[i] = trim[i]
    for n in range(targets.shape[0]):
        for i in range(3):
            g = biquad_step(omega[i], k_gyro, z, 2 * i)
            x[3 + i] = g
            gyro_out[n, i] = g
        _rate_loop(x, targets[n, 0], targets[n, 1], targets[n, 2], prm, st, out)
        for i in range(3):
            new = lag[i] + alpha[i] * (applied[i] - lag[i])
            omega[i] += dt * b[i] * (0.5 * (lag[i] + new) - trim[i])
            lag[i] = new
            servo_out[n, i] = out[i]
        # Written this tick, reaches the motors the next (one loop).
        firmware_mix(out[0] * k_rp, out[1] * k_rp, out[2] * k_yaw, thrust_n[n], v_ratio[n],
                     mix[M_ARM], mix[M_YAW_C], mix[M_PWM_MIN], mix[M_PWM_MAX], mix[M_EXPO],
                     mix[M_SMAX], mix[M_FREF], mix[M_HEADROOM], pwm)  # fmt: skip
        for k in range(4):
            if n == 0:
                tracker[k] = pwm[k]  # the slew limit's tracker starts settled
            sent, tracker[k] = slew_limit(pwm[k], tracker[k], mix[M_SLEW])
            thrust[k] = thrust_from_pwm(sent, volt[n], mix[M_PWM_MIN], mix[M_PWM_MAX],
                                        mix[M_EXPO], mix[M_SMAX], mix[M_VMAX],
                                        mix[M_FREF])  # fmt: skip
        t_r, t_p, t_y, _ = wrench_from_x_thrusts(thrust[0], thrust[1], thrust[2], thrust[3],
                                                 mix[M_ARM], mix[M_YAW_C])  # fmt: skip
        applied[0], applied[1], applied[2] = t_r / k_rp, t_p / k_rp, t_y / k_yaw


@dataclass(frozen=True)
class Segment:
    """One fit window's inputs on the 400 Hz grid, its measurements and the mixer's constants."""

    window: Window
    t0: float
    targets: np.ndarray  # (n, 3) rad/s, body-rate targets
    thrust_n: np.ndarray  # (n,) N, the collective: the four motors' thrust from RCOU
    volt: np.ndarray  # (n,) V, CURR's battery voltage
    v_ratio: np.ndarray  # (n,) the battery compensation's V / V_max, V within the PARM limits
    trim: np.ndarray  # (3,) servo units, the window's mean ROut/POut/YOut
    mix: np.ndarray  # (10,) firmware_mix's and thrust_from_pwm's constants (M_*)
    omega0: np.ndarray  # (3,) rad/s, the gyro at t0
    t_gyro: np.ndarray  # (m,) IMU3 sample times
    gyro: np.ndarray  # (m, 3) rad/s
    t_rate: np.ndarray  # (k,) RATE sample times
    rate: np.ndarray  # (k, 3) rad/s, RATE R/P/Y
    servo: np.ndarray  # (k, 3) RATE ROut/POut/YOut, servo units

    @classmethod
    def of(
        cls,
        records: Records,
        window: Window,
        params: Mapping[str, float],
        f_ref_n: float,
        battery_r_ohm: float,
    ) -> Segment:
        """The window's samples; ``params`` the log's PARMs, ``f_ref_n`` the thrust model's F_ref
        (N; the fit's b is independent of it: thrust and torque_per_servo both scale with it),
        ``battery_r_ohm`` the resistance the firmware's battery compensation adds back."""
        seg = fit_samples(records, window)
        rt, g = seg["RATE"], seg[RATE_IMU]
        t0 = float(max(rt["t_s"][0], g["t_s"][0]))
        t1 = float(min(rt["t_s"][-1], g["t_s"][-1]))
        grid = t0 + np.arange(int((t1 - t0) * LOOP_HZ) + 1) / LOOP_HZ
        tg = g["t_s"]
        keep = (tg >= t0) & (tg <= grid[-1])
        gyro = np.stack([g[c] for c in GYRO], -1)
        targets = np.stack([np.interp(grid, rt["t_s"], rt[c]) for c in TARGET], -1)
        model = ThrustModel.from_params(params)
        volt = _volt(seg, grid)
        # The collective the mixer was given, as the thrust the four logged PWMs make: exact
        # where no limit acted (roll, pitch and yaw cancel in the sum), low while a motor is
        # slewed. CTUN.ThrOut, the mixer's input itself, is not among the records the fits
        # read, nor in a synthetic log.
        thrust_n = f_ref_n * model.shape(_interp_pwm(seg, grid), volt[:, None]).sum(-1)
        servo = np.stack([rt[c] for c in SERVO], -1)
        mix = np.array([ARM_LENGTH_M, YAW_COEFFICIENT_M, model.pwm_min_us, model.pwm_max_us,
                        model.expo, model.s_max, f_ref_n, params["MOT_YAW_HEADROOM"],
                        model.v_max, SLEW_PER_STEP_US])  # fmt: skip
        # The battery compensation's voltage, V + I R_est (plant/resting_voltage.py: the
        # firmware learns R_est at takeoff, before the fit windows; the battery fit's R stands
        # in). Its 0.5 Hz filter is left out: V + I R is the resting voltage, nearly constant.
        v_comp = volt + battery_r_ohm * _interp(seg, "CURR", "Curr", grid) / 100.0
        v_ratio = np.clip(v_comp, params["MOT_THST_BAT_MIN"], model.v_max) / model.v_max
        return cls(
            window,
            t0,
            targets / CDS_PER_RAD_S,
            thrust_n,
            volt,
            v_ratio,
            servo.mean(0),
            mix,
            np.array([np.interp(t0, tg, gyro[:, a]) for a in range(3)]),
            tg[keep],
            gyro[keep],
            rt["t_s"],
            np.stack([rt[c] for c in ("R", "P", "Y")], -1) / CDS_PER_RAD_S,
            servo,
        )


def rate_gains(params: dict[str, float], where: str = "flight log") -> PIDGains:
    """The log's rate-loop gains, output in servo units (±4500), rate loop alone."""
    g = PIDGains.from_params(params, where)
    return replace(g, rate_mode=1.0, torque_full_scale_n_m=(SERVO_FULL,) * 3)


def lag_alphas(tau) -> np.ndarray:
    """Per axis, the first-order lag's exact factor over one loop, 1 - exp(-dt / τ) (1: no
    lag); a negative τ (a trial step of the fit) is no lag."""
    tau = np.maximum(np.asarray(tau, float), 0.0)
    return np.where(tau > 0, -np.expm1(-1.0 / (LOOP_HZ * np.where(tau > 0, tau, 1.0))), 1.0)


def simulate(
    seg: Segment, prm: np.ndarray, gyro_hz: float, b, tau
) -> tuple[np.ndarray, np.ndarray]:
    """Filtered gyro (n, 3) and servo output (n, 3) on ``seg``'s 400 Hz grid."""
    n = len(seg.targets)
    gyro, servo = np.empty((n, 3)), np.empty((n, 3))
    alpha = lag_alphas(tau)
    k = biquad_coefficients(gyro_hz, LOOP_HZ)
    _simulate(seg.targets, seg.thrust_n, seg.volt, seg.v_ratio, seg.trim, seg.mix, prm,
              np.asarray(b, float), alpha, seg.omega0, k, gyro, servo)  # fmt: skip
    return gyro, servo


def _at(seg: Segment, series: np.ndarray, t: np.ndarray) -> np.ndarray:
    grid = seg.t0 + np.arange(len(series)) / LOOP_HZ
    return np.stack([np.interp(t, grid, series[:, a]) for a in range(3)], -1)


@dataclass(frozen=True)
class RateFit:
    """Per axis (roll, pitch, yaw): b (rad/s² per servo unit), τ (s), their standard errors."""

    b: np.ndarray  # (3,)
    tau: np.ndarray  # (3,)
    b_se: np.ndarray
    tau_se: np.ndarray
    r2: np.ndarray  # (3,) gyro at IMU3 times, all windows
    r2_rate: np.ndarray  # (3,) simulated vs RATE R/P/Y (10 Hz)
    r2_servo: np.ndarray  # (3,) simulated servo vs ROut/POut/YOut, less window means (a check)
    trim: np.ndarray  # (3, n_windows) mean logged servo output per window (servo units)
    corr_b_tau: np.ndarray  # (3,) correlation of the b and τ estimates
    n: int
    n_blocks: int
    windows: tuple[Window, ...]


def fit_rate_response(
    segments: Sequence[Any],
    prm: np.ndarray,
    gyro_hz: float,
    b0: np.ndarray,
    tau0: float = 0.05,
    block_s: float = BLOCK_S,
    sim: Callable[..., tuple[np.ndarray, np.ndarray]] = simulate,
) -> RateFit:
    """Levenberg-Marquardt on the gyro residuals, per axis (b, τ); ``b0`` (3,) a start.

    ``sim(seg, prm, gyro_hz, b, tau)`` flies one segment's closed loop (:func:`simulate`, 3.3's;
    ``rate_response4x.simulate_4x``, 4.x's), the segments carrying what it and the checks read
    (``window``, ``t0``, ``t_gyro``, ``gyro``, ``t_rate``, ``rate``, ``servo``)."""
    theta = np.stack([np.asarray(b0, float), np.full(3, tau0)], -1)
    scale = np.stack([np.abs(theta[:, 0]), np.full(3, 0.02)], -1)

    def residuals(th: np.ndarray) -> list[np.ndarray]:
        out = []
        for seg in segments:
            gyro, _ = sim(seg, prm, gyro_hz, th[:, 0], th[:, 1])
            out.append(_at(seg, gyro, seg.t_gyro) - seg.gyro)
        return out

    def jacobian(th: np.ndarray, r0: list[np.ndarray]) -> np.ndarray:
        """(3, N, k): axis a's residuals against its own parameters, one simulation per
        parameter (the mixer couples the axes, so each is perturbed alone)."""
        jac = np.zeros((3, sum(len(x) for x in r0), th.shape[1]))
        for a in range(3):
            for j in range(th.shape[1]):
                pert = th.copy()
                pert[a, j] += 1e-4 * scale[a, j]
                if j == 1 and th[a, 1] < 1.0 / LOOP_HZ:
                    # A lag well under a tick is invisible at 400 Hz (its α is 1 to e⁻²⁵ at
                    # 0.1 ms): a secant to one tick, so τ can leave 0 and its SE is not 0.
                    pert[a, 1] = th[a, 1] + 1.0 / LOOP_HZ
                dr = np.concatenate([(x - y)[:, a] for x, y in zip(residuals(pert), r0,
                                                                    strict=True)])  # fmt: skip
                jac[a, :, j] = dr / (pert[a, j] - th[a, j])
        return jac

    lam = np.full(3, 1e-3)
    r = residuals(theta)
    cost = (np.concatenate(r) ** 2).sum(axis=0)
    for i in range(LM_ITERATIONS):
        n = len(segments)
        tick(f"rate response on {n} window(s): Levenberg-Marquardt step {i + 1}/{LM_ITERATIONS}")
        jac = jacobian(theta, r)
        rr = np.concatenate(r).T  # (3, N)
        step = np.zeros_like(theta)
        for a in range(3):
            h = jac[a].T @ jac[a]
            g = jac[a].T @ rr[a]
            step[a] = -np.linalg.pinv(h + lam[a] * np.diag(np.diag(h))) @ g
        trial = theta + step
        trial[:, 1] = np.clip(trial[:, 1], 0.0, TAU_MAX_S)
        r_try = residuals(trial)
        cost_try = (np.concatenate(r_try) ** 2).sum(axis=0)
        better = cost_try < cost
        # Each axis's step is accepted or rejected on its own cost; the mixer couples the axes
        # weakly, so after a mixed verdict the residuals are those of the parameters kept.
        theta[better] = trial[better]
        if better.all():
            r, cost = r_try, cost_try
        elif better.any():
            r = residuals(theta)
            cost = (np.concatenate(r) ** 2).sum(axis=0)
        lam = np.where(better, lam / 3.0, lam * 4.0)
        rel = np.abs(step) / scale
        if np.all(rel.max(axis=1) < 1e-5) or np.all(lam > 1e6):
            break

    jac = jacobian(theta, r)
    rr = np.concatenate(r)
    blocks = np.concatenate(
        [np.floor((s.t_gyro - s.window[0]) / block_s) + 10_000 * w for w, s in enumerate(segments)]
    )
    _, block = np.unique(blocks, return_inverse=True)
    n_blocks = int(block.max()) + 1
    se = np.zeros_like(theta)
    corr = np.zeros(3)
    for a in range(3):
        cov = _block_jackknife_cov(jac[a], rr[:, a], block, n_blocks)
        se[a] = np.sqrt(np.diag(cov))
        corr[a] = cov[0, 1] / (se[a, 0] * se[a, 1]) if se[a, 0] * se[a, 1] > 0 else 0.0
    meas = np.concatenate([s.gyro for s in segments])
    sims, rates, servos, rate_meas, servo_meas, trims = [], [], [], [], [], []
    for seg in segments:
        gyro, servo = sim(seg, prm, gyro_hz, theta[:, 0], theta[:, 1])
        inside = (seg.t_rate >= seg.t0) & (seg.t_rate <= seg.t0 + (len(gyro) - 1) / LOOP_HZ)
        rates.append(_at(seg, gyro, seg.t_rate[inside]))
        sim_servo = _at(seg, servo, seg.t_rate[inside])
        servos.append(sim_servo - sim_servo.mean(0))
        rate_meas.append(seg.rate[inside])
        servo_meas.append(seg.servo[inside] - seg.servo[inside].mean(0))
        trims.append(seg.servo[inside].mean(0))
        sims.append(_at(seg, gyro, seg.t_gyro))
    return RateFit(
        b=theta[:, 0].copy(),
        tau=theta[:, 1].copy(),
        b_se=se[:, 0],
        tau_se=se[:, 1],
        r2=_r2_cols(meas, np.concatenate(sims)),
        r2_rate=_r2_cols(np.concatenate(rate_meas), np.concatenate(rates)),
        r2_servo=_r2_cols(np.concatenate(servo_meas), np.concatenate(servos)),
        trim=np.stack(trims, -1),
        corr_b_tau=corr,
        n=len(rr),
        n_blocks=n_blocks,
        windows=tuple(s.window for s in segments),
    )


def _block_jackknife_cov(
    jac: np.ndarray, r: np.ndarray, block: np.ndarray, n_blocks: int
) -> np.ndarray:
    """The parameters' covariance from the block jackknife, linearised (CR3: each block's score
    from its residuals corrected for its own leverage, (I - H_gg)⁻¹ r_g, times (G - 1) / G).

    The plain sandwich (H⁻¹ Σ g gᵀ H⁻¹) is too small when a few blocks carry most of the
    information, as ACRO's flips do: on synthetic logs with turbulence it was 1.5-2.5x smaller
    than the estimates' scatter over seeds (tests/test_rate_response.py).
    """
    h_inv = np.linalg.pinv(jac.T @ jac)
    scores = np.zeros((n_blocks, jac.shape[1]))
    for g in range(n_blocks):
        j_g = jac[block == g]
        lev = j_g @ h_inv @ j_g.T
        r_g = np.linalg.solve(np.eye(len(j_g)) - lev, r[block == g])
        scores[g] = j_g.T @ r_g
    return (n_blocks - 1) / n_blocks * h_inv @ (scores.T @ scores) @ h_inv


def _r2_cols(y: np.ndarray, fit: np.ndarray) -> np.ndarray:
    """Per column; NaN for a constant column (nothing to explain)."""
    sst = ((y - y.mean(0)) ** 2).sum(0)
    ssr = ((y - fit) ** 2).sum(0)
    return np.where(sst > 0, 1.0 - ssr / np.where(sst > 0, sst, 1.0), np.nan)


def pid_vector(gains: PIDGains) -> np.ndarray:
    """The PID's parameter vector at the firmware's 400 Hz loop."""
    return PID(1.0 / LOOP_HZ, gains=gains).parameter_vector()


def fit_rate(
    records: Records, params: dict[str, float], f_ref_n: float, battery_r_ohm: float
) -> Calibration:
    """The rate fit on ACRO (the entries), on Loiter and on both (the comparison), as entries.

    The plant carries b as the roll, pitch and yaw modes' thrust slope with Table 1's inertia,
    ``thrust_slope = b / (torque_per_servo(F_ref) / I_Table1)``, and τ as the roll and pitch
    modes' lags (yaw's is masked by the rotors' spin-up reaction: calibration.md, section 3b).
    """
    prm = pid_vector(rate_gains(params))
    gyro_hz = params["INS_GYRO_FILTER"]
    model_b = model_effectiveness(params, f_ref_n)
    segs = {w: Segment.of(records, w, params, f_ref_n, battery_r_ohm) for w in FIT_WINDOWS_S}
    fits = {
        "acro": fit_rate_response([segs[ACRO_WINDOW_S]], prm, gyro_hz, model_b),
        "loiter": fit_rate_response([segs[LOITER_WINDOW_S]], prm, gyro_hz, model_b),
        "both": fit_rate_response(list(segs.values()), prm, gyro_hz, model_b),
    }
    f = fits["acro"]
    wins = (ACRO_WINDOW_S,)
    method = (
        f"output error, closed loop: RATE RDes/PDes/YDes through the log's rate PID (400 Hz), "
        f"one loop, lag τ, b, the gyro's {gyro_hz:g} Hz Butterworth, fed back; b and τ per axis by "
        "Levenberg-Marquardt against IMU3's gyro (rate_response.py)"
    )
    e: dict[str, Entry] = {}
    for a, axis in enumerate(AXES):
        quality = (
            f"ACRO: R² {f.r2[a]:.2f} (gyro, n {f.n}), corr(b, τ) {f.corr_b_tau[a]:.2f}; "
            f"Loiter alone: {_pair(fits['loiter'], a, model_b[a])}"
        )
        if axis != "yaw":  # yaw's lag is masked by the spin-up reaction (rate_report.py)
            e[f"motor_time_constant_{axis}_s"] = Entry(
                f.tau[a], "s", f"τ of the {axis} mode: {method}", quality, f.tau_se[a], wins
            )
        e[f"thrust_slope_{axis}"] = Entry(
            f.b[a] / model_b[a],
            "1",
            f"b_{axis} / (motors.torque_per_servo at F_ref / Table 1's inertia): the {axis} "
            f"differential's thrust relative to the thrust model's; {method}",
            quality,
            f.b_se[a] / model_b[a],
            wins,
        )
    return Calibration(e, {"rate": {"fits": fits, "model_b": model_b}})


def _pair(f: RateFit, a: int, model_b: float) -> str:
    return (
        f"slope {f.b[a] / model_b:.3f} ± {f.b_se[a] / model_b:.3f}, "
        f"τ {f.tau[a]:.3f} ± {f.tau_se[a]:.3f} s, R² {f.r2[a]:.2f}"
    )


def model_effectiveness(params: dict[str, float], f_ref_n: float) -> np.ndarray:
    """(3,) rad/s² per servo unit of the thrust model at F_ref with Table 1's inertia."""
    m = ThrustModel.from_params(params)
    rp, yaw = torque_per_servo(ARM_LENGTH_M, YAW_COEFFICIENT_M, m.pwm_min_us, m.pwm_max_us, f_ref_n)
    return np.array([rp, rp, yaw]) / np.array(INERTIA_KG_M2)
