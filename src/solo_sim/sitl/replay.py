"""``solo-sim sitl-replay``: the real flight's sticks flown again by a real ArduCopter in SITL.

ArduCopter SITL flies the solo plant through the JSON bridge (``bridge.py``). A MAVLink client
(``mission.py``) waits for the EKF's position, takes off in GUIDED to the log's altitude at the
replay's start, turns to the log's heading there, switches to Loiter and holds
:data:`SETTLE_S` with the sticks centred; then the log's pilot sticks (RCIN channels 1-4, 10 Hz
snapshots, each held until the next) are played from :data:`LEAD_S` before the window to its end,
in lockstep with simulated time (``sticks.py``); then it lands. The SITL's own DataFlash log (its
ATT and RATE records, the same records the real Solo logged) is put on the log's clock and scored
against the real one exactly as ``solo-sim validate`` scores a plant (``validation/report.py``),
``who = sitl``: each vehicle against its own set-points (SITL's come from its own Loiter), and
SITL against the real vehicle.

The log's clock: a SITL record at ArduCopter time t (s) is at log time ``start - LEAD_S + (t -
t0)``, where t0 is when the recording started, in ArduCopter's clock. t0 is read from SITL's own
RCIN records (the sticks as ArduCopter received them): the offset that makes them equal the
recording at the most samples. That fixes it to a sampling period of the RC input (20 ms) and
checks that the sticks arrived as sent.
"""

from __future__ import annotations

import json
import math
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import interrupts
from ..errors import InputError
from ..files import write_text
from ..resources import resolve_file
from ..runner import prepare_out_dir
from ..scenario import load_scenario, with_overrides
from ..trace import AXES
from ..validation.flightlog import (
    read_attitude,
    read_params,
    read_records,
    unwrap_deg,
)
from ..validation.rate_replay import read_rates
from ..validation.series import Series
from .bridge import SitlError, json_port, serve
from .launch import ArduCopter, command, find_binary
from .mission import Link, Refused, wait_listening
from .params import SOLO_PARM
from .sticks import Sticks, rc_port

DEFAULT_WINDOW = "150:217"
LEAD_S = 10.0  # sticks played from this long before the window: under way at its start
SETTLE_S = 5.0  # in Loiter, sticks centred, before the recording starts (ArduCopter's clock)
MATCH_MIN = 0.9  # the fraction of SITL's RCIN samples that must equal the recording
OFFSET_SPAN_S = 5.0  # searched either side of the bridge's own clock for t0

# What differs between the flight that made the log and this one, besides the plant.
FIRMWARE_DIFFERENCES = (
    "the log was flown by ArduCopter 3.3 (the Solo's fork, 3drobotics/ardupilot-solo), SITL "
    "runs ArduCopter 4.x: parameters are renamed (solo_sim/sitl/params.py), and those whose "
    "meaning changed are ArduCopter 4.x's defaults: the rate loops' IMAX, RC_FEEL_RP, Loiter's "
    "accelerations, braking and jerk",
    "Loiter is another algorithm since ArduCopter 3.6 (AC_Loiter: stick to a desired "
    "acceleration with braking, not 3.3's AC_WPNav loiter); only its top speed (LOIT_SPEED from "
    "WPNAV_LOIT_SPEED) is carried",
    "4.x's rate loop has its own target, error and D-term filters (ATC_RAT_*_FLTT/FLTE/FLTD), "
    "its attitude loop input shaping, and EKF3 rather than 3.3's EKF2",
    "SITL simulates its own GPS, barometer and compass from the plant's state, and every IMU "
    "of the JSON backend sees the same body rates and specific force (no vibration, no per-IMU "
    "offsets); the real Solo had three IMUs of its own",
    "the plant's turbulence is a seeded random draw, not the day's gusts; the mean wind is the "
    "calibration's",
    f"the flight starts in a hover {SETTLE_S:g} s before the sticks, {LEAD_S:g} s before the "
    "window, not in the real vehicle's state there",
)


@dataclass(frozen=True)
class LogStart:
    """Where the real vehicle was when the played sticks start."""

    altitude_m: float  # above home (CTUN Alt)
    heading_deg: float  # ATT Yaw, clockwise from north (degrees at this edge)


