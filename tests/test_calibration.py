"""solo-sim calibrate: plant identification from the real Solo log (solo_sim.calibration).

Synthetic records from a known plant check that each fit recovers its parameters; garbage in the
validation window checks that no fit can see it; the real log checks the written files, and that
the committed models/solo/ is what the code produces now.
"""

import contextlib
import math
import tomllib

import numpy as np
import pytest

from solo_sim import calibration as cal
from solo_sim.errors import InputError
from solo_sim.params import GRAVITY_M_S2, MASS_KG
from solo_sim.validation import flightlog

from .conftest import REPO

LOG = REPO / "data" / "solo-flight" / "log171.bin"
COMMITTED = REPO / "models" / "solo" / "calibration.toml"
# The files of models/solo/ that calibrate writes (figures/ is not committed: docs/calibration/
# has them, and calibration.md, for the documentation site).
SOLO_FILES = ("calibration.toml", "calibration.md", "vehicle.toml", "arducopter.parm",
              "vehicle.xml", "README.md")  # fmt: skip


# --------------------------------------------------------------------------------------------
# A synthetic flight from a known plant, in the structure read_records returns


TRUTH = {
    "f_ref": 14.0,  # N
    "accel_z_scale": (0.97, 0.95, 0.92),  # what each IMU's z reads of the true specific force
    "kappa": 0.2,  # 1/s: rotor drag / m
    "wind": (1.5, -0.8),  # m/s N, E
    "bias": (0.05, -0.25),  # m/s², body x, y
    "tau_m": 0.040,  # s, motor lag
    "inertia": (0.0095, 0.016, 0.025),  # kg m²: b = 1 / I
    "d": (0.3, -0.2, 0.1),  # rad/s², constant angular acceleration offsets
    "gyro_density": 0.002,  # rad/s/√Hz, white at the sensor, through the 20 Hz filter
    "accel_density": 0.01,  # m/s²/√Hz, likewise
    "v0": 16.4,
    "r_ohm": 0.025,
    "k_v_per_mah": 7e-4,
    "i0": 2.0,
    "k_i": 0.45,
    "current_lag_s": 0.5,  # s, the logged current's first-order lag behind the draw
    "gnss_sigma": 0.05,  # m/s, white per 5 Hz GPS sample, north and east
    "heading_sigma": 0.01,  # rad, white per 10 Hz MAG sample
    "declination": -0.2,  # rad, magnetic heading - true yaw
}
PARAMS = {
    "RC3_MIN": 1000.0,
    "RC3_MAX": 1900.0,
    "THR_MIN": 130.0,
    "THR_MID": 400.0,
    "MOT_THST_EXPO": 0.8,
    "MOT_THST_MAX": 0.94,
    "MOT_THST_BAT_MAX": 16.8,
    "MOT_THST_BAT_MIN": 12.0,
    "MOT_YAW_HEADROOM": 200.0,
    "INS_GYRO_FILTER": 20.0,
    "INS_ACCEL_FILTER": 20.0,
    "AHRS_TRIM_X": 0.02,
    "AHRS_TRIM_Y": 0.005,
    "AHRS_TRIM_Z": 0.0,
}
# The rate fit runs the firmware's rate loop: the stock Solo gains of the bundled log.
PARAMS |= {
    k: v
    for k, v in flightlog.read_params(flightlog.default_log_path()).items()
    if k.startswith(("STB_", "RATE_", "ATC_", "RC_FEEL"))
}


def _smooth_noise(rng, n, width):
    """Zero-mean noise low-passed by a moving average of ``width`` samples, unit std."""
    x = np.convolve(rng.standard_normal(n + width), np.ones(width) / width, "valid")[:n]
    return x / x.std()


def _lowpass_exact(u, dt, tau):
    """First-order lag of ``u`` on a uniform grid (an independent implementation)."""
    a = math.exp(-dt / tau)
    n = int(12 * tau / dt)
    kernel = (1 - a) * a ** np.arange(n)
    padded = np.concatenate([np.full(n, u[0]), u])
    return np.convolve(padded, kernel / kernel.sum())[n : n + len(u)]


