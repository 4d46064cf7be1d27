"""calibration.md's section on the rate fit: both methods, the plausibility checks, the limits."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..params import GRAVITY_M_S2, INERTIA_KG_M2
from .entries import Entry
from .rate_response import AXES, RateFit

LABELS = {"acro": "ACRO 217.2-239 s", "loiter": "Loiter 86-150 s", "both": "both windows"}


def rate_section(e: Mapping[str, Entry], d: Mapping[str, Any]) -> list[str]:
    """The lines of the section (``e`` the entries, ``d`` the calibration's detail)."""
    fits: dict[str, RateFit] = d["rate"]["fits"]
    model_b = d["rate"]["model_b"]
    ac = d["actuation"]
    tau_eq = ac["taus"][np.argmax(ac["r2_axis_curve"], axis=0)]
    v = {k: x.value for k, x in e.items()}
    m = d["mass_kg"]
    out = [
        "## 3b. Rate response: effectiveness and lag per axis, output error in closed loop",
        "",
        "The logged rate targets (RATE RDes/PDes/YDes) drive the firmware's rate PID (the log's "
        "PARM gains, 400 Hz); its outputs, one loop late, and the collective (the thrust of "
        "the logged RCOU) go through the plant's own mixer, thrust curve, battery compensation "
        "(for V + I R, as the firmware's resting-voltage estimate) and per-motor slew limit "
        "(6 µs per update on rising motors above 1330 µs: `plant/motors.py`'s `firmware_mix` "
        "and `slew_limit`) to four PWMs, four thrusts at the logged voltage and the X frame's "
        "torques; each axis's torque reaches the body as ω̇ = b lag_τ(u), u in the mixer's servo "
        "unit, the gyro's 20 Hz Butterworth in the loop; b and τ minimise the squared "
        "difference from IMU3's gyro (`calibration/rate_response.py`). The slope is b over the "
        "thrust model's b (`motors.torque_per_servo` at F_ref, Table 1's inertia), so the "
        "plant, which applies the same slew limit and compensation, does not count them twice. "
        "Standard errors: the block jackknife, linearised (CR3, 1 s blocks). The servo check "
        "is the simulated PID output against the logged ROut/POut/YOut (window means removed).",
        "",
        "| data | axis | slope | τ (s) | R² gyro | R² RATE | R² servo | corr(b, τ) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, f in fits.items():
        for a, axis in enumerate(AXES):
            out.append(
                f"| {LABELS[name]} | {axis} | {f.b[a] / model_b[a]:.3f} ± "
                f"{f.b_se[a] / model_b[a]:.3f} | {f.tau[a]:.3f} ± {f.tau_se[a]:.3f} | "
                f"{f.r2[a]:.2f} | {f.r2_rate[a]:.2f} | {f.r2_servo[a]:.2f} | "
                f"{f.corr_b_tau[a]:.2f} |"
            )
    out += [
        "",
        "The entries (`motor_time_constant_roll_s`, `motor_time_constant_pitch_s`, "
        "`thrust_slope_roll`, `thrust_slope_pitch`) are ACRO's: the rate loop flown as the "
        "pilot flew it; Loiter adds the airspeed moments of forward flight, which this model "
        "lacks.",
        "",
        "**Second method** (section 3-4's equation-error fit, high-passed, RCOU to the gyro's "
        "angular acceleration), in the same units:",
        "",
        "| axis | slope, output error (ACRO) | slope, equation error | τ, output error (s) | "
        "τ, equation error (s, best per axis) |",
        "|---|---|---|---|---|",
    ]
    f = fits["acro"]
    for a, axis in enumerate(AXES):
        eff = e[f"effectiveness_{axis}_rad_s2_per_n_m"]
        out.append(
            f"| {axis} | {f.b[a] / model_b[a]:.3f} ± {f.b_se[a] / model_b[a]:.3f} | "
            f"{eff.value * INERTIA_KG_M2[a]:.3f} ± {(eff.std or 0.0) * INERTIA_KG_M2[a]:.3f} | "
            f"{f.tau[a]:.3f} ± {f.tau_se[a]:.3f} | {tau_eq[a]:.3f} |"
        )
    t_hover, t_top = v["hover_thrust_per_rotor_n"], v["max_thrust_per_rotor_n"]
    slope_rp = float(np.mean(f.b[:2] / model_b[:2]))
    top = t_hover + slope_rp * (t_top - t_hover)
    k_rp = model_b[0] * INERTIA_KG_M2[0]
    collective = d["thrust"]["affine_slope"] / v["rotor_ref_thrust_n"]
    out += [
        "",
        "The two methods disagree on the gain beyond their errors (pitch most): the equation "
        "error sees only what is left after a 0.22 s high-pass (above about 2 Hz), the output "
        "error is dominated by the closed loop's tracking at lower frequencies, so the "
        "disagreement says the response is not one gain and one lag over the band (an "
        "unmodelled moment that grows with the motion, such as blade flapping, would do it: "
        "below).",
        "",
        "**Plausibility.** Torque per servo unit: model "
        f"{k_rp * 1e4:.2f}e-4 N m; ACRO's b with Table 1's inertia "
        + ", ".join(
            f"{axis} {f.b[a] * INERTIA_KG_M2[a] * 1e4:.2f}e-4" for a, axis in enumerate(AXES[:2])
        )
        + " N m. Read as inertia instead (the thrust model right): "
        + ", ".join(
            f"I_{n} {model_b[a] * INERTIA_KG_M2[a] / f.b[a]:.4f} kg m² "
            f"({model_b[a] / f.b[a]:.2f} x Table 1)"
            for a, n in ((0, "xx"), (1, "yy"))
        )
        + f": for a {m:g} kg vehicle with 0.205 m arms that would put the mass at a radius of "
        f"gyration of {np.sqrt(model_b[0] * INERTIA_KG_M2[0] / f.b[0] / m):.3f} m about x, "
        "beyond what its motors (at 0.145 m from each axis) and a central battery give. Read "
        "as the thrust curve's slope (Table 1 right): roll and pitch need the same factor, "
        f"about {slope_rp:.2f}, near the {collective:.2f} the accelerometers see in the "
        f"collective (section 1). Thrust per rotor: hover {t_hover:.2f} N (T/W at hover 1 by "
        "construction); at the top PWM the model gives {t_top:.2f} N (T/W "
        f"{4 * t_top / (m * GRAVITY_M_S2):.2f}); a curve {slope_rp:.2f}x as steep about hover "
        f"would give {top:.2f} N (T/W {4 * top / (m * GRAVITY_M_S2):.2f}), still enough to "
        "climb and manoeuvre. The plant therefore keeps Table 1's inertia and carries the "
        "result as the roll, pitch and yaw thrust modes' slope (`thrust_slope_*`, "
        "`plant/motors.py`), roll and pitch with their own lags. The collective's slope is "
        "the thrust fit's business (section 1) and is left at 1 here.",
        "",
        "**What the rate data cannot resolve.** Yaw's τ goes to 0: the rotors' spin-up "
        "reaction (a lead) cancels the yaw mode's lag in the gyro; on simulated data with the "
        "reaction off the same fit recovers the yaw lag, so yaw keeps motor_time_constant_s; "
        "its slope is recovered either way (synthetic tests), so it is carried. Roll's b and "
        f"τ are strongly correlated (corr {f.corr_b_tau[0]:.2f}): ACRO's roll manoeuvres do "
        "not separate a larger gain with more lag from a smaller gain with less. On the solo "
        "plant's own synthetic log (`validation/synthetic.py`, ACRO's targets, seed 0) without "
        "turbulence or flapping every roll and pitch number came back within 3 % and the yaw "
        "slope within 5 % (the model without the slew limit and the battery compensation: "
        "slopes 5 % low, 7 SE, roll τ 5 % high); with the preset's turbulence, within 2 SE or "
        "10 % (tests/test_rate_response.py), though pitch τ only because its SE is then about "
        "half its value, and over seeds 0-7 4 of 40 numbers fell outside. A moment "
        "proportional to airspeed biases the fit: the identified flapping coefficient "
        f"({v.get('flapping_n_m_s_m', float('nan')):.3f} N m s/m) on the calm synthetic log "
        "moved pitch τ by about +44 % (4.5 SE) when this was written and left roll's slope "
        "and τ at ±35 %, so the ACRO numbers here may carry such a bias; the rate fit should "
        "take the identified airspeed moment as a known input.",
        "",
    ]
    return out
