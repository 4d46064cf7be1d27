"""The plant a scenario flies: ``[plant]`` in a scenario file, the ``paper`` and ``solo`` presets.

The ``paper`` preset is the paper's idealised plant (Section II): "+" geometry, thrust that appears
the instant it is asked for (Eq. 6 inverted), the true attitude handed to the controller, still
air. It is the default, and every stage of the pipeline is the identity on it.

The ``solo`` preset is the real 3DR Solo as far as its firmware (3drobotics/ardupilot-solo,
ArduCopter 3.3) and its flight log (``data/solo-flight/log171.bin``) say: X frame in ArduCopter's
Quad-X motor order, the firmware's mixer and thrust curve to PWM, a motor lag, a battery that sags,
an IMU with noise, bias and the 20 Hz gyro low-pass, an attitude estimator, wind, rotor drag and
blade flapping. Its identified numbers come from ``models/solo/calibration.toml``, written by
``solo-sim calibrate``; the numbers the log cannot determine are set here, each with its source.

Every element can be switched or overridden in the same table, e.g.::

    [plant]
    preset = "solo"
    estimator = "truth"          # hand the controller the true attitude
    turbulence_w20_m_s = 0.0     # still air apart from the mean wind
"""

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from .. import params
from ..errors import InputError
from .wind import WindConfig

PRESETS = ("paper", "solo")
FRAMES = ("plus", "x")
ALLOCATIONS = ("paper", "firmware")
ESTIMATORS = ("truth", "complementary")


@dataclass(frozen=True)
class FirmwareMotors:
    """The firmware's motor output stage and the thrust it produces (per rotor).

    PWM range, thrust-curve exponent, top-of-range fraction and battery limits are the log's PARM
    values; ``ref_thrust_n`` (the thrust at the top PWM at ``battery_v_max``) is fitted by
    ``solo-sim calibrate``. Thrust model, the inverse of the firmware's
    ``apply_thrust_curve_and_volt_scaling``: x = (pwm - pwm_min) / ((pwm_max - pwm_min) s_max)
    · V / V_max, T = F_ref ((1 - e) x + e x²).
    """

    pwm_min_us: float = 1117.0
    pwm_max_us: float = 1900.0
    thrust_expo: float = 0.8
    thrust_max_fraction: float = 0.94
    battery_v_max: float = 16.8
    battery_v_min: float = 12.0
    ref_thrust_n: float = 9.0
    yaw_headroom_us: float = 200.0  # MOT_YAW_HEADROOM


@dataclass(frozen=True)
class Battery:
    """V = V0 - k_dis · used - R · I, I = I0 + k_I Σ T^1.5 (fitted by ``solo-sim calibrate``)."""

    open_circuit_v: float = 16.4
    internal_resistance_ohm: float = 0.02
    discharge_v_per_mah: float = 0.0
    current_idle_a: float = 1.0
    current_coefficient_a_per_n1p5: float = 0.5
    used_mah: float = 0.0  # charge already drawn at t = 0