def _butterworth(u, dt, fc):
    """2-pole Butterworth by convolution with its impulse response (unit DC gain)."""
    w = 2 * math.pi * fc
    t = np.arange(int(0.15 / dt)) * dt
    h = math.sqrt(2) * w * np.exp(-w * t / math.sqrt(2)) * np.sin(w * t / math.sqrt(2))
    h /= h.sum()
    padded = np.concatenate([np.full(len(h), u[0]), u])
    return np.convolve(padded, h)[len(h) : len(h) + len(u)]


def _sensor_noise(rng, t, density, fc, shape):
    """White noise of one-sided ``density`` at 1 kHz through the 2-pole Butterworth, sampled at
    the log times ``t``: what a logged IMU channel carries."""
    dt = 0.001
    tf = np.arange(t[0] - 0.2, t[-1] + dt, dt)
    out = np.empty((len(t), shape))
    for i in range(shape):
        w = density * math.sqrt(0.5 / dt) * rng.standard_normal(len(tf))
        out[:, i] = np.interp(t, tf, _butterworth(w, dt, fc))
    return out


def synthetic_records(seed=1):
    rng = np.random.default_rng(seed)
    m, g = MASS_KG, GRAVITY_M_S2
    model = cal.ThrustModel.from_params(PARAMS)
    t = np.arange(85_000, 240_001, 20) / 1000.0  # 50 Hz log times, integer ms
    n = len(t)
    slow = np.arange(n) % 5 == 0  # the 10 Hz records

    # Attitude, velocity, wind: smooth; yaw turns twice round, so wind and bias separate.
    roll = np.radians(8.0) * np.sin(2 * np.pi * 0.11 * t)
    pitch = np.radians(10.0) * np.sin(2 * np.pi * 0.07 * t + 1.0)
    yaw = np.radians(5.0) * (t - t[0])
    v = np.stack([6 * np.sin(2 * np.pi * 0.03 * t), 5 * np.cos(2 * np.pi * 0.045 * t)], -1)
    seg = {
        "ATT": {
            "t_s": t,
            "Roll": np.degrees(roll),
            "Pitch": np.degrees(pitch),
            "Yaw": np.degrees(yaw),
        }
    }
    rot = cal._rotation(seg, t)
    rel = np.concatenate([v - np.array(TRUTH["wind"]), np.zeros((n, 1))], axis=1)
    v_body = np.einsum("nji,nj->ni", rot, rel)
    f_drag = -TRUTH["kappa"] * v_body[:, :2]
    # Vertical balance: the NED specific force is a_down - g with a zero-mean a_down.
    a_down = 1.5 * np.sin(2 * np.pi * 0.3 * t)
    thrust = m * (g - a_down + rot[:, 2, 0] * f_drag[:, 0] + rot[:, 2, 1] * f_drag[:, 1])
    thrust /= rot[:, 2, 2]

    # Torque commands: band-limited noise, silent in a calm hover 132-138 s.
    envelope = np.where((t > 132.0) & (t < 138.0), 0.0, 1.0)
    tau_cmd = np.stack(
        [a * envelope * _smooth_noise(rng, n, 2) for a in (0.08, 0.1, 0.02)], axis=-1
    )
    a = cal.ARM_HALF_M
    c = cal.YAW_COEFFICIENT_M
    mix = np.array([[-a, a, a, -a], [a, -a, a, -a], [c, c, -c, -c], [1, 1, 1, 1.0]])
    rotor = np.linalg.solve(mix, np.concatenate([tau_cmd, thrust[:, None]], -1).T).T

    # Battery: current from the thrusts, voltage from the current; PWM from thrust and voltage.
    curr = TRUTH["i0"] + TRUTH["k_i"] * np.sum(rotor**1.5, axis=-1)
    curr_logged = _lowpass_exact(curr, 0.02, TRUTH["current_lag_s"])
    used = 400.0 + np.concatenate([[0.0], np.cumsum(0.5 * (curr[1:] + curr[:-1]) * np.diff(t))])
    used /= 3.6
    volt = TRUTH["v0"] - TRUTH["r_ohm"] * curr - TRUTH["k_v_per_mah"] * used
    pwm = model.pwm_for(rotor, volt[:, None], TRUTH["f_ref"])

    # Rotational dynamics at 4 kHz from the torque the logged PWM implies (linear between
    # samples, one loop late), the motor lag, then the gyro's Butterworth; sampled at t.
    torque = cal.body_torques(TRUTH["f_ref"] * model.shape(pwm, volt[:, None]))
    dt = 0.00025
    tf = np.arange(int(t[0] * 4000), int(t[-1] * 4000) + 1) / 4000.0
    gyro = []
    for ax in range(3):
        u = np.interp(tf - cal.LOOP_S, t, torque[:, ax])
        wdot = _lowpass_exact(u, dt, TRUTH["tau_m"]) / TRUTH["inertia"][ax] + TRUTH["d"][ax]
        omega = np.concatenate([[0.0], np.cumsum(0.5 * (wdot[1:] + wdot[:-1]) * dt)])
        gyro.append(np.interp(t, tf, _butterworth(omega, dt, PARAMS["INS_GYRO_FILTER"])))
    gyro = np.stack(gyro, -1)

    f_true_z = -thrust / m
    # On the ground before arming (10 Hz): the idle draw alone, the pack at rest.
    tg = np.arange(10.0, 72.5, 0.1)
    records = {
        "RCOU": {"t_s": t, **{f"Ch{i + 1}": pwm[:, i] for i in range(4)}},
        "CURR": {
            "t_s": np.concatenate([tg, t[slow]]),
            "Volt": 100
            * np.concatenate(
                [np.full(len(tg), TRUTH["v0"]), volt[slow] + 0.01 * rng.standard_normal(slow.sum())]
            ),
            "Curr": 100
            * np.concatenate(
                [
                    TRUTH["i0"] + 0.03 * rng.standard_normal(len(tg)),
                    curr_logged[slow] + 0.1 * rng.standard_normal(slow.sum()),
                ]
            ),
            "CurrTot": np.concatenate([np.zeros(len(tg)), used[slow]]),
        },
        "ATT": {k: v[slow] for k, v in seg["ATT"].items()} | {"Yaw": np.degrees(yaw[slow]) % 360},
        "NTUN": {"t_s": t[slow], "VelX": 100 * v[slow, 0], "VelY": 100 * v[slow, 1]},
        # The rate fit's inputs (its own recovery is tests/test_rate_response.py's): targets and
        # rates as the gyro's, in cd/s.
        "RATE": {"t_s": t[slow]}
        | {k: np.degrees(gyro[slow, i]) * 100 for i, k in enumerate(("RDes", "PDes", "YDes"))}
        | {k: np.degrees(gyro[slow, i]) * 100 for i, k in enumerate(("R", "P", "Y"))}
        | {k: np.zeros(slow.sum()) for k in ("ROut", "POut", "YOut")},
        "EKF1": {"t_s": t[slow], "VN": v[slow, 0], "VE": v[slow, 1]},
    }
    # GPS at 5 Hz (boot times in the records' t_s), velocity with white noise.
    gps = np.arange(n) % 10 == 0
    vg = v[gps] + TRUTH["gnss_sigma"] * rng.standard_normal((gps.sum(), 2))
    records["GPS"] = {
        "t_s": t[gps],
        "Spd": np.hypot(vg[:, 0], vg[:, 1]),
        "GCrs": np.degrees(np.arctan2(vg[:, 1], vg[:, 0])) % 360.0,
    }
    # MAG at 10 Hz: a field 60 deg below north, turned by the declination and the heading noise.
    m_psi = TRUTH["declination"] + TRUTH["heading_sigma"] * rng.standard_normal(slow.sum())
    b_ned = np.stack([np.cos(m_psi), -np.sin(m_psi), np.full_like(m_psi, math.tan(1.05))], -1)
    b_body = 500.0 * np.einsum("nji,nj->ni", rot[slow], b_ned)
    records["MAG"] = {"t_s": t[slow], **{f"Mag{a}": b_body[:, i] for i, a in enumerate("XYZ")}}
    for name, scale in zip(cal.IMUS, TRUTH["accel_z_scale"], strict=True):
        acc = np.stack(
            [f_drag[:, 0] + TRUTH["bias"][0], f_drag[:, 1] + TRUTH["bias"][1], scale * f_true_z], -1
        )
        acc = acc + _sensor_noise(rng, t, TRUTH["accel_density"], PARAMS["INS_ACCEL_FILTER"], 3)
        gy = gyro + _sensor_noise(rng, t, TRUTH["gyro_density"], PARAMS["INS_GYRO_FILTER"], 3)
        records[name] = {
            "t_s": t,
            "GyrX": gy[:, 0],
            "GyrY": gy[:, 1],
            "GyrZ": gy[:, 2],
            "AccX": acc[:, 0],
            "AccY": acc[:, 1],
            "AccZ": acc[:, 2],
        }
    return records


