"""calibration.md: the model, every fit and its quality, the validation, the limits."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..params import ARM_LENGTH_M, GRAVITY_M_S2, YAW_COEFFICIENT_M
from .actuation import LOOP_S, R2_TOLERANCE, TABLE1_INERTIA
from .entries import Calibration, Entry
from .noise import BAND_HZ, SMOOTH_SAMPLES
from .rate_report import rate_section
from .signals import IMUS
from .stats import BLOCK_S, BOOTSTRAP_N, SEED
from .thrust import ThrustModel
from .windows import CALM_WINDOW_S, DISARMED_WINDOW_S, FIT_WINDOWS_S, VALIDATION_WINDOW_S, PathLike


def _pm(e: Entry) -> str:
    v = f"{e.value:.4g}"
    return v if e.std is None else f"{v} ± {e.std:.2g}"


def _rows(entries: Mapping[str, Entry], names: tuple[str, ...] | list[str]) -> list[str]:
    out = ["| entry | value ± std | unit | quality |", "|---|---|---|---|"]
    for n in names:
        e = entries[n]
        out.append(f"| `{n}` | {_pm(e)} | {e.unit} | {e.quality} |")
    return out


def _fig(figures: Mapping[str, list[Path]], name: str, caption: str) -> str:
    png = figures[name][0]
    return f"![{caption}](figures/{png.name})\n\n*{caption}* (also `figures/{png.stem}.svg`)"


def calibration_report(
    cal: Calibration,
    checks: Mapping[str, Mapping[str, float]],
    meta: Mapping[str, Any],
    figures: Mapping[str, list[Path]],
    log_path: PathLike,
) -> str:
    """calibration.md: the model, every fit and its quality, the validation, the limits."""
    e = cal.entries
    d = cal.detail
    th, ac, dr, fl = d["thrust"], d["actuation"], d["drag"], d["flapping"]
    tb = d["turbulence"]
    model: ThrustModel = d["model"]
    scales = th["imu_scales"]
    v = {k: x.value for k, x in e.items()}
    m = d["mass_kg"]
    slope, f_ref = th["affine_slope"], v["rotor_ref_thrust_n"]
    hover_total = (
        4 * v["rotor_ref_thrust_n"] * float(model.shape(v["hover_pwm_us"], th["mean_volt"]))
    )
    fit_txt = " and ".join(f"{a:g}-{b:g} s" for a, b in FIT_WINDOWS_S)
    L: list[str] = [
        f"# Solo plant calibration from `{meta['log_file']}`",
        "",
        f"Produced by `solo-sim calibrate {log_path}` ({meta['generator']}; "
        "`solo_sim.calibration.calibrate`). Do not edit by hand: rerun it. The numbers are in "
        "`calibration.toml` (each entry: value, unit, std, windows_s, method, quality), "
        "written with this report; `models/solo/` is this command's output on log171.bin, and "
        "the simulator's `solo` plant reads its `calibration.toml`.",
        "",
        f"- Log: `{meta['log_file']}`, firmware `{meta['firmware']}`, a real 3DR Solo flight.",
        f"- Fit windows (log seconds, TimeMS / 1000): {fit_txt}: Loiter while airborne, then "
        "ACRO (the best excitation) up to just before the ground strike at 239.09 s.",
        f"- Validation window: {VALIDATION_WINDOW_S[0]:g}-{VALIDATION_WINDOW_S[1]:g} s. No sample "
        "from it enters any fit: every fit takes its data from one function, `fit_samples`, "
        "which returns a fit window's samples and drops any inside the validation window; "
        "`tests/test_calibration.py` replaces every record value in it with garbage and gets "
        "bit-identical entries. It is used below only to check the fitted models.",
        f"- Mass m = {m} kg (Table 1) is an input, not a fit: hover data fix F_ref / m only.",
        f"- Standard errors (`std`): block bootstrap, {BLOCK_S:g} s blocks resampled within each "
        f"fit window, {BOOTSTRAP_N} replicates, seed {SEED}: neighbouring 50 Hz samples are "
        "far from independent, so the least-squares covariance would be too small. R² is "
        "1 - SSR/SST about the mean (it is negative where a model explains less than a "
        "constant would).",
        "- Records: IMU, IMU2, IMU3 (50 Hz; FRD gyro rad/s and specific force m/s²), RCOU "
        "(50 Hz, motor PWM µs), CURR (10 Hz; centivolts, centiamps, mAh), ATT (10 Hz, ZYX "
        "Euler angles, FRD vs NED), NTUN (10 Hz, North/East ground velocity cm/s; logged in "
        "Loiter only), PARM. Slower records are interpolated linearly to the faster ones, "
        "inside each fit window only.",
        "",
        "## The plant model",
        "",
        f"X quad (FRAME = 1), ArduCopter Quad-X motor order, rotor positions in FRD body axes "
        f"with a = l/√2, l = {ARM_LENGTH_M} m (Table 1 arm length): M1 front-right (+a, +a), "
        "CCW; M2 rear-left (-a, -a), CCW; M3 front-left (+a, -a), CW; M4 rear-right (-a, +a), "
        "CW. Body torques from the rotor thrusts T_i (N):",
        "",
        "    τ_roll  = a (T2 + T3 - T1 - T4)",
        "    τ_pitch = a (T1 + T3 - T2 - T4)",
        "    τ_yaw   = c (T1 + T2 - T3 - T4)",
        "",
        f"with c = {YAW_COEFFICIENT_M} m (`params.YAW_COEFFICIENT_M`, cited in the model card); "
        "the total thrust ΣT acts along body -z.",
        "",
        "Thrust from PWM, the inverse of the firmware's `apply_thrust_curve_and_volt_scaling`:",
        "",
        "    x = clip((pwm - pwm_min) / ((pwm_max - pwm_min) s_max), 0, 1/s_max) · V / V_max",
        "    T = F_ref ((1 - e) x + e x²)",
        "",
        f"with pwm_min = RC3_MIN + THR_MIN (RC3_MAX - RC3_MIN) / 1000 = {model.pwm_min_us:g} µs, "
        f"pwm_max = RC3_MAX = {model.pwm_max_us:g} µs, e = MOT_THST_EXPO = {model.expo:.3g}, "
        f"s_max = MOT_THST_MAX = {model.s_max:.3g}, V_max = MOT_THST_BAT_MAX = "
        f"{model.v_max:.3g} V (all read from the log's PARM records), V the battery voltage "
        "(CURR.Volt, interpolated). F_ref is the thrust of one rotor at the firmware's top PWM "
        f"({model.pwm_top_us:.0f} µs, throttle ratio 1) at {model.v_max:.3g} V.",
        "",
        "## 1. Thrust scale",
        "",
        "Least squares of m (-f_z) = F_ref Σ_i g(x_i) on the Loiter window (airborne, 86-150 s): "
        "f is the specific force, the mean of the three IMUs' accelerometers (IMU, IMU2, IMU3), "
        "RCOU and CURR.Volt interpolated to the IMU times.",
        "",
        "The accelerometers are referenced to gravity first. Airborne for 64 s with no net "
        "vertical acceleration, the window's mean specific force rotated to NED (with ATT) must "
        "be (0, 0, -g); the raw accelerometers fall short of g by "
        + ", ".join(f"{100 * (1 - 1 / scales[k]):.1f} % ({k})" for k in IMUS)
        + f", their mean by {100 * (1 - 1 / v['accel_z_gravity_scale']):.1f} %. f_z is scaled by "
        f"g / mean(-f_down) = {v['accel_z_gravity_scale']:.4f} (`accel_z_gravity_scale`) before "
        f"the fit; without it F_ref would be {th['f_raw']:.3f} N. Whether the error is a scale "
        "factor or an offset the data cannot tell (f_z hardly varies); the correction is the "
        "same near hover either way.",
        "",
        *_rows(
            e,
            [
                "rotor_ref_thrust_n",
                "accel_z_gravity_scale",
                "hover_thrust_per_rotor_n",
                "hover_pwm_us",
                "max_thrust_per_rotor_n",
            ],
        ),
        "",
        f"F_ref is fixed by the mean level: at the median Loiter PWM ({v['hover_pwm_us']:.0f} "
        f"µs) and the window's mean voltage ({th['mean_volt']:.2f} V) the model's total thrust "
        f"is {hover_total:.2f} N against m g = {m * GRAVITY_M_S2:.2f} N. The swings about it "
        f"do not match: R² {th['r2']:.2f} (50 Hz), {th['r2_1s']:.2f} (1 s means); an affine "
        f"fit's slope is {slope:.2f} N per unit Σg against F_ref = {f_ref:.2f} N, so the "
        f"accelerometer sees about {slope / f_ref:.0%} of the thrust changes the firmware's "
        "curve predicts. Inflow changes in climb and forward flight (up to 12 m/s here) and a "
        "thrust curve flatter than MOT_THST_EXPO = 0.8 near hover would both do this; this log "
        "cannot separate them, so the curve's shape stays the firmware's and only its scale is "
        "fitted. Hover data fix F_ref / m only: for another mass, F_ref scales with it.",
        "",
        _fig(figures, "thrust", "Total thrust: accelerometers against the thrust model"),
        "",
        "## 2. Parameters from the log",
        "",
        "Read from PARM records (data from the log, not fits); method `PARM <NAME>`.",
        "",
        *_rows(
            e,
            [
                "pwm_min_us",
                "pwm_max_us",
                "thrust_expo",
                "thrust_max_fraction",
                "battery_v_max",
                "battery_v_min",
                "hover_throttle",
            ],
        ),
        "",
        "## 3-4. Actuation lag and effectiveness",
        "",
        "Per axis, ω̇(t) = b_axis · lag_τ(τ_axis(t)) + d_axis, with ω̇ the central difference "
        "of the IMU3 gyro (the rate loop's IMU) at 50 Hz and τ_axis from RCOU through the "
        "thrust model and F_ref. The regressor models the known parts of the path exactly "
        "rather than lumping them into one lag: the torque (RCOU samples, linear between them, "
        f"delayed by one {LOOP_S * 1000:g} ms loop) goes through the motor lag τ (first order) "
        f"and the gyro's 2-pole Butterworth at INS_GYRO_FILTER = {d['gyro_filter_hz']:g} Hz "
        "(both by matrix exponentials, exact for that input), and is then averaged over "
        "[t_{k-1}, t_{k+1}], because (ω_{k+1} - ω_{k-1}) / (t_{k+1} - t_{k-1}) is the mean of "
        "ω̇ over that interval, not its value at t_k. τ is searched on a 2 ms grid 0-0.2 s for "
        "the largest combined roll + pitch R²; b and d are linear least squares at each τ.",
        "",
        "Both sides are high-passed alike (each less its centered 0.22 s moving average) before "
        "the fit. Without that the fit fails (combined R² "
        f"{_unfiltered_note(ac)}): in forward flight and after the ACRO rolls the modelled "
        "torque stays at several tenths of a N m for a second or more while the gyro shows no "
        "angular acceleration, so something the model lacks balances it, most likely "
        "aerodynamic moments that grow with airspeed (rotor flapping). A linear filter applied "
        "to both sides leaves b unchanged and removes d and those slow moments; what is left "
        "is mainly the band above about 3 Hz, where the torque drives ω̇.",
        "",
        f"The brief's lumped model (one first-order lag τ_total on the 50 Hz samples, no filter, "
        f"no interval mean) reaches a combined R² of only {ac['lumped_curve'].max():.3f} on the "
        f"same high-passed data against {ac['r2_curve'].max():.3f} here: a first-order lag "
        "cannot produce the phase (beyond -90°) that the gyro filter and the interval mean add. "
        "delay_total_s is therefore τ plus the known delays "
        f"({ac['known_delay'] * 1000:.1f} ms: the Butterworth's low-frequency group delay "
        f"√2/(2π·{d['gyro_filter_hz']:g} Hz) and one loop), the low-frequency equivalent of the "
        "brief's τ_total.",
        "",
        *_rows(
            e,
            [
                "motor_time_constant_s",
                "delay_total_s",
                "effectiveness_roll_rad_s2_per_n_m",
                "effectiveness_pitch_rad_s2_per_n_m",
                "effectiveness_yaw_rad_s2_per_n_m",
                "inertia_xx_kg_m2",
                "inertia_yy_kg_m2",
                "inertia_zz_kg_m2",
            ],
        ),
        "",
        "What 50 Hz snapshots cannot resolve: the log samples every 20 ms (Nyquist 25 Hz), so "
        "a lag of a few ms changes the fit by less than its noise; the R² curve is flat within "
        f"{R2_TOLERANCE} over τ = {ac['flat'][0] * 1000:.0f}-{ac['flat'][1] * 1000:.0f} ms. τ is "
        "the lag of the whole ESC + motor + propeller chain, and only relative to the gyro "
        "filter and loop delays taken from the firmware; if those are off, τ absorbs the "
        "difference. The RCOU values are snapshots of a 400 Hz output, so the PWM between "
        "samples (and its aliased high-frequency part) is unknown. The flight is closed-loop: "
        "part of the torque is the controller's reaction to the measured rate, which biases a "
        "direct regression; R² near 0.5 is what remains.",
        "",
        "The inertias are 1 / b: what the thrust model's torque needs to give the measured ω̇. "
        "b is what the log determines; the inertia also carries the thrust curve's slope at "
        "hover (section 1: the measured thrust swings are smaller than the curve predicts, "
        "which would make the true torques, and so the inertias, smaller). Table 1: "
        + ", ".join(
            f"{n} {TABLE1_INERTIA[a]:g} kg m² (here {v[f'inertia_{n[1:]}_kg_m2']:.3g}, "
            f"{v[f'inertia_{n[1:]}_kg_m2'] / TABLE1_INERTIA[a]:.2f} x)"
            for n, a in (("Ixx", "roll"), ("Iyy", "pitch"), ("Izz", "yaw"))
        )
        + ". Yaw is doubtful: its R² is low, and the yaw torque also has the rotors' reaction "
        "to their own acceleration, which the model (c T only) omits.",
        "",
        _fig(figures, "actuation_r2", "R² against the motor time constant"),
        "",
        _fig(figures, "actuation_fit", "Angular acceleration and the fitted model, ACRO window"),
        "",
        *rate_section(e, d),
        "## 5. Sensor noise in flight",
        "",
        f"In the calm hover {CALM_WINDOW_S[0]:g}-{CALM_WINDOW_S[1]:g} s (inside the Loiter fit "
        f"window; {d['noise']['calm']}, ground speed under 0.2 m/s), the IMU3 gyro and "
        "accelerometer. The logged values are the sensor's samples through the Butterworth "
        f"filter (INS_GYRO_FILTER = {d['gyro_filter_hz']:g} Hz; INS_ACCEL_FILTER for the "
        "accelerometer), snapshotted at 50 Hz: white noise of one-sided density S reaches the "
        "log as S² G(f), G the filter's power response at the sensor's 1 kHz folded onto "
        f"0-25 Hz. The value is spectral: the mean of P(f) / G(f) over {BAND_HZ[0]:g}-"
        f"{BAND_HZ[1]:g} Hz (1 s Hann periodograms), above the hover's own motion. The second "
        f"method is the residual about a local {SMOOTH_SAMPLES}-sample quadratic fit, its "
        "variance divided by ∫ G |1 - A|² df (A the fit's response); it keeps everything above "
        "about 8 Hz and so some of the motion. A 0.42 s moving-average trend (the method "
        "before) left everything above 2 Hz, where the hover's corrections are, to the noise "
        "and made x and y 3x z. Per axis, spectral and residual:",
        "",
        *[
            f"- {kind} {ax}: {d['noise'][kind]['spectral'][i]:.3g} and "
            f"{d['noise'][kind]['residual'][i]:.3g} {unit}"
            for kind, unit in (("gyro", "rad/s/√Hz"), ("accel", "m/s²/√Hz"))
            for i, ax in enumerate("xyz")
        ],
        "",
        "The snapshots alias everything above 25 Hz (motor and blade-pass vibration at 100 Hz "
        "and more) into the band: this is vibration plus sensor noise in flight, several "
        "times a datasheet's at-rest noise, and white is an assumption the 4 s cannot test.",
        "",
        *_rows(
            e,
            [
                "gyro_noise_density_rad_s_rthz",
                "gyro_noise_density_x_rad_s_rthz",
                "gyro_noise_density_y_rad_s_rthz",
                "gyro_noise_density_z_rad_s_rthz",
                "accel_noise_density_m_s2_rthz",
                "accel_noise_density_x_m_s2_rthz",
                "accel_noise_density_y_m_s2_rthz",
                "accel_noise_density_z_m_s2_rthz",
            ],
        ),
        "",
        _fig(figures, "noise", "IMU3 in the calm hover, with the local quadratic fit"),
        "",
        "## 6. Rotor drag, mean wind, accelerometer bias",
        "",
        "Linear least squares on the Loiter window of the body-frame horizontal specific force "
        "(mean of the three IMUs, FRD x and y) against the body-frame ground velocity: "
        "f_b = -κ (Rᵀ v_g)_xy + (Rᵀ β)_xy + bias_xy, with R the body-to-NED rotation from ATT "
        "(ZYX, interpolated, yaw unwrapped), v_g = (NTUN VelX, VelY, 0) / 100 m/s (the vertical "
        "velocity is ignored), unknowns κ, β = κ w (w the mean wind, NED), bias_x, bias_y. "
        f"rotor_drag_n_s_m = κ m, wind = β / κ. The yaw turned through {dr['yaw_span']:.0f}° "
        "in the window, which is what separates the wind from the bias.",
        "",
        *_rows(
            e,
            [
                "rotor_drag_n_s_m",
                "wind_mean_n_m_s",
                "wind_mean_e_m_s",
                "accel_bias_x_m_s2",
                "accel_bias_y_m_s2",
                "wind_residual_accel_m_s2",
            ],
        ),
        "",
        "What the data cannot resolve: the residual (`wind_residual_accel_m_s2`) mixes gusts "
        "with vibration and the model's errors, so it is only an upper bound on gust forcing. "
        "The wind is a mean over the window; the EKF estimates no wind in this log (EKF2 VWN, "
        "VWE are zero throughout), so there is nothing to check it against. The bias includes "
        "any thrust misalignment and the accelerometers' own x, y offsets, whose scale factors "
        "these windows cannot check (the IMUs disagree by a few per cent on x and y).",
        "",
        _fig(figures, "drag", "Body horizontal specific force against the drag model"),
        "",
        "## 7. Battery",
        "",
        "Least squares on both fit windows (CURR, 10 Hz) of V = V0 - R I - k CurrTot, and of the "
        "current I = I0 + k_I lag_τ(Σ_i T_i^1.5) (momentum theory: rotor power ∝ T^1.5) with "
        "T_i from RCOU through the thrust model. I0 is not fitted: it is the draw at zero "
        "thrust, far below the thrusts flight spans, and the log measures it directly, as the "
        f"mean current on the ground before arming ({DISARMED_WINDOW_S[0]:g}-"
        f"{DISARMED_WINDOW_S[1]:g} s; ground data, neither a fit window nor the validation "
        "window). The logged current lags the thrust (the Solo's smart battery, BATT_MONITOR "
        "= 5, reports its fuel gauge's averaged current): τ is chosen on a grid by least "
        "squares. Fitting I0 freely without the lag (the method before) gave about 10 A and a "
        "much smaller k_I; the quality column shows both.",
        "",
        *_rows(
            e,
            [
                "battery_open_circuit_v",
                "battery_internal_resistance_ohm",
                "battery_discharge_v_per_mah",
                "battery_current_idle_a",
                "battery_current_coefficient_a_per_n1p5",
                "battery_current_sensor_lag_s",
            ],
        ),
        "",
        "R is an effective resistance: the pack's sag has its own slow dynamics, lumped in. "
        "The flight spans only part of the discharge and a narrow band of thrust about hover, "
        "so V0 and k extrapolate poorly outside it. The plant draws its current without the "
        "lag (the lag is the log's measurement, not the battery's).",
        "",
        _fig(figures, "battery", "Battery voltage and current against the models"),
        "",
        "## 8. The estimator's sensors",
        "",
        "The accelerometers EKF1 blends (IMU and IMU2; AP_NavEKF estimates their z offsets "
        "only) carry an in-plane offset that tilts its attitude by about b / g: the drag fit "
        "of section 6 on those two alone. A tilt of the thrust axis fits the data as well "
        "(a force ∝ thrust in place of the constant), but the three IMUs disagree in y, which "
        "a thrust tilt common to all of them cannot do; the plant takes the offset. GNSS "
        "velocity (GPS Spd, GCrs) and the compass heading (MAG, tilt-compensated with ATT) "
        "give white noise per sample from the residual about a local quadratic fit; the "
        "compass is compared with ATT's yaw (EKF output), the constant difference being the "
        "declination the firmware adds.",
        "",
        *_rows(
            e,
            [
                "ekf_accel_bias_x_m_s2",
                "ekf_accel_bias_y_m_s2",
                "gnss_velocity_noise_m_s",
                "gnss_rate_hz",
                "compass_heading_noise_rad",
                "compass_heading_offset_rad",
                "compass_rate_hz",
            ],
        ),
        "",
        "## 9. Blade flapping (the airspeed moment)",
        "",
        "The plant's flapping moment is M = k_f s (-v_y, v_x, 0) (FRD, `plant/aero.py`). With "
        "the attitude held, the motors hold the opposite moment, so per 1 s block "
        "τ_roll = I Δω/Δt + k_f s v_y - c_roll and τ_pitch = I Δω/Δt - k_f s v_x - c_pitch: "
        "least squares of both axes' rows for one k_f, with per-axis offsets c and the "
        "I Δω/Δt term (gyro IMU3 at the block's ends) as nuisances. τ is RCOU through the "
        "thrust model (fit 1) and the X frame's arms; v the EKF1 ground velocity (VN, VE) "
        "less the drag fit's mean wind, rotated into the body with ATT; s = mean √(T_i/T_hover). "
        "The entry is the Loiter window's; the ACRO window, fitted the same way on its own (its "
        "own flight mode and data), is the second estimate: "
        f"{fl['acro']['p'][0]:.3f} ± {fl['acro']['std'][0]:.3f} N m s/m, "
        f"{fl['gap_std']:.1f} combined standard errors from the Loiter value. k_f > 0 is "
        "aero.py's sign: nose up flying forward, roll left flying right.",
        "",
        *_rows(e, ["flapping_n_m_s_m"]),
        "",
        "What the data cannot resolve: any other moment linear in the in-plane airspeed "
        "(the fuselage's, rotor-to-rotor inflow) is lumped into k_f, and the moment is in the "
        "thrust model's units, so it scales with F_ref and with the curve's slope.",
        "",
        _fig(figures, "flapping", "1 s-mean motor torque against the airspeed"),
        "",
        "## 10. Turbulence intensity",
        "",
        "Euler's equation gives the external roll and pitch moment the motors met, d = I ω̇ - "
        "lag(τ_motors) - M_flap (IMU3 gyro, the inertia and motor lag of fit 2, the airspeed "
        f"moment of fit 9). Its power in {tb['band_hz'][0]:g}-{tb['band_hz'][1]:g} Hz per "
        f"{tb['segment_s']:g} s segment of the Loiter window is read as Dryden turbulence "
        "through the plant's two paths (the gusts' airspeed moment k_f s (u, v) and the air's "
        "rotation through the differential inflow 2 k_w s l² (p_g, q_g)), at the segment's "
        "airspeed: W20 = √(P_d / P_Dryden(W20 = 1)). The entry is the median over segments; "
        "the calm hover alone is the second estimate.",
        "",
        *_rows(e, ["turbulence_w20_m_s"]),
        "",
        "What the data cannot resolve: the rotors' own unsteady aerodynamics and wake, ESC and "
        "motor jitter, and the errors of the inertia, lag and thrust model share the band with "
        "gusts, so W20 is an upper bound on the turbulence; the Dryden forms rest on Taylor's "
        "frozen-turbulence hypothesis, weak at the hover's airspeeds of about 1 m/s.",
        "",
        _fig(figures, "turbulence", "Per-segment W20 over the Loiter window"),
        "",
        "## Validation",
        "",
        f"The fitted models on {VALIDATION_WINDOW_S[0]:g}-{VALIDATION_WINDOW_S[1]:g} s (Loiter), "
        "data no fit has seen:",
        "",
        "| model | R² | RMS |",
        "|---|---|---|",
        *(f"| {k.replace('_', ' ')} | {c['r2']:.3f} | {c['rms']:.3g} |" for k, c in checks.items()),
        "",
        "Units of RMS: N (thrust), rad/s² (angular acceleration), m/s² (drag), V and A "
        f"(battery). The thrust model's mean error there is {checks['thrust']['bias']:.3f} N.",
        "",
        "## What these data cannot determine",
        "",
        "- The mass and the absolute inertia: hover fixes F_ref / m, and the angular fit fixes "
        "b = (torque per unit modelled torque) / I, so both rest on m = 1.5 kg and on the "
        "firmware's thrust curve.",
        "- The thrust curve's shape (MOT_THST_EXPO) and the yaw coefficient c: taken from the "
        "firmware and the model card.",
        "- Motor lags of a few ms, and anything above the 25 Hz Nyquist frequency of the "
        "log's 50 Hz snapshots: the gyro filter and loop delays are taken from the firmware.",
        "- Wind gusts as opposed to vibration; vertical drag (the vertical velocity is not in "
        "the fit).",
        "",
        "## All entries",
        "",
        "| entry | value ± std | unit | windows (s) | method |",
        "|---|---|---|---|---|",
        *(
            f"| `{n}` | {_pm(x)} | {x.unit} | "
            f"{', '.join(f'{a:g}-{b:g}' for a, b in x.windows_s) or '-'} | {x.method} |"
            for n, x in e.items()
        ),
        "",
    ]
    return "\n".join(L)


def _unfiltered_note(ac: Mapping[str, Any]) -> str:
    ratios = ", ".join(f"{r:.1f}" for r in ac["unfiltered_inertia_ratio"])
    return (
        f"{ac['unfiltered_r2']:.2f} at its best τ, with implied inertias {ratios} x Table 1 "
        "for roll, pitch, yaw"
    )