@dataclass(frozen=True)
class PlantConfig:
    """Every element of the plant; ``preset`` names where the defaults came from."""

    preset: str = "paper"
    frame: str = "plus"
    allocation: str = "paper"
    motors: FirmwareMotors = FirmwareMotors()
    # Principal moments (kg m², FRD x, y, z) replacing Table 1's; None: Table 1 (the model file).
    inertia_kg_m2: tuple[float, float, float] | None = None
    motor_time_constant_s: float = 0.0  # 0: thrust follows the command within the physics step
    # The roll and pitch thrust modes' own lags (s; None: motor_time_constant_s, which the
    # collective and yaw modes keep) and their differential thrust relative to the thrust
    # model's (the slope of thrust vs PWM the roll and pitch differentials see; plant/motors.py).
    motor_time_constant_roll_s: float | None = None
    motor_time_constant_pitch_s: float | None = None
    thrust_slope_roll: float = 1.0
    thrust_slope_pitch: float = 1.0
    thrust_slope_yaw: float = 1.0  # the yaw mode's (its lag stays motor_time_constant_s)
    rotor_inertia_kg_m2: float = 0.0  # spin-up reaction torque; 0: none
    hover_rotor_speed_rad_s: float = 525.0
    latency_s: float = 0.0  # from sensing to the PWM reaching the motors
    battery: Battery | None = None  # None: constant V_max
    imu: bool = False
    gyro_noise_density_rad_s_rthz: float = 0.0
    accel_noise_density_m_s2_rthz: float = 0.0
    gyro_bias_std_rad_s: float = 0.0
    gyro_lowpass_hz: float = 0.0  # 0: no filter
    accel_lowpass_hz: float = 0.0
    # The accelerometer's constant offset (m/s², FRD): the estimate tilts by about b / g.
    accel_bias_m_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # Subtracted from the estimate's roll, pitch, yaw (rad) before the controller sees it, as
    # the firmware subtracts AHRS_TRIM_X/Y/Z (estimator.py); only with the estimator on.
    ahrs_trim_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    estimator: str = "truth"
    estimator_kp_1_s: float = 0.2
    estimator_ki_1_s2: float = 0.01
    # The complementary estimator's aiding sensors (estimator.py).
    gnss_rate_hz: float = 5.0
    gnss_delay_s: float = 0.0
    gnss_velocity_noise_m_s: float = 0.0  # white, per sample, each NED axis
    compass_rate_hz: float = 10.0
    compass_heading_noise_rad: float = 0.0  # white, per sample
    wind: WindConfig = WindConfig()
    rotor_drag_n_s_m: float = 0.0
    flapping_n_m_s_m: float = 0.0
    # -dT/dV_c per rotor at hover, N per m/s: the path of the air's rotation to the attitude.
    rotor_thrust_per_inflow_n_s_m: float = 0.0
    # The firmware's altitude loop holds the height (Loiter, AltHold): the PD altitude hold of
    # [thrust] is on whatever the scenario says. The paper's u_z = m g / (cos φ cos θ) alone
    # leaves the height to the thrust model's errors, which the firmware's resting-voltage
    # compensation and the battery's sag make real.
    altitude_hold: bool = False
    calibration: str = ""  # the calibration file the solo numbers came from

    @property
    def is_paper(self) -> bool:
        """True when every stage is the identity (the paper's plant, bit for bit)."""
        return self == PAPER

    @property
    def rotor_layout(self) -> str:
        """The model's rotor order (``vehicle.ROTOR_LAYOUTS``): the + frame behind the paper's
        Eq. 6 is the paper's order; behind the firmware's mixer it is ArduCopter's Quad +."""
        if self.frame == "plus" and self.allocation == "firmware":
            return "arducopter_plus"
        return self.frame

    @property
    def axis_time_constants_s(self) -> tuple[float, float]:
        """The roll and pitch modes' lags (s), motor_time_constant_s where not set."""
        own = (self.motor_time_constant_roll_s, self.motor_time_constant_pitch_s)
        return tuple(self.motor_time_constant_s if t is None else t for t in own)  # type: ignore[return-value]

    @property
    def has_air(self) -> bool:
        w = self.wind
        return bool(any(w.mean_ned_m_s) or w.turbulence_w20_m_s > 0.0 or self.rotor_drag_n_s_m
                    or self.flapping_n_m_s_m)  # fmt: skip


PAPER = PlantConfig()