@pytest.fixture(scope="module")
def synthetic_fit():
    return cal.fit_all(synthetic_records(), PARAMS).entries


@pytest.mark.parametrize(
    ("entry", "expected", "tolerance"),
    [
        ("rotor_ref_thrust_n", TRUTH["f_ref"], 0.02 * TRUTH["f_ref"]),
        ("accel_z_gravity_scale", 1 / np.mean(TRUTH["accel_z_scale"]), 0.005),
        ("rotor_drag_n_s_m", TRUTH["kappa"] * MASS_KG, 0.05 * TRUTH["kappa"] * MASS_KG),
        ("wind_mean_n_m_s", TRUTH["wind"][0], 0.15),
        ("wind_mean_e_m_s", TRUTH["wind"][1], 0.15),
        ("accel_bias_x_m_s2", TRUTH["bias"][0], 0.02),
        ("accel_bias_y_m_s2", TRUTH["bias"][1], 0.02),
        ("motor_time_constant_s", TRUTH["tau_m"], 0.003),
        ("inertia_xx_kg_m2", TRUTH["inertia"][0], 0.02 * TRUTH["inertia"][0]),
        ("inertia_yy_kg_m2", TRUTH["inertia"][1], 0.02 * TRUTH["inertia"][1]),
        ("inertia_zz_kg_m2", TRUTH["inertia"][2], 0.05 * TRUTH["inertia"][2]),
        ("gyro_noise_density_rad_s_rthz", TRUTH["gyro_density"], 0.1 * TRUTH["gyro_density"]),
        ("accel_noise_density_m_s2_rthz", TRUTH["accel_density"], 0.1 * TRUTH["accel_density"]),
        ("battery_open_circuit_v", TRUTH["v0"], 0.05),
        ("battery_internal_resistance_ohm", TRUTH["r_ohm"], 0.005),
        ("battery_discharge_v_per_mah", TRUTH["k_v_per_mah"], 0.05 * TRUTH["k_v_per_mah"]),
        ("battery_current_idle_a", TRUTH["i0"], 0.02),
        ("battery_current_coefficient_a_per_n1p5", TRUTH["k_i"], 0.03 * TRUTH["k_i"]),
        ("battery_current_sensor_lag_s", TRUTH["current_lag_s"], 0.1),
        ("ekf_accel_bias_x_m_s2", TRUTH["bias"][0], 0.02),
        ("ekf_accel_bias_y_m_s2", TRUTH["bias"][1], 0.02),
        ("gnss_velocity_noise_m_s", TRUTH["gnss_sigma"], 0.1 * TRUTH["gnss_sigma"]),
        ("compass_heading_noise_rad", TRUTH["heading_sigma"], 0.1 * TRUTH["heading_sigma"]),
        ("compass_heading_offset_rad", TRUTH["declination"], 0.005),
    ],
)
def test_synthetic_plant_is_recovered(synthetic_fit, entry, expected, tolerance):
    e = synthetic_fit[entry]
    assert abs(e.value - expected) <= tolerance, (entry, e.value, expected)
    assert e.std is not None and 0.0 < e.std < 5 * tolerance, (entry, e.std)


