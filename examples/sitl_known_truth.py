"""Fly a real ArduCopter SITL on the solo plant, or on a described vehicle, for a DataFlash log
with known truth.

    python examples/sitl_known_truth.py --arducopter ~/ardupilot/build/sitl/bin/arducopter \
        --out logs/known-truth [--vehicle data/sitl-quad-plus/vehicle.toml]

launches ``arducopter`` on the solo plant in lockstep (``solo_sim.sitl.bridge.serve``) and
flies, with ``solo_sim.sitl.mission``: a GUIDED take-off to 15 m, a 40 s Loiter (still, then
turning and moving), an ACRO burst per axis (seeded stick doublets on roll, then pitch, then
yaw, played in lockstep with ``Sticks``: each doublet's area is zero, so the attitude comes
back), each followed by 8 s of Loiter, and LAND. The plant is the solo preset from
``models/solo/calibration.toml`` with the battery held at MOT_BAT_VOLT_MAX: the JSON wire carries
no battery, so ArduCopter logs its own battery stand-in, set to read the plant's constant
voltage (``SIM_BATT_VOLTAGE``). ArduCopter's DataFlash log lands in ``<out>/arducopter_logs/``;
``data/sitl-solo/README.md`` says how the committed one was made. Deterministic for a seed (the
plant's wind draw and the sticks) up to when the MAVLink client's mode switches land.

``--vehicle FILE.toml`` (``solo_sim.vehicle_file``) flies that vehicle instead: its own
``[vehicle]`` and ``[plant]`` tables, its own ArduCopter parameter file (``arducopter_params``,
after ``solo.parm``: its frame, hover throttle and tune) and the same sticks and modes;
``data/sitl-quad-plus`` and ``data/sitl-quad-x-heavy`` were made so.

``--cycles N`` flies the Loiter and the three bursts N times (:func:`stick_excitation`): 6 give
a 10-minute log (654 s airborne), what ``benchmarks/bench_calibrate.py --long`` times.
"""

import argparse
import dataclasses
import sys
import threading
from pathlib import Path

import numpy as np

from solo_sim.errors import SoloSimError
from solo_sim.resources import resolve_file
from solo_sim.scenario import load_scenario, with_overrides
from solo_sim.sitl.bridge import json_port, serve
from solo_sim.sitl.launch import ArduCopter, command, find_binary
from solo_sim.sitl.mission import Link, Refused
from solo_sim.sitl.params import sitl_defaults
from solo_sim.sitl.sticks import RC_RATE_HZ, Sticks, rc_port
from solo_sim.vehicle_file import VehicleFile, load_vehicle, with_vehicle

TAKEOFF_M = 15.0
FRAME_RATE_HZ = 1200  # the physics' rate, SIM_RATE_HZ (ArduCopter's default)
# The Loiter hover's sticks (s, {channel index: µs from MID_US}): still while MOT_THST_HOVER
# learns (10 s time constant), then a slow turn (yaw stick +50 µs, 40 µs past RC4_DZ: 40/490 of
# PILOT_Y_RATE, 16.5 deg/s at 4.x's default 202.5 deg/s as data/sitl-solo flew, 6.6 deg/s at
# solo.parm's 81, too slow to turn the seed-23 logs' drag window round, their READMEs) with the
# vehicle flown forward, back, right and left at a few m/s, so that the drag fit sees the air's
# velocity from every side of the body; still again before ACRO.
LOITER_MOVES: tuple[tuple[float, dict[int, int]], ...] = (
    (15.0, {}),
    (5.0, {3: 50, 1: -60}),
    (5.0, {3: 50, 1: 60}),
    (5.0, {3: 50, 0: 60}),
    (3.0, {3: 50, 0: -60}),
    (7.0, {}),
)
GAP_LOITER_S = 8.0  # Loiter after each ACRO burst: the rate loop settles before the next
# Roll, pitch, throttle, yaw at trim: the throttle down until the take-off (arming wants it so),
# then MID_US. ACRO's throttle is the pilot's: 1450 µs fell at 0.47 m/s² and 1465 µs (control_in
# 500, RC_Channel::pwm_to_range_dz past RC3_DZ) climbed at 0.58 m/s² in two flights of this
# program, and 1457 µs climbed 6 m in a 10 s burst: 1455 µs, inside Loiter's THR_DZ (holds).
NEUTRAL_US = (1500, 1500, 1000, 1500)
MID_US = (1500, 1500, 1455, 1500)
LEAD_S = 2.5  # s of ACRO at mid-stick before a burst's first doublet and after its last
# Stick deflection of a doublet (µs from trim) per axis: roll and pitch about 70 deg/s in ACRO
# (ACRO_RP_RATE 360 deg/s at full stick, expo 0.3), yaw about 80 deg/s (ACRO_Y_RATE 202.5).
DOUBLET_US = {0: 150, 1: 150, 3: 200}
DOUBLETS_PER_AXIS = 3
GAP_S = 1.2  # mid-stick after each doublet: the rate loop settles, ACRO's trainer levels
HALF_S = (0.15, 0.35)  # range of a doublet's half period (s), drawn per doublet
# LOG_BITMASK: ATTITUDE_FAST (ATT, RATE), GPS, PM, CTUN, NTUN (PSCN, PSCE), RCIN, IMU and
# IMU_FAST (every IMU each loop), CMD, CURRENT (BAT), RCOUT (10 Hz: ten_hz_logging_loop),
# MOTBATT; LOG_FILE_RATEMAX then caps each record type at 50 Hz, log171's IMU and RCOU rate.
LOG_BITMASK = 1 | 4 | 8 | 16 | 32 | 64 | 128 | 256 | 512 | 1024 | (1 << 17) | (1 << 18)
LOG_RATE_MAX_HZ = 50
# The hover throttle ArduCopter learned (CTUN.ThO in Loiter) in a first flight of this program:
# ACRO's mid-stick is MOT_THST_HOVER, so starting from it keeps ACRO's height.
THST_HOVER = 0.244