# Numbers of the solo preset that the log cannot determine, with their sources.
SOLO_ASSUMED: dict[str, tuple[Any, str]] = {
    "latency_s": (
        0.001,
        "assumed: the rate loop reads the gyro and writes the motors in one 2.5 ms loop "
        "(ArduCopter fast_loop), and the ESCs update at RC_SPEED = 490 Hz (log PARM): about "
        "1 ms on average",
    ),
    "rotor_inertia_kg_m2": (
        2.5e-5,
        "assumed: a 10 in propeller of about 13 g plus the motor bell (thin-rod estimate "
        "m L^2 / 12 with L = 0.254 m gives 7e-5 for a uniform blade; mass is concentrated "
        "near the hub, so about a third of it)",
    ),
    "hover_rotor_speed_rad_s": (
        525.0,
        "derived: T = C_T rho n^2 D^4 at hover (3.68 N per rotor, Table 1's mass) with the "
        "UIUC APC 10x4.7 SF static C_T 0.11 (the model card's source for c), D = 0.254 m and "
        "rho = 1.15 kg/m^3 (the log's 588 m field elevation) gives n = 84 rev/s",
    ),
    "gyro_bias_std_rad_s": (
        0.003,
        "assumed: ArduCopter calibrates the gyros at every boot on the ground; 0.003 rad/s "
        "(0.17 deg/s) is the residual of an MPU-6000 after that calibration, drawn per run",
    ),
    "accel_lowpass_hz": (20.0, "log PARM INS_ACCEL_FILTER"),
    "gyro_lowpass_hz": (20.0, "log PARM INS_GYRO_FILTER (2-pole Butterworth, as the firmware)"),
    "estimator_kp_1_s": (
        0.2,
        "assumed: a complementary filter stands in for EKF2; 0.2 1/s is the proportional gain "
        "of ArduPilot's DCM (AHRS_RP_P 0.1 doubled for its two corrections)",
    ),
    "estimator_ki_1_s2": (0.01, "assumed: a gyro-bias integral slow against the attitude loop"),
    "gnss_delay_s": (
        0.2,
        "log PARM EKF_VEL_DELAY = 200 ms: the firmware's own value for how far its GNSS "
        "velocity lags the inertial data (the log cannot time the receiver's solution)",
    ),
    "rotor_thrust_per_inflow_n_s_m": (
        0.31,
        "derived: -dT/dV_c at hover from blade-element momentum theory (Leishman, Principles "
        "of Helicopter Aerodynamics, 2nd ed.: momentum theory in climb, ch. 2, C_T = 2 λ_i "
        "(λ_c + λ_i); blade element theory, ch. 3, C_T = (σa/2)(θ_75/3 - λ/2)), which give "
        "dC_T/dλ_c = -2 λ_h k / (k + 4 λ_h), k = σa/4; "
        "with the hover thrust 3.68 N, rho 1.15 kg/m^3, R 0.127 m, Ω 525 rad/s "
        "(hover_rotor_speed_rad_s): C_T 0.0142, λ_h 0.084; σa/2 = 0.60 from C_T at the APC "
        "10x4.7's θ_75 = 0.197 rad (4.7 in of pitch); so dT/dV_c = dC_T/dλ_c ρ A ΩR "
        "= -0.31 N per m/s",
    ),
}