def sticks_from_log(log_path: Path, window_s: tuple[float, float], lead_s: float) -> Sticks:
    """RCIN channels 1-4 from ``window_s[0] - lead_s`` to ``window_s[1]``; neutral: roll, pitch
    and yaw at their RCn_TRIM, the throttle at the middle of RC3_MIN..RC3_MAX (Loiter's hold)."""
    rcin = read_records(log_path, ("RCIN",))["RCIN"]
    if not rcin:
        raise InputError(f"{log_path}: no RCIN records (sitl-replay plays the pilot's sticks)")
    t = rcin["t_s"]
    keep = (t >= window_s[0] - lead_s) & (t <= window_s[1])
    if np.count_nonzero(keep) < 2:
        raise InputError(f"{log_path}: fewer than 2 RCIN records in the window")
    p = read_params(log_path)
    try:
        neutral = (round(p["RC1_TRIM"]), round(p["RC2_TRIM"]),
                   round((p["RC3_MIN"] + p["RC3_MAX"]) / 2), round(p["RC4_TRIM"]))  # fmt: skip
    except KeyError as e:
        raise InputError(f"{log_path}: no {e.args[0]} parameter (the sticks' range)") from None
    us = np.stack([rcin[f"C{k}"][keep] for k in (1, 2, 3, 4)], axis=1)
    return Sticks(neutral, t[keep], np.round(us).astype(np.int64))


def log_start(log_path: Path, t_s: float) -> LogStart:
    ctun = read_records(log_path, ("CTUN",))["CTUN"]
    if not ctun:
        raise InputError(f"{log_path}: no CTUN records (the altitude to start at)")
    att = read_attitude(log_path)
    alt = float(np.interp(t_s, ctun["t_s"], ctun["Alt"]))
    return LogStart(alt, float(np.interp(t_s, att.t_s, unwrap_deg(att.yaw_deg))) % 360.0)


def sitl_clock_offset(sitl_log: Path, sticks: Sticks) -> tuple[float, float]:
    """(t0 in ArduCopter's clock, the fraction of SITL's RCIN samples during the recording that
    equal it there), from SITL's own RCIN records (:func:`stick_offset`)."""
    rcin = read_records(sitl_log, ("RCIN",))["RCIN"]
    if not rcin or sticks.started_s is None:
        return math.nan, 0.0
    got = np.stack([rcin[f"C{k}"] for k in (1, 2, 3, 4)], axis=1)
    return stick_offset(rcin["t_s"], got, sticks, sticks.started_s)