# A later cycle's Loiter first sinks back (throttle stick 1155 µs, below THR_DZ) before its
# moves: each cycle's three ACRO bursts climb about 26 m at the pilot's 1455 µs; 10 s at
# PILOT_SPEED_UP's 2.5 m/s or less keeps a long flight between a few tens and ~100 m.
DESCENT: tuple[float, dict[int, int]] = (10.0, {2: -300})


def stick_excitation(seed: int, cycles: int = 1) -> tuple[np.ndarray, np.ndarray,
                                                          list[tuple[float, str]]]:  # fmt: skip
    """Times (s, 50 Hz) and channels 1-4 (µs), and the modes to fly them in (from when, s of the
    recording): Loiter at mid-stick, then per axis (roll, pitch, yaw) an ACRO burst of seeded
    doublets between :data:`LEAD_S` of mid-stick, and Loiter again; all of it ``cycles`` times
    (a longer log: each cycle's doublets drawn afresh, its Loiter led by :data:`DESCENT`)."""
    rng = np.random.default_rng(seed)
    rows: list[np.ndarray] = []
    hold = np.array(MID_US)
    modes = [(0.0, "LOITER")]

    def hold_for(seconds: float, ch: np.ndarray) -> None:
        rows.extend([ch] * round(seconds * RC_RATE_HZ))

    for cycle in range(cycles):
        for seconds, moves in (DESCENT, *LOITER_MOVES) if cycle else LOITER_MOVES:
            ch = hold.copy()
            for axis, us in moves.items():
                ch[axis] += us
            hold_for(seconds, ch)
        for axis, amp in DOUBLET_US.items():
            modes.append((len(rows) / RC_RATE_HZ, "ACRO"))
            hold_for(LEAD_S, hold)
            for k in range(DOUBLETS_PER_AXIS):
                half = rng.uniform(*HALF_S)
                sign = rng.choice((-1, 1))
                for part in (1, -2, 1):  # +A for T, -A for 2T, +A for T: the angle returns
                    ch = hold.copy()
                    ch[axis] += sign * (1 if part > 0 else -1) * amp
                    hold_for(half * abs(part), ch)
                hold_for(GAP_S if k < DOUBLETS_PER_AXIS - 1 else LEAD_S, hold)
            modes.append((len(rows) / RC_RATE_HZ, "LOITER"))
            hold_for(GAP_LOITER_S, hold)
    modes.append((len(rows) / RC_RATE_HZ, "LAND"))
    hold_for(120.0, hold)  # the landing reads no sticks
    us = np.array(rows, dtype=np.int64)
    return np.arange(len(us)) / RC_RATE_HZ, us, modes


def mission(url: str, sticks: Sticks, modes: list[tuple[float, str]], timeout_s: float) -> dict:
    """Take off in GUIDED, then play the sticks and switch ``modes`` on time (ArduCopter's clock
    from the recording's start), land; ArduCopter's clock at each step (s)."""
    link = Link(url, timeout_s=timeout_s)
    link.connect()
    times = {"ekf_s": link.wait_position()}
    link.set_mode("GUIDED")
    times["armed_s"] = link.arm()
    link.takeoff(TAKEOFF_M)
    sticks.play()  # mid-stick from the next RC datagram: the recording's clock starts
    start = link.boot_s
    for at, mode in modes:
        link.wait_sim(start + at - link.boot_s)
        if mode == "LAND":
            link.land()
        else:
            link.set_mode(mode)
        times[f"{mode.lower()}_{at:.0f}_s"] = link.boot_s
    link.close()
    return times