@lru_cache(maxsize=8)
def _solo_preset(calibration_path: Path, stamp: tuple[int, int] | None) -> PlantConfig:
    """The solo preset from ``calibration_path``; ``stamp`` (the file's mtime and size) is in the
    cache's key so that a calibration file edited in a running process is read again."""
    from ..calibration import load_calibration

    c = load_calibration(calibration_path)
    a = {k: v for k, (v, _) in SOLO_ASSUMED.items()}
    return PlantConfig(
        preset="solo",
        frame="x",
        allocation="firmware",
        motors=FirmwareMotors(
            pwm_min_us=c["pwm_min_us"],
            pwm_max_us=c["pwm_max_us"],
            thrust_expo=c["thrust_expo"],
            thrust_max_fraction=c["thrust_max_fraction"],
            battery_v_max=c["battery_v_max"],
            battery_v_min=c["battery_v_min"],
            ref_thrust_n=c["rotor_ref_thrust_n"],
        ),
        # Table 1's inertia, and the rate fit's effectiveness carried as the roll, pitch and
        # yaw modes' thrust slope: both axes need the same factor (about 0.35), which is what one
        # thrust curve flatter than the model's does, and 1/b as an inertia would be 2.7-2.8x
        # Table 1's, more than a 1.5 kg, 0.2 m-arm vehicle can have (calibration.md).
        inertia_kg_m2=params.INERTIA_KG_M2,
        motor_time_constant_s=c["motor_time_constant_s"],
        motor_time_constant_roll_s=c["motor_time_constant_roll_s"],
        motor_time_constant_pitch_s=c["motor_time_constant_pitch_s"],
        thrust_slope_roll=c["thrust_slope_roll"],
        thrust_slope_pitch=c["thrust_slope_pitch"],
        thrust_slope_yaw=c["thrust_slope_yaw"],
        rotor_inertia_kg_m2=a["rotor_inertia_kg_m2"],
        hover_rotor_speed_rad_s=a["hover_rotor_speed_rad_s"],
        latency_s=a["latency_s"],
        battery=Battery(
            open_circuit_v=c["battery_open_circuit_v"],
            internal_resistance_ohm=c["battery_internal_resistance_ohm"],
            discharge_v_per_mah=c["battery_discharge_v_per_mah"],
            current_idle_a=c["battery_current_idle_a"],
            current_coefficient_a_per_n1p5=c["battery_current_coefficient_a_per_n1p5"],
        ),
        imu=True,
        gyro_noise_density_rad_s_rthz=c["gyro_noise_density_rad_s_rthz"],
        accel_noise_density_m_s2_rthz=c["accel_noise_density_m_s2_rthz"],
        gyro_bias_std_rad_s=a["gyro_bias_std_rad_s"],
        gyro_lowpass_hz=a["gyro_lowpass_hz"],
        accel_lowpass_hz=a["accel_lowpass_hz"],
        # The offset of the accelerometers EKF1 blends; z is EKF1's to estimate (it does).
        accel_bias_m_s2=(c["ekf_accel_bias_x_m_s2"], c["ekf_accel_bias_y_m_s2"], 0.0),
        ahrs_trim_rad=(c["ahrs_trim_x_rad"], c["ahrs_trim_y_rad"], c["ahrs_trim_z_rad"]),
        estimator="complementary",
        estimator_kp_1_s=a["estimator_kp_1_s"],
        estimator_ki_1_s2=a["estimator_ki_1_s2"],
        gnss_rate_hz=c["gnss_rate_hz"],
        gnss_delay_s=a["gnss_delay_s"],
        # The calibration's σ is horizontal; the receiver's vertical velocity is taken alike.
        gnss_velocity_noise_m_s=c["gnss_velocity_noise_m_s"],
        compass_rate_hz=c["compass_rate_hz"],
        compass_heading_noise_rad=c["compass_heading_noise_rad"],
        wind=WindConfig(
            mean_ned_m_s=(c["wind_mean_n_m_s"], c["wind_mean_e_m_s"], 0.0),
            turbulence_w20_m_s=c["turbulence_w20_m_s"],
        ),
        rotor_drag_n_s_m=c["rotor_drag_n_s_m"],
        rotor_thrust_per_inflow_n_s_m=a["rotor_thrust_per_inflow_n_s_m"],
        flapping_n_m_s_m=c["flapping_n_m_s_m"],
        altitude_hold=True,
        calibration=str(calibration_path),
    )


def preset(name: str, calibration_path: str | Path = "") -> PlantConfig:
    """The named preset; ``solo`` reads ``calibration_path`` (default: the committed file)."""
    if name == "paper":
        return PAPER
    if name == "solo":
        from ..resources import solo_dir

        path = Path(calibration_path) if calibration_path else solo_dir() / "calibration.toml"
        try:
            st = path.stat()
            stamp = (st.st_mtime_ns, st.st_size)
        except OSError:  # load_calibration says why, in its one line
            stamp = None
        return _solo_preset(path, stamp)
    raise InputError(f"--plant: unknown plant {name!r} (known: {', '.join(PRESETS)})")