def stick_offset(t_s: np.ndarray, got_us: np.ndarray, sticks: Sticks,
                 around_s: float) -> tuple[float, float]:  # fmt: skip
    """When the recording started on the clock of ``t_s`` (s), from channels 1-4 received then
    (``got_us``, shape (n, 4)): candidates every millisecond within :data:`OFFSET_SPAN_S` of
    ``around_s``, scored by the fraction of samples inside the recording that equal it; the
    middle of the first run of best candidates, and its score."""
    candidates = around_s + np.arange(-OFFSET_SPAN_S, OFFSET_SPAN_S, 1e-3)
    score = np.zeros(len(candidates))
    for i, t0 in enumerate(candidates):
        inside = (t_s >= t0) & (t_s <= t0 + sticks.duration_s)
        if np.count_nonzero(inside) < 2:
            continue
        k = np.searchsorted(sticks.t_s, sticks.t_s[0] + t_s[inside] - t0, side="right") - 1
        score[i] = np.mean(np.all(got_us[inside] == sticks.us[np.maximum(k, 0)], axis=1))
    best = np.flatnonzero(score == score.max())
    run = best[: int(np.argmax(np.diff(np.r_[best, best[-1] + 2]) > 1)) + 1]
    return float(candidates[run[len(run) // 2]]), float(score.max())


def _sitl_series(sitl_log: Path, t0: float, log_t0: float):
    """SITL's ATT and RATE, on the log's clock: (ATT times, angles, set-points), (RATE ...)."""
    att = read_attitude(sitl_log)
    t_att = log_t0 + (att.t_s - t0)
    angles = {"roll": att.roll_deg, "pitch": att.pitch_deg, "yaw": unwrap_deg(att.yaw_deg)}
    des = {"roll": att.des_roll_deg, "pitch": att.des_pitch_deg,
           "yaw": unwrap_deg(att.des_yaw_deg)}  # fmt: skip
    t_rate, ref, real = read_rates(sitl_log, (-math.inf, math.inf))
    return (t_att, angles, des), (log_t0 + (t_rate - t0), real, ref)


def _on(t: np.ndarray, t_src: np.ndarray, x: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``x`` (sampled at ``t_src``) linearly at ``t``; NaN outside what SITL flew."""
    return {a: np.interp(t, t_src, v, left=np.nan, right=np.nan) for a, v in x.items()}


def scored_series(log_path: Path, window_s: tuple[float, float], sitl_log: Path, t0: float,
                  lead_s: float) -> tuple[Series, Series]:  # fmt: skip
    """The real log's RATE and ATT in the window against SITL's at the same log times."""
    from ..validation.report import _att_series

    (t_att, angles, des), (t_rate, rates, rate_ref) = _sitl_series(
        sitl_log, t0, window_s[0] - lead_s
    )
    w = read_attitude(log_path).window(*window_s)
    ref, real = _att_series(w)
    sim, sim_ref = _on(w.t_s, t_att, angles), _on(w.t_s, t_att, des)
    for d in (sim, sim_ref):  # the same turn as the real yaw
        d["yaw"] = d["yaw"] + 360.0 * np.round((real["yaw"][0] - d["yaw"][0]) / 360.0)
    attitude = Series(w.t_s, ref, real, sim, sim_ref)
    t, rref, rreal = read_rates(log_path, window_s)
    rates_s = Series(t, rref, rreal, _on(t, t_rate, rates), _on(t, t_rate, rate_ref))
    return rates_s, attitude


def _spread(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean((x - x.mean()) ** 2)))


def _check(args) -> None:
    from .run import check_speedup_and_instance

    check_speedup_and_instance(args)
    if not 800 <= args.frame_rate <= 10000:
        raise InputError(
            f"--frame-rate: must be between 800 and 10000 Hz (ArduCopter 4.x will not arm "
            f"below 1.8x its 400 Hz loop), got {args.frame_rate}"
        )
    if not (math.isfinite(args.timeout) and args.timeout > 0):
        raise InputError(f"--timeout: must be > 0 s, got {args.timeout:g}")
    if not args.log.is_file():
        raise InputError(f"{args.log}: no such file")


def run_sitl_replay(args) -> int:
    from ..validation.replay import parse_window

    _check(args)
    att = read_attitude(args.log)
    window = parse_window(args.window or DEFAULT_WINDOW, att, "--window")
    if window[0] - LEAD_S < att.t_s[0]:
        raise InputError(f"--window: starts less than {LEAD_S:g} s after the log's first record")
    read_rates(args.log, window)
    sticks = sticks_from_log(args.log, window, LEAD_S)
    centred = tuple(int(c) for c in sticks.neutral)
    low_throttle = (*centred[:2], round(read_params(args.log)["RC3_MIN"]), centred[3])
    start = log_start(args.log, window[0] - LEAD_S)
    binary = find_binary(args.arducopter)
    scn = with_overrides(load_scenario(resolve_file("nominal")), plant="solo", seed=args.seed)
    out = prepare_out_dir(args.out)
    stop = threading.Event()
    said: dict[str, str] = {}
    child: list[ArduCopter] = []
    url = f"tcp:127.0.0.1:{5760 + 10 * args.instance}"

    def fly() -> None:
        try:
            wait_listening(5760 + 10 * args.instance, args.timeout)
            link = Link(url, timeout_s=args.timeout)
            link.connect()
            print(f"sitl-replay: EKF position at {link.wait_position():.1f} s", flush=True)
            link.set_mode("GUIDED")
            # ArduCopter 4.x arms only with the throttle stick down (RC_OPTIONS bit 5, its
            # default); GUIDED ignores the sticks, Loiter holds altitude at mid-stick.
            sticks.hold(low_throttle)
            link.arm()
            link.takeoff(max(start.altitude_m, 2.0))
            link.turn_to(start.heading_deg)
            sticks.hold(centred)
            link.set_mode("LOITER")
            print(f"sitl-replay: in Loiter at {start.altitude_m:.1f} m, heading "
                  f"{start.heading_deg:.0f} deg; playing {window[0] - LEAD_S:g}-{window[1]:g} s "
                  "of the log's sticks", flush=True)  # fmt: skip
            link.wait_sim(SETTLE_S)
            sticks.play()
            while not sticks.finished.wait(0.2):
                link.recv("SYSTEM_TIME", 0.2)
            print("sitl-replay: sticks played; landing", flush=True)
            link.land()
            link.close()
        except (Refused, OSError, ConnectionError) as e:
            said["error"] = str(e)
        finally:
            stop.set()

    mission = threading.Thread(target=fly, daemon=True)

    def started() -> None:
        argv = command(binary, args.speedup, [SOLO_PARM], args.instance)
        child.append(ArduCopter(argv, out / "arducopter.log"))
        print(f"sitl-replay: started {binary} (pid {child[0].proc.pid})", flush=True)
        mission.start()

    meta = {"plant": "solo", "seed": str(args.seed), "speedup": f"{args.speedup:g}",
            "arducopter": str(binary), "replay_of": str(args.log),
            "window_s": f"{window[0]:g}:{window[1]:g}"}  # fmt: skip
    try:
        served = serve(scn, out, port=json_port(args.instance), seed=args.seed,
                       frame_rate_hz=args.frame_rate, meta=meta, started=started,
                       alive=lambda: child[0].exited() if child else None, sticks=sticks,
                       rc_port=rc_port(args.instance), stop=stop)  # fmt: skip
    finally:
        kept = [c.stop() for c in child]
        stop.set()
        mission.join(10.0)
    if served.status == "interrupted":
        return interrupts.exit_status()
    failed = said.get("error") or (served.reason if served.status != "ok" else "")
    logs = sorted(kept[0].glob("*.BIN")) if kept and kept[0] is not None else []
    if failed or not logs:
        raise SitlError(f"sitl-replay: the SITL flight did not finish: "
                           f"{failed or 'ArduCopter wrote no DataFlash log'}")  # fmt: skip
    sitl_log = logs[-1]
    t0, matched = sitl_clock_offset(sitl_log, sticks)
    if matched < MATCH_MIN:
        raise SitlError(f"{sitl_log}: its RCIN records match the sticks sent at only "
                           f"{matched:.0%} of samples (at least {MATCH_MIN:.0%})")  # fmt: skip
    return _report(args, window, sitl_log, t0, matched, sticks.started_s, served, out)


def _report(args, window, sitl_log, t0, matched, sticks_started, served, out) -> int:
    from ..validation import report as rep
    from ..validation.flightlog import read_version

    rates, attitude = scored_series(args.log, window, sitl_log, t0, LEAD_S)
    axes, figs = rep.axis_numbers(rates, attitude)
    floor = rep.noise_floor(args.log)
    cal, fits = rep.calibration_windows()
    overlap = rep.overlapping(fits, window)
    stats = served.stats
    # How large each vehicle's own set-points were: Loiter's answer to the same sticks.
    lean = {a: _spread(attitude.sim_reference(a)) / _spread(attitude.ref[a]) for a in AXES}
    firmware = {"real": read_version(args.log), "sitl": read_version(sitl_log)}
    extra = {
        "who": "sitl",
        "firmware": firmware,
        "firmware_differences": list(FIRMWARE_DIFFERENCES),
        "set_point_spread_ratio": lean,
        "sitl": {
            "dataflash_log": str(sitl_log),
            "lead_s": LEAD_S,
            "settle_s": SETTLE_S,
            "t0_arducopter_s": t0,
            "t0_bridge_s": sticks_started,
            "rcin_matched": matched,
            "frame_rate_hz": args.frame_rate,
            "frames": stats.frames,
            "simulated_s": stats.simulated_s,
            "wall_s": round(stats.wall_s, 3),
            "restarts": stats.restarts,
        },
    }
    notes = [
        f"Flown by {firmware['sitl']} in SITL on the solo plant, playing the log's sticks "
        f"(RCIN 1-4) in Loiter from {window[0] - LEAD_S:g} s; the real flight: "
        f"{firmware['real']}. SITL's DataFlash log: `{sitl_log}` (its RCIN equal to the sticks "
        f"sent at {matched:.1%} of samples). Both vehicles are scored against their own "
        "set-points; R² and 'vs real' compare them with each other. SITL's set-points "
        "spread (their RMS about their mean) "
        + ", ".join(f"{a} {lean[a]:.2f}x" for a in AXES)
        + " the real ones: how differently the two firmware's Loiter answered the same sticks.",
        "",
        "Firmware and set-up differences:",
        "",
        *(f"- {d}" for d in FIRMWARE_DIFFERENCES),
    ]
    v = rep.Validation(
        "solo", window, rates, attitude, {"sitl_replay": "ok"}, axes, None, None, floor,
        rep.goals(axes, None, floor), cal, fits, overlap, figs, who="sitl", extra=extra,
        notes=notes,
    )  # fmt: skip
    report = rep.write_validation(v, args.log, out)
    write_text(out / "sitl.json", json.dumps({"status": served.status, "reason": served.reason,
                                              **extra["sitl"]}, indent=2) + "\n")  # fmt: skip
    for line in rep.summary_lines(v):
        print(line)
    print(f"report: {report}")
    return 0
