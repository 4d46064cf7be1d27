"""``solo-sim replay-log``: the simulated Solo flown with a real Solo's attitude set-points.

The log's ATT records (10 Hz) give the set-points the real Solo's ArduCopter was tracking
(DesRoll, DesPitch, DesYaw) and the attitude it achieved (Roll, Pitch, Yaw), in degrees, in the
same z-down convention as the paper. Each controller flies the simulated Solo from the real
attitude at the window's start, with the set-points interpolated linearly between samples, their
slope as the reference rate (see ``references.SampledReference`` for why not held). Yaw wraps at
360 deg in the log; it is unwrapped before use and every yaw error is wrapped to (-180, 180] deg.

RMS tracking error per axis is computed at the log's sample times, for the real vehicle
(logged attitude vs its set-point) and for each controller (simulated attitude vs the same
set-point), plus each controller's RMS difference from the real attitude.
"""

import csv
import io
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .. import plots
from ..calibration.compat import is_4x, records_as_33
from ..controllers import controller_class, display_name
from ..errors import InputError
from ..files import write_text
from ..plant.config import PlantConfig
from ..references import SampledReference
from ..runner import (
    finished_lines,
    flown_on,
    flown_part,
    not_ok,
    prepare_out_dir,
    run_one_of_many,
)
from ..scenario import (
    ControllerConfig,
    Scenario,
    SimConfig,
    ThrustConfig,
    resolve_rates,
    with_overrides,
)
from ..sitl.params import TRANSLATION
from ..trace import AXES
from ..vehicle_file import VehicleFile, with_vehicle
from .flightlog import (
    AttitudeLog,
    read_attitude,
    read_params,
    read_records,
    read_version,
    unwrap_deg,
)
from .series import series_csv

# The airborne part of the bundled log (its README): takeoff ends at 84 s, ACRO starts at 217.2 s.
DEFAULT_WINDOW = "86:217"
# 4.x's full-stick yaw rate (deg/s) per unit of 3.3's ACRO_YAW_P: 4500 cd of stick angle / 100.
_PILOT_Y_RATE_PER_ACRO_YAW_P = next(s for n, _, s in TRANSLATION if n == "PILOT_Y_RATE")


def parse_window(text: str, att: AttitudeLog, where: str = "--window") -> tuple[float, float]:
    """``START:END`` in log seconds, within the log's ATT span and at least 1 s long."""
    try:
        start, end = (float(v) for v in text.split(":"))
    except ValueError:
        raise InputError(f"{where}: expected START:END in seconds, got {text!r}") from None
    lo, hi = float(att.t_s[0]), float(att.t_s[-1])
    if not (math.isfinite(start) and math.isfinite(end)) or end - start < 1.0:
        raise InputError(
            f"{where}: expected START:END with END at least 1 s after START, got {text!r}"
        )
    if start < lo or end > hi:
        raise InputError(
            f"{where}: {text} is outside the log's attitude records ({lo:.1f} to {hi:.1f} s)"
        )
    return start, end


def _wrap_deg(a: np.ndarray) -> np.ndarray:
    return (a + 180.0) % 360.0 - 180.0


def _rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e**2)))


@dataclass
class Replay:
    plant: str  # the preset flown
    window_s: tuple[float, float]
    t_s: np.ndarray  # log sample times in the window
    real: dict[str, np.ndarray]  # deg (yaw unwrapped)
    ref: dict[str, np.ndarray]  # deg (yaw unwrapped)
    sims: dict[str, object]  # controller -> Trace
    status: dict[str, str]
    reason: dict[str, str]  # controller -> why it did not finish ok ("" if it did)
    # "real", controller, f"{controller} vs real" -> axis -> deg; none for a failed controller
    rms: dict[str, dict[str, float]]
    failed: list[str]  # each run that did not finish ok (runner.not_ok)
    vehicle: VehicleFile | None = None  # the vehicle file flown, if one was