@dataclass(frozen=True)
class Quantity:
    """A number a plant is built from: its unit (as calibration.toml writes it), its physical
    range [lo, hi] ((lo, hi] with ``lo_open``: a zero there would divide or stop the rotors), and
    whether it is an entry of a calibration file (False: a [plant] key only)."""

    unit: str
    lo: float
    hi: float
    lo_open: bool = False
    calibrated: bool = True


# Every number of a scenario's [plant] table and of a calibration file, by the calibration
# file's entry name (or the [plant] key where the file has none): the one place both doors get
# their ranges from, so a value one refuses the other refuses too.
QUANTITIES: dict[str, Quantity] = {
    "rotor_ref_thrust_n": Quantity("N", 0.1, 100.0),
    "hover_thrust_per_rotor_n": Quantity("N", 0.0, 100.0, lo_open=True),
    "hover_pwm_us": Quantity("us", 500.0, 2500.0),
    "max_thrust_per_rotor_n": Quantity("N", 0.0, 100.0, lo_open=True),
    "pwm_min_us": Quantity("us", 500.0, 2500.0),
    "pwm_max_us": Quantity("us", 500.0, 2500.0),
    "thrust_expo": Quantity("1", 0.0, 1.0),
    "thrust_max_fraction": Quantity("1", 0.0, 1.0, lo_open=True),
    "battery_v_max": Quantity("V", 0.0, 100.0, lo_open=True),
    "battery_v_min": Quantity("V", 0.0, 100.0, lo_open=True),
    "hover_throttle": Quantity("1", 0.0, 1.0, lo_open=True),
    "motor_time_constant_s": Quantity("s", 0.0, 1.0),
    "delay_total_s": Quantity("s", 0.0, 1.0),
    "motor_time_constant_roll_s": Quantity("s", 0.0, 1.0),
    "motor_time_constant_pitch_s": Quantity("s", 0.0, 1.0),
    "thrust_slope_roll": Quantity("1", 0.0, 10.0, lo_open=True),
    "thrust_slope_pitch": Quantity("1", 0.0, 10.0, lo_open=True),
    "thrust_slope_yaw": Quantity("1", 0.0, 10.0, lo_open=True),
    "effectiveness_roll_rad_s2_per_n_m": Quantity("rad/s^2/(N m)", 0.0, 1e5, lo_open=True),
    "effectiveness_pitch_rad_s2_per_n_m": Quantity("rad/s^2/(N m)", 0.0, 1e5, lo_open=True),
    "effectiveness_yaw_rad_s2_per_n_m": Quantity("rad/s^2/(N m)", 0.0, 1e5, lo_open=True),
    "inertia_xx_kg_m2": Quantity("kg m^2", 1e-5, 10.0),
    "inertia_yy_kg_m2": Quantity("kg m^2", 1e-5, 10.0),
    "inertia_zz_kg_m2": Quantity("kg m^2", 1e-5, 10.0),
    **{
        f"gyro_noise_density{axis}_rad_s_rthz": Quantity("rad/s/sqrt(Hz)", 0.0, 1.0)
        for axis in ("", "_x", "_y", "_z")
    },
    **{
        f"accel_noise_density{axis}_m_s2_rthz": Quantity("m/s^2/sqrt(Hz)", 0.0, 10.0)
        for axis in ("", "_x", "_y", "_z")
    },
    "rotor_drag_n_s_m": Quantity("N s/m", 0.0, 10.0),
    "wind_mean_n_m_s": Quantity("m/s", -50.0, 50.0),
    "wind_mean_e_m_s": Quantity("m/s", -50.0, 50.0),
    "accel_bias_x_m_s2": Quantity("m/s^2", -10.0, 10.0),
    "accel_bias_y_m_s2": Quantity("m/s^2", -10.0, 10.0),
    "wind_residual_accel_m_s2": Quantity("m/s^2", 0.0, 100.0),
    # AP_AHRS's trim limit, AP_AHRS_TRIM_LIMIT = 10 deg (AP_AHRS.h)
    "ahrs_trim_x_rad": Quantity("rad", -math.radians(10.0), math.radians(10.0)),
    "ahrs_trim_y_rad": Quantity("rad", -math.radians(10.0), math.radians(10.0)),
    "ahrs_trim_z_rad": Quantity("rad", -math.radians(10.0), math.radians(10.0)),
    "ekf_accel_bias_x_m_s2": Quantity("m/s^2", -10.0, 10.0),
    "ekf_accel_bias_y_m_s2": Quantity("m/s^2", -10.0, 10.0),
    "gnss_velocity_noise_m_s": Quantity("m/s", 0.0, 10.0),
    "gnss_rate_hz": Quantity("Hz", 0.0, 100.0, lo_open=True),
    "compass_heading_noise_rad": Quantity("rad", 0.0, 1.0),
    "compass_heading_offset_rad": Quantity("rad", -3.2, 3.2),
    "compass_rate_hz": Quantity("Hz", 0.0, 100.0, lo_open=True),
    "flapping_n_m_s_m": Quantity("N m s/m", 0.0, 1.0),
    "turbulence_w20_m_s": Quantity("m/s", 0.0, 50.0),
    # A battery at 0 V gives no thrust; its limits are checked against the firmware's below.
    "battery_open_circuit_v": Quantity("V", 0.0, 100.0, lo_open=True),
    "battery_internal_resistance_ohm": Quantity("ohm", 0.0, 1.0),
    "battery_discharge_v_per_mah": Quantity("V/mAh", 0.0, 1.0),
    "battery_current_idle_a": Quantity("A", 0.0, 500.0),
    "battery_current_coefficient_a_per_n1p5": Quantity("A/N^1.5", 0.0, 10.0),
    "battery_current_sensor_lag_s": Quantity("s", 0.0, 10.0),
    "accel_z_gravity_scale": Quantity("1", 0.5, 2.0),
    # [plant] only: the numbers the log cannot determine (SOLO_ASSUMED).
    "rotor_inertia_kg_m2": Quantity("kg m^2", 0.0, 1e-2, calibrated=False),
    "hover_rotor_speed_rad_s": Quantity("rad/s", 0.0, 1e4, lo_open=True, calibrated=False),
    "latency_s": Quantity("s", 0.0, 0.05, calibrated=False),
    "gyro_bias_std_rad_s": Quantity("rad/s", 0.0, 1.0, calibrated=False),
    "gyro_lowpass_hz": Quantity("Hz", 0.0, 1000.0, calibrated=False),
    "accel_lowpass_hz": Quantity("Hz", 0.0, 1000.0, calibrated=False),
    "estimator_kp_1_s": Quantity("1/s", 0.0, 100.0, calibrated=False),
    "estimator_ki_1_s2": Quantity("1/s^2", 0.0, 100.0, calibrated=False),
    "gnss_delay_s": Quantity("s", 0.0, 1.0, calibrated=False),
    "rotor_thrust_per_inflow_n_s_m": Quantity("N s/m", 0.0, 10.0, calibrated=False),
}