def with_flapping(records, k_flap):
    """``records`` flown with a blade-flapping moment k_f s (-v_y, v_x, 0) (aero.py's form) that
    the motors cancel: RCOU gains the opposing torque, the gyro (the net moment) is unchanged."""
    model = cal.ThrustModel.from_params(PARAMS)
    out = {k: dict(v) for k, v in records.items()}
    rc, t = records["RCOU"], records["RCOU"]["t_s"]
    volt = np.interp(t, records["CURR"]["t_s"], records["CURR"]["Volt"] / 100.0)[:, None]
    pwm = np.stack([rc[f"Ch{i}"] for i in range(1, 5)], -1)
    thrust = TRUTH["f_ref"] * model.shape(pwm, volt)
    s = np.mean(np.sqrt(thrust / (MASS_KG * GRAVITY_M_S2 / 4.0)), -1)
    v = np.stack([records["NTUN"][c] / 100.0 for c in ("VelX", "VelY")], -1)
    v = np.stack([np.interp(t, records["NTUN"]["t_s"], x) for x in v.T], -1) - TRUTH["wind"]
    rot = cal._rotation(records, t)
    vb = np.einsum("nji,nj->ni", rot, np.concatenate([v, np.zeros((len(t), 1))], -1))
    moment = k_flap * s[:, None] * np.stack([-vb[:, 1], vb[:, 0]], -1)
    a = cal.ARM_HALF_M
    # Rotor thrust changes giving roll and pitch torque -M with no yaw or total thrust change.
    d = -moment / (4 * a)
    delta = np.stack([-d[:, 0] + d[:, 1], d[:, 0] - d[:, 1], d[:, 0] + d[:, 1], -d[:, 0] - d[:, 1]])
    new = model.pwm_for(thrust + delta.T, volt, TRUTH["f_ref"])
    out["RCOU"] = {"t_s": t, **{f"Ch{i + 1}": new[:, i] for i in range(4)}}
    return out


