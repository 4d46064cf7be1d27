"""The Solo's ArduCopter parameters for SITL, from the bundled flight log's PARM records.

The log was flown with the Solo's ArduCopter 3.3 fork (3drobotics/ardupilot-solo); SITL's JSON
backend is in ArduCopter 4.1 and later, whose names differ. ``TRANSLATION`` maps each carried
parameter to its current name with the conversion ArduCopter 3.4 applied when it renamed them;
parameters whose meaning changed (the rate loops' IMAX, RC_FEEL_RP) are left to ArduCopter's
defaults rather than guessed. ``solo.parm`` (shipped, passed to SITL with ``--defaults``) is
``render(read_params(<bundled log>))``; a test keeps the two equal.
"""

from pathlib import Path

SOLO_PARM = Path(__file__).with_name("solo.parm")
# ArduCopter's FRAME_TYPE for the plant's frame (AP_Motors_Class.h, motor_frame_type): the
# physics takes the motors in that frame's order (physics.py), so SITL must mix for the same.
FRAME_TYPES = {"plus": 0, "x": 1}

# (current name, 3.3 name in the log, scale): value = log value * scale.
TRANSLATION: tuple[tuple[str, str, float], ...] = (
    ("ATC_RAT_RLL_P", "RATE_RLL_P", 1.0),
    ("ATC_RAT_RLL_I", "RATE_RLL_I", 1.0),
    ("ATC_RAT_RLL_D", "RATE_RLL_D", 1.0),
    ("ATC_RAT_PIT_P", "RATE_PIT_P", 1.0),
    ("ATC_RAT_PIT_I", "RATE_PIT_I", 1.0),
    ("ATC_RAT_PIT_D", "RATE_PIT_D", 1.0),
    ("ATC_RAT_YAW_P", "RATE_YAW_P", 1.0),
    ("ATC_RAT_YAW_I", "RATE_YAW_I", 1.0),
    ("ATC_RAT_YAW_D", "RATE_YAW_D", 1.0),
    ("ATC_ANG_RLL_P", "STB_RLL_P", 1.0),
    ("ATC_ANG_PIT_P", "STB_PIT_P", 1.0),
    ("ATC_ANG_YAW_P", "STB_YAW_P", 1.0),
    ("ATC_ACCEL_R_MAX", "ATC_ACCEL_R_MAX", 1.0),
    ("ATC_ACCEL_P_MAX", "ATC_ACCEL_P_MAX", 1.0),
    ("ATC_ACCEL_Y_MAX", "ATC_ACCEL_Y_MAX", 1.0),
    ("ATC_RATE_FF_ENAB", "ATC_RATE_FF_ENAB", 1.0),
    ("ANGLE_MAX", "ANGLE_MAX", 1.0),
    ("INS_GYRO_FILTER", "INS_GYRO_FILTER", 1.0),
    ("INS_ACCEL_FILTER", "INS_ACCEL_FILTER", 1.0),
    ("MOT_THST_EXPO", "MOT_THST_EXPO", 1.0),
    # 3.3's top-of-range fraction of the PWM span is 4.x's MOT_SPIN_MAX.
    ("MOT_SPIN_MAX", "MOT_THST_MAX", 1.0),
    ("MOT_BAT_VOLT_MAX", "MOT_THST_BAT_MAX", 1.0),
    ("MOT_BAT_VOLT_MIN", "MOT_THST_BAT_MIN", 1.0),
    ("MOT_YAW_HEADROOM", "MOT_YAW_HEADROOM", 1.0),
    # 3.3 gave these in thousandths of the throttle range; 4.x in fractions of it.
    ("MOT_SPIN_ARM", "MOT_SPIN_ARMED", 1e-3),
    ("MOT_SPIN_MIN", "THR_MIN", 1e-3),
    ("MOT_THST_HOVER", "THR_MID", 1e-3),
    ("MOT_PWM_MIN", "RC3_MIN", 1.0),
    ("MOT_PWM_MAX", "RC3_MAX", 1.0),
    ("PILOT_SPEED_UP", "PILOT_VELZ_MAX", 1.0),
    ("PILOT_ACCEL_Z", "PILOT_ACCEL_Z", 1.0),
    ("WPNAV_SPEED", "WPNAV_SPEED", 1.0),
    ("WPNAV_SPEED_UP", "WPNAV_SPEED_UP", 1.0),
    ("WPNAV_SPEED_DN", "WPNAV_SPEED_DN", 1.0),
    ("WPNAV_ACCEL", "WPNAV_ACCEL", 1.0),
    ("LAND_SPEED", "LAND_SPEED", 1.0),
    ("RTL_ALT", "RTL_ALT", 1.0),
    # 3.3's stick-to-rate gains (x 45: full stick, 45 deg of stick angle, in deg/s), converted
    # as ArduCopter 4.2 did (Parameters.cpp, acro_rpy_conversion_info). 3.3 gave the pilot's yaw
    # rate in every mode from ACRO_YAW_P (Attitude.pde get_pilot_desired_yaw_rate), 4.x from
    # PILOT_Y_RATE outside ACRO. 3.3's ACRO_EXPO shaped all three ACRO axes (ReleaseNotes).
    ("ACRO_RP_RATE", "ACRO_RP_P", 45.0),
    ("ACRO_Y_RATE", "ACRO_YAW_P", 45.0),
    ("PILOT_Y_RATE", "ACRO_YAW_P", 45.0),
    ("ACRO_RP_EXPO", "ACRO_EXPO", 1.0),
    ("ACRO_Y_EXPO", "ACRO_EXPO", 1.0),
    # 3.3's Loiter top speed is 4.x's (its Loiter is another algorithm since 3.6, whose
    # accelerations and jerk mean other things: those are left to the defaults).
    ("LOIT_SPEED", "WPNAV_LOIT_SPEED", 1.0),
    # The sticks' ranges, so that sitl-replay can play the log's RCIN as it was.
    *(
        (f"RC{n}_{k}", f"RC{n}_{k}", 1.0)
        for n in (1, 2, 3, 4)
        for k in ("MIN", "TRIM", "MAX", "DZ")
    ),
    ("THR_DZ", "THR_DZ", 1.0),
)
# 3.3's RCn_REV (1 normal, -1 reversed) is 4.x's RCn_REVERSED (0 normal, 1 reversed).
REVERSED: tuple[tuple[str, str], ...] = tuple(
    (f"RC{n}_REVERSED", f"RC{n}_REV") for n in (1, 2, 3, 4)
)