def calibration_problem(values: dict[str, float]) -> tuple[str, str] | None:
    """``(entry, why)`` for the first pair of a calibration's values that cannot go together
    (each already in its own range), or None: the firmware divides by the PWM span and scales
    thrust by the battery's place between its limits."""
    v = values
    if v["pwm_max_us"] <= v["pwm_min_us"]:
        return "pwm_max_us", f"must be > pwm_min_us ({v['pwm_min_us']:g}), got {v['pwm_max_us']:g}"
    if not v["pwm_min_us"] <= v["hover_pwm_us"] <= v["pwm_max_us"]:
        return "hover_pwm_us", (
            f"must be within pwm_min_us and pwm_max_us ({v['pwm_min_us']:g} to "
            f"{v['pwm_max_us']:g}), got {v['hover_pwm_us']:g}"
        )
    if v["battery_v_max"] <= v["battery_v_min"]:
        return "battery_v_max", (
            f"must be > battery_v_min ({v['battery_v_min']:g}), got {v['battery_v_max']:g}"
        )
    if not v["battery_v_min"] <= v["battery_open_circuit_v"] <= v["battery_v_max"]:
        return "battery_open_circuit_v", (
            f"must be within battery_v_min and battery_v_max ({v['battery_v_min']:g} to "
            f"{v['battery_v_max']:g} V: outside, the battery is flat or overcharged), got "
            f"{v['battery_open_circuit_v']:g}"
        )
    return None