def pilot_yaw_rate_rad_s(log_path: Path, t_s: np.ndarray) -> np.ndarray:
    """Loiter's yaw-rate command at ``t_s`` (log time), rad/s, from the RCIN channel-4 stick as
    the log's firmware forms it; the last stick sample before each time holds.

    Both firmwares take the stick outside the dead zone RC4_DZ about RC4_TRIM, scaled to ±1 at
    RC4_MIN and RC4_MAX and negated on a reversed channel (3.3's ``pwm_to_angle_dz`` over its
    ±4500, 4.x's ``RC_Channel::norm_input_dz``). ArduCopter 3.3 (Attitude.pde
    ``get_pilot_desired_yaw_rate``) multiplies 4500 of it by ACRO_YAW_P, in centidegrees per
    second, with no expo: 45 ACRO_YAW_P deg/s at full stick, the PILOT_Y_RATE that 4.x made of it
    (``sitl/params.py``). ArduCopter 4.x gives PILOT_Y_RATE (deg/s) times ``input_expo`` of it
    with PILOT_Y_EXPO (ArduPilot/ardupilot: ArduCopter/mode.cpp
    ``Mode::get_pilot_desired_yaw_rate``, which mode_loiter.cpp calls with
    ``channel_yaw->norm_input_dz()``; AP_Math's ``input_expo``, linear for an expo of 0.95 or
    more)."""
    on_4x = is_4x(read_version(log_path))
    gain, rev = ("PILOT_Y_RATE", "RC4_REVERSED") if on_4x else ("ACRO_YAW_P", "RC4_REV")
    need = [gain, rev, "RC4_TRIM", "RC4_DZ", "RC4_MIN", "RC4_MAX"] + ["PILOT_Y_EXPO"] * on_4x
    p = read_params(log_path)
    missing = [n for n in need if n not in p]
    if missing:
        raise InputError(f"{log_path}: no PARM record for {', '.join(missing)}")
    if on_4x:  # RCn_REVERSED 1 reverses; 3.3's RCn_REV -1 did
        rate_deg_s, expo, reversed_ = p[gain], p["PILOT_Y_EXPO"], p[rev] != 0
    else:
        rate_deg_s, expo, reversed_ = p[gain] * _PILOT_Y_RATE_PER_ACRO_YAW_P, 0.0, p[rev] < 0
    rc = read_records(log_path, ("RCIN",))["RCIN"]
    pwm = rc["C4"]
    trim, dz = p["RC4_TRIM"], p["RC4_DZ"]
    hi = (pwm - (trim + dz)) / (p["RC4_MAX"] - (trim + dz))
    lo = (pwm - (trim - dz)) / ((trim - dz) - p["RC4_MIN"])
    stick = np.clip(np.where(pwm > trim + dz, hi, np.where(pwm < trim - dz, lo, 0.0)), -1.0, 1.0)
    if reversed_:
        stick = -stick
    if expo < 0.95:  # input_expo: past 0.95 it leaves the stick linear
        stick = (1.0 - expo) * stick / (1.0 - expo * np.abs(stick))
    k = np.clip(np.searchsorted(rc["t_s"], t_s, side="right") - 1, 0, len(pwm) - 1)
    return np.radians(rate_deg_s * stick[k])


def battery_used_mah(log_path: Path, t_s: float) -> float:
    """The charge drawn by ``t_s`` (log time), mAh: 3.3's CURR.CurrTot, or 4.x's BAT.CurrTot
    read as CURR (``calibration.compat``)."""
    name = "BAT" if is_4x(read_version(log_path)) else "CURR"
    rec = read_records(log_path, (name,))[name]
    curr = records_as_33({"BAT": rec})["CURR"] if name == "BAT" else rec
    if not curr or not len(curr["t_s"]):
        raise InputError(f"{log_path}: no {name} record for the charge the battery had drawn")
    return float(np.interp(t_s, curr["t_s"], curr["CurrTot"]))