@pytest.mark.parametrize("k_flap", [0.0, 0.08])
def test_synthetic_flapping_is_recovered_by_both_windows(k_flap):
    records = with_flapping(synthetic_records(), k_flap)
    model = cal.ThrustModel.from_params(PARAMS)
    fit = cal.fit_flapping(records, model, TRUTH["f_ref"], TRUTH["wind"])
    e = fit.entries["flapping_n_m_s_m"]
    acro = fit.detail["flapping"]["acro"]
    assert e.std is not None and 0.0 < e.std < 0.01, e.std
    for value, sd in ((e.value, e.std), (acro["p"][0], acro["std"][0])):
        assert abs(value - k_flap) <= max(2 * sd, 0.05 * k_flap), (value, sd, k_flap)
    # In the units of the plant's torque model: a plant with half the curve's torque per PWM
    # needs half the moment to explain the same PWMs.
    half = cal.fit_flapping(records, model, TRUTH["f_ref"], TRUTH["wind"], torque_scale=(0.5, 0.5))
    assert half.entries["flapping_n_m_s_m"].value == pytest.approx(
        0.5 * e.value, rel=1e-9, abs=1e-12
    )
    # Flying forward pitches the nose up: the motors hold nose-down torque at positive v_x.
    rows = fit.detail["flapping"]["loiter"]["rows"]
    if k_flap > 0:
        assert np.corrcoef(rows["sv"][:, 0], rows["torque"][:, 1])[0, 1] < -0.5


def with_gusts(records, w20, airspeed_m_s, k_flap, seed=3):
    """``records`` flown at a constant airspeed through Dryden turbulence of intensity ``w20``
    (the plant's own generator), the motors holding the gusts' moment (aero.py's two paths)
    exactly at the rotors: the command leads it by the motor lag; the gyro is unchanged."""
    from solo_sim.params import ARM_LENGTH_M
    from solo_sim.plant.aero import gust_span_m
    from solo_sim.plant.config import SOLO_ASSUMED
    from solo_sim.plant.wind import WindConfig, sample_wind

    model = cal.ThrustModel.from_params(PARAMS)
    out = {k: dict(v) for k, v in records.items()}
    t = records["RCOU"]["t_s"]
    volt = np.interp(t, records["CURR"]["t_s"], records["CURR"]["Volt"] / 100.0)[:, None]
    pwm = np.stack([records["RCOU"][f"Ch{i}"] for i in range(1, 5)], -1)
    thrust = TRUTH["f_ref"] * model.shape(pwm, volt)
    cfg = WindConfig(turbulence_w20_m_s=w20, airspeed_m_s=airspeed_m_s)
    span = gust_span_m("x", ARM_LENGTH_M)
    g = sample_wind(cfg, float(t[1] - t[0]), len(t), np.random.default_rng(seed), span)
    yaw = np.interp(t, records["ATT"]["t_s"], np.unwrap(np.radians(records["ATT"]["Yaw"])))
    c, s = np.cos(yaw), np.sin(yaw)
    body = [(c * g[:, k] + s * g[:, k + 1], -s * g[:, k] + c * g[:, k + 1]) for k in (0, 3)]
    (gx, gy), (gp, gq) = body
    k_pq = 2 * SOLO_ASSUMED["rotor_thrust_per_inflow_n_s_m"][0] * ARM_LENGTH_M**2
    moment = np.stack([k_flap * gy + k_pq * gp, -k_flap * gx + k_pq * gq], -1)
    held = -(moment + TRUTH["tau_m"] * np.gradient(moment, t, axis=0))
    d = held / (4 * cal.ARM_HALF_M)
    delta = np.stack([-d[:, 0] + d[:, 1], d[:, 0] - d[:, 1], d[:, 0] + d[:, 1], -d[:, 0] - d[:, 1]])
    new = model.pwm_for(thrust + delta.T, volt, TRUTH["f_ref"])
    out["RCOU"] = {"t_s": t, **{f"Ch{i + 1}": new[:, i] for i in range(4)}}
    te = records["EKF1"]["t_s"]
    out["EKF1"] = {
        "t_s": te,
        "VN": np.full(te.size, TRUTH["wind"][0] + airspeed_m_s),
        "VE": np.full(te.size, TRUTH["wind"][1]),
    }
    return out