# The [plant] keys that set a number field of the same name.
_NUMBER_KEYS = (
    "motor_time_constant_s", "motor_time_constant_roll_s", "motor_time_constant_pitch_s",
    "thrust_slope_roll", "thrust_slope_pitch", "thrust_slope_yaw", "rotor_inertia_kg_m2",
    "hover_rotor_speed_rad_s", "latency_s",
    "gyro_noise_density_rad_s_rthz", "accel_noise_density_m_s2_rthz", "gyro_bias_std_rad_s",
    "gyro_lowpass_hz", "accel_lowpass_hz", "estimator_kp_1_s", "estimator_ki_1_s2",
    "rotor_drag_n_s_m", "flapping_n_m_s_m",
    "gnss_rate_hz", "gnss_delay_s", "gnss_velocity_noise_m_s", "compass_rate_hz",
    "compass_heading_noise_rad",
    "rotor_thrust_per_inflow_n_s_m",
)  # fmt: skip
# Keys of [plant] that override one field of the preset: key -> (field path, kind, quantity);
# a vector's quantity is its elements' range.
_OVERRIDES: dict[str, tuple[str, str, str]] = {
    "frame": ("frame", "choice", ""),
    "allocation": ("allocation", "choice", ""),
    "estimator": ("estimator", "choice", ""),
    "imu": ("imu", "bool", ""),
    "altitude_hold": ("altitude_hold", "bool", ""),
    "battery": ("battery", "bool", ""),
    **{key: (key, "number", key) for key in _NUMBER_KEYS},
    "ref_thrust_n": ("motors.ref_thrust_n", "number", "rotor_ref_thrust_n"),
    "thrust_expo": ("motors.thrust_expo", "number", "thrust_expo"),  # the plant's; MOT_THST_EXPO
    "inertia_kg_m2": ("inertia_kg_m2", "vector", "inertia_xx_kg_m2"),
    "accel_bias_m_s2": ("accel_bias_m_s2", "vector", "ekf_accel_bias_x_m_s2"),
    "ahrs_trim_rad": ("ahrs_trim_rad", "vector", "ahrs_trim_x_rad"),
    "wind_mean_ned_m_s": ("wind.mean_ned_m_s", "vector", "wind_mean_n_m_s"),
    "turbulence_w20_m_s": ("wind.turbulence_w20_m_s", "number", "turbulence_w20_m_s"),
}
_CHOICES = {"frame": FRAMES, "allocation": ALLOCATIONS, "estimator": ESTIMATORS}


def _set(cfg: PlantConfig, path: str, value: Any) -> PlantConfig:
    head, _, rest = path.partition(".")
    if not rest:
        return dataclasses.replace(cfg, **{head: value})
    return dataclasses.replace(
        cfg, **{head: dataclasses.replace(getattr(cfg, head), **{rest: value})}
    )