def log_scenario(
    log_path: Path,
    window_s: tuple[float, float],
    reference: object,
    attitude_deg: tuple[float, float, float],
    plant: str | PlantConfig | VehicleFile,
    actuation: str = "ideal",
) -> Scenario:
    """A scenario that starts where the log's window starts: from the logged attitude (deg,
    z-down), on ``plant`` (a preset's name, a whole :class:`PlantConfig`, or a vehicle file: its
    body and plant, ``with_vehicle``); on the solo plant the vehicle holds its height (Loiter
    and ACRO's pilot did) and its battery, if it has one, starts at the charge the real one had
    drawn by then. The controller and duration are the caller's."""
    start, end = window_s
    base = Scenario(
        name=f"replay-{Path(log_path).stem}",
        source=str(log_path),
        text=f"# replay of {log_path}, window {start:g}:{end:g} s\n",
        reference=reference,
        initial_attitude_rad=tuple(math.radians(_wrap_deg(a)) for a in attitude_deg),
        sim=SimConfig(actuation=actuation),
    )
    if isinstance(plant, VehicleFile):
        base = with_vehicle(base, plant)
    elif isinstance(plant, PlantConfig):
        base = replace(base, plant=plant)
    else:
        base = with_overrides(base, plant=plant)
    if base.plant.preset == "solo":
        base = replace(base, thrust=ThrustConfig(altitude_hold=True))
    if base.plant.preset == "solo" and base.plant.battery is not None:  # battery = false: none
        battery = replace(base.plant.battery, used_mah=battery_used_mah(log_path, start))
        base = replace(base, plant=replace(base.plant, battery=battery))
    return base


def replay(
    log_path: Path,
    window: str | None,
    controllers: list[str],
    actuation: str,
    progress: Callable[[str], None] = print,
    plant: str | VehicleFile = "paper",
) -> Replay:
    """Each controller flies the window's set-points on ``plant`` (a preset's name, or a vehicle
    file: its body and plant).

    On the ``solo`` plant the vehicle holds its height (Loiter does), the battery starts at the
    charge the real one had drawn, and the ``pid`` runs in Loiter's form: roll and pitch targets
    as logged, yaw steered by the pilot's yaw-stick rate (RCIN channel 4), as the firmware did.
    """
    att = read_attitude(log_path)
    start, end = parse_window(window or DEFAULT_WINDOW, att)
    w = att.window(start, end)
    real = {"roll": w.roll_deg, "pitch": w.pitch_deg, "yaw": unwrap_deg(w.yaw_deg)}
    ref = {"roll": w.des_roll_deg, "pitch": w.des_pitch_deg, "yaw": unwrap_deg(w.des_yaw_deg)}
    # Start the yaw set-points on the same turn as the measured yaw.
    ref["yaw"] = ref["yaw"] + 360.0 * np.round((real["yaw"][0] - ref["yaw"][0]) / 360.0)
    t_rel = w.t_s - w.t_s[0]
    values = np.radians(np.stack([ref[a] for a in AXES], axis=1))
    attitude = (real["roll"][0], real["pitch"][0], real["yaw"][0])
    base = log_scenario(log_path, (start, end), SampledReference(t_rel, values), attitude, plant,
                        actuation)  # fmt: skip
    on_solo = base.plant.preset == "solo"
    if on_solo:  # Loiter's yaw: the pilot's stick steers it (the pid's loiter_mode below)
        reference = SampledReference(t_rel, values, pilot_yaw_rate_rad_s(log_path, w.t_s))
        base = replace(base, reference=reference)
    outs = {}
    for ctl in controllers:
        gains = None
        if on_solo and ctl == "pid":
            gains = replace(controller_class(ctl).default_gains(), loiter_mode=1.0)
        scn = replace(base, controller=ControllerConfig(ctl, gains),
                      sim=resolve_rates(base.sim, ctl))  # fmt: skip
        rate = scn.sim.control_rate_hz
        scn = replace(scn, duration_s=math.floor(t_rel[-1] * rate) / rate)
        progress(f"replay with {ctl} ({scn.duration_s:.1f} s simulated)")
        outs[ctl] = run_one_of_many(scn, None)
    sims = {c: o.result.trace for c, o in outs.items()}
    status = {c: o.result.status for c, o in outs.items()}
    reason = {c: o.result.reason or "" for c, o in outs.items()}
    rms: dict[str, dict[str, float]] = {
        "real": {a: _rms(_wrap_deg(real[a] - ref[a])) for a in AXES}
    }
    for ctl, tr in sims.items():
        if status[ctl] == "failed":  # the controller's code broke: no flight to measure
            continue
        k = np.minimum(np.round(t_rel * tr.control_rate_hz).astype(int), len(tr) - 1)
        sim_deg = {a: np.degrees(tr[a][k]) for a in AXES}
        n = int(np.searchsorted(t_rel, tr["t_s"][-1], side="right"))  # samples the run reached
        rms[ctl] = {a: _rms(_wrap_deg(sim_deg[a][:n] - ref[a][:n])) for a in AXES}
        rms[f"{ctl} vs real"] = {a: _rms(_wrap_deg(sim_deg[a][:n] - real[a][:n])) for a in AXES}
    failed = not_ok(outs.values())
    vehicle = plant if isinstance(plant, VehicleFile) else None
    return Replay(base.plant.preset, (start, end), w.t_s, real, ref, sims, status, reason, rms,
                  failed, vehicle)  # fmt: skip