def params_file(out: Path, scn, own_hover: bool) -> Path:
    """The flight's parameters on top of solo.parm (and a vehicle's own file): the log's
    content, SITL's battery; the Solo's learned hover throttle unless the vehicle has its own
    (``own_hover``)."""
    lines = {
        "LOG_BITMASK": LOG_BITMASK,
        "LOG_FILE_RATEMAX": LOG_RATE_MAX_HZ,
        "LOG_DISARMED": 0,
        "EK3_LOG_LEVEL": 3,  # no EKF3 streaming records: PSCN/PSCE carry its velocity
        "BATT_MONITOR": 4,  # SITL's analog voltage and current: BAT records
        # Without a battery on the JSON wire SITL's stand-in reads SIM_BATT_VOLTAGE (less
        # 0.7 V x throttle, whose motor mask is empty for JSON: measured flat): the plant's.
        "SIM_BATT_VOLTAGE": scn.plant.motors.battery_v_max,
        "SIM_RATE_HZ": FRAME_RATE_HZ,
        "LAND_ALT_LOW": 300,  # cm: LAND descends fast to 3 m, a shorter log
    }
    if not own_hover:
        lines["MOT_THST_HOVER"] = THST_HOVER
    p = out / "known_truth.parm"
    p.write_text("".join(f"{k} {v:g}\n" for k, v in lines.items()), encoding="utf-8")
    return p


def known_scenario(seed: int, vehicle: VehicleFile | None = None):
    """The scenario flown: the solo preset (or ``vehicle``'s plant) with its battery held at
    V_max (the plant's thrust per PWM is then the calibration's model at a known voltage, which
    ArduCopter's battery stand-in can be made to report); tests/test_known_truth.py takes the
    truth from here."""
    base = with_overrides(load_scenario(resolve_file("nominal")), plant="solo", seed=seed)
    if vehicle is not None:
        base = with_vehicle(base, vehicle)
    return dataclasses.replace(base, plant=dataclasses.replace(base.plant, battery=None))


def fly(binary: Path, out: Path, seed: int, instance: int, speedup: float, timeout_s: float,
        vehicle: VehicleFile | None = None, cycles: int = 1):  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    scn = known_scenario(seed, vehicle)
    t, us, modes = stick_excitation(seed, cycles)
    sticks = Sticks(NEUTRAL_US, t_s=t, us=us)
    own = [vehicle.arducopter_params] if vehicle and vehicle.arducopter_params else []
    defaults = sitl_defaults(scn.plant.frame, out, [*own, params_file(out, scn, bool(own))])
    argv = command(binary, speedup, defaults, instance)
    child: list[ArduCopter] = []
    done = threading.Event()
    result: dict = {}

    def client() -> None:
        try:
            result.update(
                mission(f"tcp:127.0.0.1:{5760 + 10 * instance}", sticks, modes, timeout_s)
            )
        except (Refused, ConnectionError, OSError) as e:
            result["error"] = str(e)
        finally:
            done.set()

    def started() -> None:
        child.append(ArduCopter(argv, out / "arducopter.log"))
        threading.Thread(target=client, daemon=True).start()

    try:
        served = serve(scn, out, port=json_port(instance), seed=seed, frame_rate_hz=FRAME_RATE_HZ,
                       meta={"plant": f"{vehicle.name if vehicle else 'solo'}, battery at "
                             "V_max", "seed": str(seed)},
                       started=started, sticks=sticks, rc_port=rc_port(instance), stop=done,
                       alive=lambda: child[0].exited() if child else None)  # fmt: skip
    finally:
        kept = [c.stop() for c in child]
    return served, result, kept


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--arducopter", help="the arducopter SITL binary ($ARDUCOPTER)")
    ap.add_argument("--out", type=Path, default=Path("logs/known-truth"))
    ap.add_argument("--seed", type=int, default=22, help="wind draw and sticks (22)")
    ap.add_argument("--instance", type=int, default=22, help="SITL instance (22)")
    ap.add_argument("--speedup", type=float, default=20.0, help="SITL's --speedup (20)")
    ap.add_argument("--timeout", type=float, default=60.0, help="per phase, wall s (60)")
    ap.add_argument("--vehicle", type=Path, help="a vehicle description (default: the Solo)")
    ap.add_argument("--cycles", type=int, default=1, help="Loiter and ACRO, this many times (1)")
    args = ap.parse_args()
    if args.cycles < 1:
        print(f"sitl_known_truth: --cycles: {args.cycles} is not 1 or more", file=sys.stderr)
        return 2
    try:
        binary = find_binary(args.arducopter)
        vehicle = None if args.vehicle is None else load_vehicle(args.vehicle)
        served, times, kept = fly(binary, args.out, args.seed, args.instance, args.speedup,
                                  args.timeout, vehicle, args.cycles)  # fmt: skip
    except SoloSimError as e:
        print(f"sitl_known_truth: {e}", file=sys.stderr)
        return 2
    if "error" in times:
        print(f"sitl_known_truth: {times['error']}", file=sys.stderr)
        return 1
    print(f"flown: {served.stats.line()}; ArduCopter's clock (s): "
          + ", ".join(f"{k} {v:.1f}" for k, v in times.items()))  # fmt: skip
    for k in kept:
        if k is not None:
            print(f"DataFlash logs: {k}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