@pytest.mark.parametrize("w20", [4.0, 8.0])
def test_synthetic_turbulence_intensity_is_recovered(w20):
    # The synthetic plant's own torque noise and sampling leave a floor of about 1.4 m/s (gusts
    # off), which adds in quadrature; 4 and 8 m/s are recovered within 10 %.
    model = cal.ThrustModel.from_params(PARAMS)
    records = with_gusts(synthetic_records(), w20, 3.0, 0.08)
    fit = cal.fit_turbulence(records, model, TRUTH["f_ref"], TRUTH["wind"], 0.08,
                             TRUTH["inertia"][:2], TRUTH["tau_m"])  # fmt: skip
    e = fit.entries["turbulence_w20_m_s"]
    assert e.value == pytest.approx(w20, rel=0.1)
    assert e.std is not None and 0.0 < e.std < 0.1 * w20
    calm = fit.detail["turbulence"]["calm_w20"]
    assert calm == pytest.approx(w20, rel=0.2)  # two segments only


def test_turbulence_fit_without_gusts_reads_only_the_floor():
    model = cal.ThrustModel.from_params(PARAMS)
    records = with_gusts(synthetic_records(), 0.0, 3.0, 0.08)
    fit = cal.fit_turbulence(records, model, TRUTH["f_ref"], TRUTH["wind"], 0.08,
                             TRUTH["inertia"][:2], TRUTH["tau_m"])  # fmt: skip
    assert fit.entries["turbulence_w20_m_s"].value < 2.0


def test_synthetic_parameters_come_from_params(synthetic_fit):
    assert synthetic_fit["pwm_min_us"].value == 1117.0
    assert synthetic_fit["hover_throttle"].value == 0.4
    assert synthetic_fit["thrust_expo"].method == "PARM MOT_THST_EXPO"
    assert synthetic_fit["thrust_expo"].std is None


# --------------------------------------------------------------------------------------------
# The validation window cannot reach a fit


@pytest.fixture(scope="module")
def real_records():
    return flightlog.read_records(LOG, cal.RECORD_TYPES)


@pytest.fixture(scope="module")
def real_params():
    return flightlog.read_params(LOG)


def _garbage(records):
    """Every value with 150 <= t_s <= 217.2 replaced by NaN or a huge number (times kept)."""
    lo, hi = cal.VALIDATION_WINDOW_S
    out = {}
    for rtype, cols in records.items():
        t = cols["t_s"]
        inside = (t >= lo) & (t <= hi)
        new = {}
        for i, (c, v) in enumerate(cols.items()):
            v = np.array(v, dtype=float)
            if c != "t_s":
                v[inside] = np.nan if i % 2 else 1e300
            new[c] = v
        out[rtype] = new
    return out