def estimate_deg(rp: Replay, ctl: str) -> dict[str, np.ndarray]:
    """The simulated *estimate* of the attitude (trace ``est_*``, what the controller saw: the
    estimator's output on the solo plant, the truth on the paper's) at the log's sample times,
    deg, yaw unwrapped onto the logged yaw's turn; NaN past the end of a run that stopped early.
    The log's ATT is the EKF's estimate, so it is the estimate that is compared with it."""
    tr = rp.sims[ctl]
    t_rel = rp.t_s - rp.t_s[0]
    k = np.minimum(np.round(t_rel * tr.control_rate_hz).astype(int), len(tr) - 1)
    out = {a: np.degrees(tr[f"est_{a}"][k]) for a in AXES}
    out["yaw"] = np.degrees(np.unwrap(np.radians(out["yaw"])))
    out["yaw"] += 360.0 * np.round((rp.real["yaw"][0] - out["yaw"][0]) / 360.0)
    n = int(np.searchsorted(t_rel, tr["t_s"][-1], side="right"))  # samples the run reached
    for a in AXES:
        out[a][n:] = np.nan
    return out


def attitude_series_csv(rp: Replay, who: dict[str, str]) -> str:
    """``attitude_series.csv``: one row per log ATT time for the real Solo (``who = real``) and
    for each flown controller (``who`` named by ``who[controller]``), the set-points beside."""
    rows = {"real": (rp.real, rp.ref)} | {
        who[c]: (estimate_deg(rp, c), rp.ref) for c in rp.sims if c in who and len(rp.sims[c])
    }
    return series_csv(rp.t_s, AXES, "deg", rows)