def plant_from_table(tbl, default_preset: str = "paper") -> PlantConfig:
    """The plant of a scenario's ``[plant]`` table (a ``scenario._Table``: typed getters that name
    the file and key in every error, and refuse unknown keys)."""
    name = tbl.string("preset", default_preset, PRESETS)
    calib: str | Path = tbl.string("calibration", "")
    if calib and name != "solo":
        tbl._fail("calibration", "only the solo preset reads a calibration file")
    if calib:
        # Relative to the scenario file's folder, as a controller file is, so a scenario and its
        # calibration move together; a scenario that is not a file (text, a dict) has the cwd.
        source = Path(tbl.where)
        calib = Path(calib).expanduser()
        calib = (source.parent / calib if source.is_file() else calib).resolve()
        if not calib.is_file():
            tbl._fail(
                "calibration",
                f"no such calibration file {calib} (a relative path is from the scenario "
                "file's folder)",
            )
    cfg = preset(name, calib)
    for key, (path, kind, quantity) in _OVERRIDES.items():
        if not tbl.has(key):
            continue
        q = QUANTITIES.get(quantity)
        if kind == "choice":
            value: Any = tbl.string(key, "", _CHOICES[key])
        elif kind == "bool":
            value = tbl.boolean(key, False)
            if key == "battery":  # on: the preset's battery, or the identified one
                value = (cfg.battery or preset("solo").battery) if value else None
        elif kind == "vector":
            value = tbl.vector(key, (0.0, 0.0, 0.0), 3, q.lo, q.hi)
        else:
            value = tbl.number(key, 0.0, q.lo, q.hi, lo_open=q.lo_open)
        cfg = _set(cfg, path, value)
    if tbl.has("inertia_kg_m2"):
        import numpy as np

        from ..vehicle import check_physical  # here: vehicle imports mujoco

        check_physical(1.0, np.diag(cfg.inertia_kg_m2), f"{tbl.where}: {tbl.prefix}inertia_kg_m2")
    for key in ("motor_time_constant_roll_s", "motor_time_constant_pitch_s", "thrust_slope_roll",
                "thrust_slope_pitch", "thrust_slope_yaw"):  # fmt: skip
        # Behind the firmware's mixer either frame has its thrust modes (plant/motors.py).
        if tbl.has(key) and cfg.frame != "x" and cfg.allocation != "firmware":
            tbl._fail(key, 'the per-axis thrust modes are the X frame\'s (set frame = "x")')
    for key, message in cfg.wind.problems():
        tbl._fail(key, message)
    tbl.finish()
    return cfg


def check_plant_rates(cfg: PlantConfig, physics_rate_hz: int, where: str) -> None:
    """A latency must be a whole number of physics steps; the motor lag must be resolvable."""
    steps = cfg.latency_s * physics_rate_hz
    if abs(steps - round(steps)) > 1e-6:
        raise InputError(
            f"{where}: plant.latency_s: {cfg.latency_s:g} s is not a whole number of physics "
            f"steps (1/{physics_rate_hz} s)"
        )
    if round(steps) > 64:
        raise InputError(f"{where}: plant.latency_s: at most 64 physics steps, got {round(steps)}")
    from .estimator import GNSS_RING  # here: estimator imports this module

    if cfg.gnss_delay_s * cfg.gnss_rate_hz > GNSS_RING - 2:
        raise InputError(
            f"{where}: plant.gnss_delay_s: {cfg.gnss_delay_s:g} s is more than "
            f"{GNSS_RING - 2} GNSS sample periods (1/{cfg.gnss_rate_hz:g} s)"
        )
    lags = {"motor_time_constant_s": cfg.motor_time_constant_s,
            "motor_time_constant_roll_s": cfg.motor_time_constant_roll_s,
            "motor_time_constant_pitch_s": cfg.motor_time_constant_pitch_s}  # fmt: skip
    for key, tau in lags.items():
        if tau is not None and 0.0 < tau < 1.0 / physics_rate_hz:
            raise InputError(
                f"{where}: plant.{key}: {tau:g} s is shorter than a physics step "
                f"(1/{physics_rate_hz} s); use 0 for no lag"
            )
    if not math.isfinite(cfg.motors.ref_thrust_n):
        raise InputError(f"{where}: plant.ref_thrust_n: must be finite")