def test_validation_window_garbage_leaves_every_entry_bit_identical(real_records, real_params):
    clean = cal.fit_all(real_records, real_params)
    garbage = _garbage(real_records)
    dirty = cal.fit_all(garbage, real_params)
    assert list(dirty.entries) == list(clean.entries)
    for name, e in clean.entries.items():
        assert dirty.entries[name] == e, name  # value, std, unit, windows, method, quality
    # The garbage is really there: the validation check, which reads that window, sees it.
    with np.errstate(all="ignore"):
        checks = cal.validate(garbage, dirty)
    assert not np.isfinite(checks["thrust"]["rms"])
    assert np.isfinite(cal.validate(real_records, clean)["thrust"]["rms"])


def test_fit_samples_never_returns_the_validation_window(real_records):
    with pytest.raises(ValueError, match="not a fit window"):
        cal.fit_samples(real_records, cal.VALIDATION_WINDOW_S)
    lo, hi = cal.VALIDATION_WINDOW_S
    for w in cal.FIT_WINDOWS_S:
        for rtype, cols in cal.fit_samples(real_records, w).items():
            t = cols["t_s"]
            assert not np.any((t >= lo) & (t <= hi)), rtype
            assert np.all((t >= w[0]) & (t <= w[1])), rtype


# --------------------------------------------------------------------------------------------
# The real log


@pytest.fixture(scope="module")
def real_run(tmp_path_factory):
    """``solo-sim calibrate data/solo-flight/log171.bin`` run from the repository's root, as
    models/solo/ was made (the command line is in its files)."""
    out = tmp_path_factory.mktemp("calibration")
    messages = []
    with contextlib.chdir(REPO):
        toml_path, md_path = cal.calibrate(LOG.relative_to(REPO), out, progress=messages.append)
    return out, toml_path, md_path, messages


def test_calibrate_writes_toml_report_and_figures(real_run):
    out, toml_path, md_path, messages = real_run
    assert toml_path == out / "calibration.toml" and md_path == out / "calibration.md"
    assert messages and messages[-1].startswith("wrote ")
    md = md_path.read_text(encoding="utf-8")
    for figure in ("thrust", "actuation_r2", "actuation_fit", "noise", "drag", "battery"):
        assert (out / "figures" / f"{figure}.png").stat().st_size > 0
        assert (out / "figures" / f"{figure}.svg").stat().st_size > 0
        assert f"figures/{figure}.png" in md
    assert "cannot resolve" in md and "## Validation" in md
    # Written atomically: no temporary file is left behind.
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]


def test_every_required_entry_is_present_and_finite(real_run):
    doc = tomllib.loads(real_run[1].read_text(encoding="utf-8"))
    meta = doc.pop("meta")
    assert meta["log_file"] == "log171.bin"
    assert meta["firmware"] == "APM:Copter V3.3-dev (ae3192b8)"
    assert meta["fit_windows_s"] == [list(w) for w in cal.FIT_WINDOWS_S]
    assert meta["validation_window_s"] == list(cal.VALIDATION_WINDOW_S)
    assert meta["mass_kg"] == MASS_KG and meta["generator"] == "solo-sim calibrate"
    assert set(cal.REQUIRED_ENTRIES) <= set(doc)
    for name, e in doc.items():
        assert set(e) >= {"value", "unit", "windows_s", "method", "quality"}, name
        assert math.isfinite(e["value"]), name
        if e["method"].startswith("PARM "):
            assert "std" not in e, name
        else:
            assert math.isfinite(e["std"]) and e["std"] >= 0.0, name
        for lo, hi in e["windows_s"]:
            assert [lo, hi] in meta["fit_windows_s"] or [lo, hi] in (
                list(cal.CALM_WINDOW_S),
                list(cal.DISARMED_WINDOW_S),
            ), name


def test_reference_thrust_reproduces_the_logged_hover(real_run, real_records):
    values = cal.load_calibration(real_run[1])
    model = cal.ThrustModel(
        values["pwm_min_us"],
        values["pwm_max_us"],
        values["thrust_expo"],
        values["thrust_max_fraction"],
        values["battery_v_max"],
    )
    loiter = cal.fit_samples(real_records, cal.LOITER_WINDOW_S)
    pwm = np.median(np.stack([loiter["RCOU"][f"Ch{i}"] for i in range(1, 5)]))
    volt = np.mean(loiter["CURR"]["Volt"]) / 100.0
    assert values["hover_pwm_us"] == pwm
    total = 4 * values["rotor_ref_thrust_n"] * float(model.shape(pwm, volt))
    assert total == pytest.approx(MASS_KG * GRAVITY_M_S2, rel=0.10)