def write_replay(rp: Replay, log_path: Path, out_dir: Path) -> Path:
    """``replay.md``, ``replay_rms.csv``, ``attitude_series.csv`` (each controller's simulated
    estimate, :func:`attitude_series_csv`) and ``figures/replay_attitude.*`` in ``out_dir``, each
    name with ``_<plant>`` on a plant other than the paper's (``replay_solo.md``), or with
    ``_<vehicle>`` for a vehicle file's (``replay_my_quad.md``)."""
    out_dir = prepare_out_dir(out_dir)
    name = rp.vehicle.name if rp.vehicle else ""
    tag = flown_part(rp.plant, name)
    flown = {c: tr for c, tr in rp.sims.items() if len(tr)}
    figs = plots.replay_attitude(
        rp.t_s, rp.real, rp.ref, flown, out_dir / "figures", f"replay_attitude{tag}"
    )
    # Every controller has its two rows, with its status; a failed one's RMS cells are empty.
    rows = [("real", rp.rms["real"], "", "")] + [
        (f"{display_name(ctl)}{vs}", rp.rms.get(f"{ctl}{vs}"), rp.status[ctl], rp.reason[ctl])
        for ctl in rp.status
        for vs in ("", " vs real")
    ]
    f = io.StringIO(newline="")
    wr = csv.writer(f)
    wr.writerow(["who", *(f"rms_{a}_deg" for a in AXES), "status", "reason"])
    for who, row, st, why in rows:
        wr.writerow([who, *(f"{row[a]:.6g}" if row else "" for a in AXES), st, why])
    write_text(out_dir / f"replay_rms{tag}.csv", f.getvalue())
    write_text(
        out_dir / f"attitude_series{tag}.csv", attitude_series_csv(rp, {c: c for c in rp.sims})
    )
    lines = [
        f"# solo-sim: replay of `{log_path}`, window {rp.window_s[0]:g}-{rp.window_s[1]:g} s, "
        + (f"vehicle `{name}` (`{rp.plant}` plant)" if name else f"`{rp.plant}` plant"),
        "",
        f"The simulated {'vehicle' if name else 'Solo'} tracks the real Solo's logged attitude "
        "set-points (ATT DesRoll, DesPitch, DesYaw at 10 Hz, interpolated linearly between "
        "samples) from the real attitude at the window's start. RMS errors in degrees at the "
        "log's sample times.",
        "",
        "| who | roll | pitch | yaw | run |",
        "|---|---|---|---|---|",
    ]
    for who, row, st, _ in rows:
        ctl = who.removesuffix(" vs real")
        label = (
            "real Solo vs its set-points"
            if who == "real"
            else f"simulated {ctl} vs the real attitude"
            if who.endswith("vs real")
            else f"simulated {ctl} vs the set-points"
        )
        cells = " | ".join(f"{row[a]:.3f}" if row else "–" for a in AXES)
        lines.append(f"| {label} | {cells} | {st} |")
    lines += ["", *finished_lines(rp.failed)]
    differences = (
        f"{flown_on(rp.plant, name)} has the numbers of `{rp.vehicle.path}` (its `[vehicle]` "
        "and `[plant]` tables), which need not be those of the vehicle that flew this log"
        if rp.vehicle
        else "the `solo` plant is identified from this log (`models/solo/calibration.toml`, fitted "
        "on 86-150 s and 217.2-239 s only) and has the X frame, the firmware's mixer, thrust "
        "curve and PWM limits, a motor lag, the battery, IMU noise and filter, an estimator, "
        "the fitted mean wind with assumed turbulence, rotor drag and flapping; the `pid` runs "
        "Loiter's form with the pilot's logged yaw stick. Still not modelled: the real gusts "
        "(the turbulence is a random draw, not the day's), the EKF itself, the payload (the "
        "mass is Table 1's), the throttle-mix slew"
        if rp.plant == "solo"
        else "the simulation has no sensor noise, no estimator, no wind and no rotor "
        "dynamics; its inertia is Table 1's; its `+` rotor layout and ideal actuation (unless "
        "`--actuation rotor`) are the paper's assumptions, not the Solo's `x` frame"
    )
    lines += [
        f"Where the model and the real vehicle differ: {differences}; the real set-points came "
        "from Loiter's position controller, which reacted to the real vehicle's motion, while "
        "the simulated vehicle gets them open-loop. The real Solo's own RMS error is what its "
        "PID achieved with all of that.",
        "",
        *(f"![{p.stem}](figures/{p.name})" for p in figs if p.suffix == ".png"),
        "",
    ]
    report = out_dir / f"replay{tag}.md"
    write_text(report, "\n".join(lines))
    return report