# Not in the log: what SITL needs to fly this airframe against solo-sim.
FIXED: tuple[tuple[str, float, str], ...] = (
    ("FRAME_CLASS", 1, "quad"),
    (
        "FRAME_TYPE",
        1,
        "X: motor 1 front-right CCW, 2 rear-left CCW, 3 front-left CW, 4 rear-right CW",
    ),
    ("MOT_PWM_TYPE", 0, "normal PWM: solo-sim maps the µs value through the Solo's thrust curve"),
    (
        "SIM_BATT_VOLTAGE",
        16.8,
        "the Solo's 4S pack full: SITL's own battery sensor, not the plant's",
    ),
)


def render(log_params: dict[str, float], source: str = "data/solo-flight/log171.bin") -> str:
    """The parameter file's text from the log's PARM values (one ``NAME value`` per line)."""
    lines = [
        "# The 3DR Solo for ArduCopter SITL with solo-sim's JSON physics (solo-sim sitl).",
        f"# Tune and motor range from {source}'s PARM records (ArduCopter 3.3, renamed for 4.x;",
        "# see solo_sim/sitl/params.py), frame and SITL settings fixed.",
    ]
    for name, value, why in FIXED:
        lines.append(f"{name} {value:g}  # {why}")
    for name, old, scale in TRANSLATION:
        if old not in log_params:
            continue
        lines.append(f"{name} {log_params[old] * scale:.7g}  # {old}" + (
            f" x {scale:g}" if scale != 1.0 else ""))  # fmt: skip
    for name, old in REVERSED:
        if old in log_params:
            lines.append(f"{name} {int(log_params[old] < 0)}  # {old} {log_params[old]:g}")
    return "\n".join(lines) + "\n"


def sitl_defaults(frame: str, out: Path, extra: list[Path]) -> list[Path]:
    """ArduCopter's ``--defaults`` files, later ones winning: ``solo.parm``, ``extra`` (a
    vehicle's own file, the user's), then ``<out>/frame.parm`` with the plant's FRAME_CLASS and
    FRAME_TYPE, last so that no file can make SITL mix for another frame than the physics'."""
    frame_parm = out / "frame.parm"
    frame_parm.write_text(f"FRAME_CLASS 1\nFRAME_TYPE {FRAME_TYPES[frame]}\n", encoding="utf-8")
    return [SOLO_PARM, *extra, frame_parm]


def render_4x(log_params: dict[str, float], source: str) -> str:
    """A parameter file for SITL from an ArduCopter 4.x log's own PARM records (already in 4.x's
    names): the frame, the tune, the motor range and the sticks this file carries for the Solo
    (:data:`TRANSLATION`, :data:`REVERSED`), each the log's value where it has one."""
    names = ["FRAME_CLASS", "FRAME_TYPE", *(n for n, _, _ in TRANSLATION)]
    names += [n for n, _ in REVERSED]
    lines = [
        "# For ArduCopter SITL with solo-sim's JSON physics (solo-sim sitl --vehicle).",
        f"# From {source}'s PARM records (ArduCopter 4.x names, as logged).",
        "MOT_PWM_TYPE 0  # normal PWM: solo-sim maps the µs value through the thrust curve",
    ]
    lines += [f"{n} {log_params[n]:.7g}" for n in dict.fromkeys(names) if n in log_params]
    return "\n".join(lines) + "\n"