def test_load_calibration_round_trips(real_run):
    toml_path = real_run[1]
    values = cal.load_calibration(toml_path)
    doc = tomllib.loads(toml_path.read_text(encoding="utf-8"))
    assert values == {k: v["value"] for k, v in doc.items() if k != "meta"}
    assert all(isinstance(v, float) for v in values.values())


@pytest.mark.parametrize("name", SOLO_FILES)
def test_committed_solo_folder_is_what_the_code_produces(real_run, name):
    """models/solo/ is ``solo-sim calibrate data/solo-flight/log171.bin --out models/solo``
    byte for byte; the documentation's copy of the report is the same report."""
    committed = (COMMITTED.parent / name).read_bytes()
    assert committed == (real_run[0] / name).read_bytes(), f"rerun calibrate: {name} drifted"
    if name == "calibration.md":
        assert (REPO / "docs" / "calibration" / name).read_bytes() == committed


# --------------------------------------------------------------------------------------------
# Bad input


def test_missing_log_is_an_input_error(tmp_path):
    path = tmp_path / "nope.bin"
    with pytest.raises(InputError) as e:
        cal.calibrate(path, tmp_path / "out", progress=lambda s: None)
    assert str(path) in str(e.value) and "\n" not in str(e.value)
    assert not (tmp_path / "out" / "calibration.toml").exists()


def test_text_file_is_an_input_error(tmp_path):
    path = tmp_path / "notes.txt"
    path.write_text("this is not a flight log\n")
    with pytest.raises(InputError) as e:
        cal.calibrate(path, tmp_path / "out", progress=lambda s: None)
    assert str(e.value).startswith(f"{path}: not an ArduPilot DataFlash log (")
    assert "\n" not in str(e.value)


def _write_without(tmp_path, source, drop):
    doc = source.read_text(encoding="utf-8").split("\n\n")
    kept = [block for block in doc if not block.startswith(f"[{drop}]")]
    path = tmp_path / "partial.toml"
    path.write_text("\n\n".join(kept), encoding="utf-8")
    return path


def test_load_calibration_names_a_missing_entry(tmp_path, real_run):
    path = _write_without(tmp_path, real_run[1], "rotor_ref_thrust_n")
    with pytest.raises(InputError) as e:
        cal.load_calibration(path)
    assert str(path) in str(e.value) and "rotor_ref_thrust_n" in str(e.value)


def test_load_calibration_rejects_a_non_finite_value(tmp_path, real_run):
    text = real_run[1].read_text(encoding="utf-8")
    start = text.index("[motor_time_constant_s]\nvalue = ")
    end = text.index("\n", start + len("[motor_time_constant_s]\n"))
    path = tmp_path / "nan.toml"
    path.write_text(text[:start] + "[motor_time_constant_s]\nvalue = nan" + text[end:])
    with pytest.raises(InputError) as e:
        cal.load_calibration(path)
    assert str(path) in str(e.value) and "motor_time_constant_s" in str(e.value)


def test_load_calibration_of_a_missing_file(tmp_path):
    path = tmp_path / "absent.toml"
    with pytest.raises(InputError) as e:
        cal.load_calibration(path)
    assert str(e.value) == f"{path}: no such calibration file"


def test_idle_current_is_the_disarmed_draw_not_an_extrapolation():
    records = synthetic_records()
    ground = records["CURR"]["t_s"] < cal.DISARMED_WINDOW_S[1]
    e = cal.fit_all(records, PARAMS).entries["battery_current_idle_a"]
    assert e.value == pytest.approx(np.mean(records["CURR"]["Curr"][ground]) / 100.0)
    assert e.windows_s == (cal.DISARMED_WINDOW_S,)
    flight_only = {**records, "CURR": {k: v[~ground] for k, v in records["CURR"].items()}}
    with pytest.raises(InputError, match="no CURR records before arming"):
        cal.fit_all(flight_only, PARAMS)
