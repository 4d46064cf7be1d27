"""The ``solo-sim`` command line. Exit status: 0 done, 1 a run diverged or failed, 2 bad input,
141 its output pipe closed early (``| head``, quietly: ``stdio``), 130 and 143 interrupted.

Heavy modules (MuJoCo, numba, matplotlib) are imported inside the commands, so ``--help`` and
argument errors are immediate.
"""

import argparse
import json
import os
import re
import sys
from pathlib import Path

from . import __version__, interrupts, stdio
from .errors import InputError, SoloSimError, printable
from .resources import bundled, resolve_file

DEFAULT_OUT = Path("logs")
# The built-in controllers' names, for --help without importing numba (``solo_sim.controllers``
# does); tests/test_cli_newcomer.py checks that it is ``controllers.REGISTRY``'s keys, in order.
BUILTIN_CONTROLLERS = ("atsmc", "smc", "atsm", "aqcsm", "pid")
CONTROLLER_FORMS = "FILE.py:NAME (from a Python file) or package.module:NAME (from a module)"


def _warn(line: str) -> None:
    print(f"solo-sim: warning: {line}", file=sys.stderr, flush=True)


def _add_plant(p: argparse.ArgumentParser, default: str) -> None:
    p.add_argument(
        "--plant",
        choices=("paper", "solo"),
        help=f"plant preset: paper (the paper's idealised plant) or solo (the real Solo, "
        f"identified from its flight log); default: {default}",
    )


def _add_vehicle(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vehicle", metavar="PATH",
                   help="fly a vehicle file (a vehicle.toml, or a folder solo-sim calibrate "
                   "wrote): its [plant] in place of the scenario's and --plant's, its "
                   "[vehicle] keys over the scenario's; its name goes into the output "
                   "names")  # fmt: skip


def _with_vehicle(scn, args: argparse.Namespace):
    """``scn`` flown by ``--vehicle``'s file, if given (not with ``--plant``: one plant)."""
    vf = _vehicle(args)
    if vf is None:
        return scn
    from .vehicle_file import with_vehicle

    return with_vehicle(scn, vf)


def _vehicle(args: argparse.Namespace):
    """``--vehicle``'s file, read and checked (None without the flag; not with ``--plant``)."""
    if args.vehicle is None:
        return None
    from .vehicle_file import open_vehicle

    return open_vehicle(args.vehicle, args.plant)


def _add_video(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--video",
        action="store_true",
        help="render an MP4 per run (offscreen, EGL or OSMesa) and log it to the MCAP",
    )
    p.add_argument("--fps", type=int, default=30, help="video frames per simulated second (30)")
    p.add_argument("--size", default="1280x720", metavar="WxH", help="video size (1280x720)")


def _video_options(args: argparse.Namespace):
    """Checked video options, or None without --video; picks the GL backend before MuJoCo loads."""
    if not getattr(args, "video", False):
        # MuJoCo loads a GL binding at import unless told not to: a run without --video needs none.
        os.environ["MUJOCO_GL"] = "disable"
        return None
    from .render import select_gl_backend

    m = re.fullmatch(r"(\d+)x(\d+)", args.size)
    if not m:
        raise InputError(
            f"--size: expected WIDTHxHEIGHT in pixels, e.g. 1280x720; got {args.size!r}"
        )
    width, height = int(m[1]), int(m[2])
    if not (1 <= args.fps <= 240):
        raise InputError(f"--fps: must be between 1 and 240, got {args.fps}")
    select_gl_backend(notice=lambda line: print(line, file=sys.stderr))
    from .runner import VideoOptions  # imports MuJoCo: only once MUJOCO_GL is chosen

    return VideoOptions(args.fps, width, height)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="solo-sim",
        description="MuJoCo testbed for quadrotor attitude control on the 3DR Solo.",
    )
    p.add_argument("--version", action="version", version=f"solo-sim {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    scenarios = ", ".join(bundled("scenario"))

    r = sub.add_parser(
        "run",
        help="run one scenario file; write one .mcap and metrics.json",
        description="Run one scenario; write one .mcap log and metrics.json into --out (on a "
        "plant other than the paper's, the plant is in both names: metrics_solo.json).",
        epilog=f"Controllers: a built-in one ({', '.join(BUILTIN_CONTROLLERS)}), "
        f"{CONTROLLER_FORMS}; `solo-sim controllers` lists them with their gains. "
        f"Bundled scenarios, usable by name from any folder: {scenarios}.",
    )
    r.add_argument(
        "scenario",
        metavar="SCENARIO",
        help=f"scenario TOML file, or a bundled scenario's name ({scenarios})",
    )
    r.add_argument(
        "--controller",
        metavar="NAME",
        help=f"controller (overrides the scenario's): {', '.join(BUILTIN_CONTROLLERS)}, "
        f"{CONTROLLER_FORMS}",
    )
    _add_plant(r, "the scenario's [plant] preset")
    _add_vehicle(r)
    r.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder (default: logs)")
    r.add_argument("--seed", type=int, help="random seed (overrides the scenario's)")
    r.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="simulated seconds (overrides the scenario's; references hold)",
    )
    _add_video(r)
    r.add_argument(
        "--live",
        action="store_true",
        help="serve the run on a Foxglove WebSocket at 127.0.0.1, paced to real time",
    )
    r.add_argument("--port", type=int, default=8765, help="--live port (8765)")

    rep = sub.add_parser("reproduce", help="run the paper's three scenarios and write a report")
    rep.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_OUT / "reproduce",
        help="output folder (default: logs/reproduce)",
    )
    rep.add_argument(
        "--plant",
        choices=("paper", "solo"),
        help="also fly the paper's scenarios on this plant (the report's plant section; the "
        "reproduction itself is always on the paper's plant)",
    )
    rep.add_argument("--vehicle", metavar="PATH",
                     help="fly the paper's three scenarios on this vehicle (a vehicle.toml or a "
                     "folder solo-sim calibrate wrote) in place of Table 1's Solo, as --plant "
                     "solo does; the report still ends with the solo plant's section")  # fmt: skip
    _add_video(rep)

    everyone = f"comma-separated names (default: {','.join(BUILTIN_CONTROLLERS)})"
    c = sub.add_parser("compare", help="every controller on every scenario: table, figures, claims")
    c.add_argument(
        "scenarios",
        nargs="*",
        metavar="SCENARIO",
        help=f"scenario files or bundled names ({scenarios}; default: the paper's three)",
    )
    c.add_argument("--controllers", help=everyone)
    c.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_OUT / "compare",
        help="output folder (default: logs/compare)",
    )
    c.add_argument("--duration", type=float, metavar="S", help="simulated seconds for every run")
    _add_plant(c, "each scenario's [plant] preset")
    _add_vehicle(c)
    _add_video(c)

    rl = sub.add_parser("replay-log", help="fly the simulated Solo with a real log's set-points")
    rl.add_argument("log", type=Path, help="ArduPilot DataFlash log (.bin)")
    rl.add_argument(
        "--window",
        default=None,
        metavar="START:END",
        help="log time window in seconds (default: the airborne flight, 86:217)",
    )
    _add_plant(rl, "paper")
    _add_vehicle(rl)
    rl.add_argument("--controllers", help=everyone)
    rl.add_argument(
        "--actuation",
        choices=("ideal", "rotor"),
        default="ideal",
        help="rotor thrust model (default: ideal, the paper's assumption)",
    )
    rl.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_OUT / "replay",
        help="output folder (default: logs/replay)",
    )
    va = sub.add_parser(
        "validate",
        help="score a plant against a real log: rate-loop and attitude replays, Bode, J, goals",
        description="Replay a log window on a plant twice (the log's rate targets into the "
        "firmware's rate loop; the pid on the log's attitude set-points) and write "
        "validation.md, validation.json, attitude_series.csv and rate_series.csv into --out.",
        epilog="docs/validation.md explains every number and its bar.",
    )
    va.add_argument("log", type=Path, help="ArduPilot DataFlash log (.bin)")
    va.add_argument("--window", default=None, metavar="START:END",
                    help="log time window in seconds (default: the held-out Loiter window, "
                    "150:217; 86:150 for development)")  # fmt: skip
    _add_plant(va, "solo")
    va.add_argument("--vehicle", metavar="DIR",
                    help="score a twin (a folder solo-sim calibrate wrote, or its vehicle.toml) "
                    "in place of --plant; on an ArduCopter 4.x log, required: its rate loop on "
                    "the windows its calibration held out (docs/validation.md)")  # fmt: skip
    va.add_argument("--out", type=Path, default=DEFAULT_OUT / "validate",
                    help="output folder (default: logs/validate)")  # fmt: skip
    sw = sub.add_parser("sweep", help="many runs of one scenario: process pool or Dask cluster",
                        description="Run every run of a sweep file (a base scenario, the values "
                        "to vary, and optionally vehicle = \"PATH\": a vehicle file or a "
                        "calibrate folder that flies every run; docs/user-guide.md, "
                        "Sweeps).")  # fmt: skip
    sweeps = ", ".join(bundled("sweep"))
    sw.add_argument("sweep", metavar="SWEEP",
                    help=f"sweep TOML file, or a bundled sweep's name ({sweeps})")  # fmt: skip
    sw.add_argument("--out", type=Path, default=DEFAULT_OUT / "sweep",
                    help="output folder (default: logs/sweep)")  # fmt: skip
    sw.add_argument(
        "--workers", type=int, help="local worker processes (default: every core it may use)"
    )
    sw.add_argument("--scheduler", metavar="ADDRESS",
                    help="run on the Dask cluster at ADDRESS (tcp://HOST:PORT)")  # fmt: skip
    sw.add_argument("--resume", action="store_true", help="finish an interrupted sweep in --out")
    sw.add_argument("--logs", action="store_true", help="also write one MCAP per run")

    ck = sub.add_parser("check", help="validate a log: CRCs, summary, message order, decoding")
    ck.add_argument("log", type=Path, help="the MCAP log (.mcap, or a killed run's .mcap.tmp)")
    ls = sub.add_parser("controllers", help="list the controllers solo-sim can see, with gains")
    ls.add_argument("names", nargs="*", help="also describe these (FILE.py:NAME, module:NAME)")
    cal = sub.add_parser("calibrate", help="identify the solo plant's numbers from a flight log")
    cal.add_argument("log", type=Path, help="ArduPilot DataFlash log (.bin)")
    cal.add_argument("--out", type=Path, default=DEFAULT_OUT / "calibrate",
                     help="output folder (default: logs/calibrate)")  # fmt: skip
    cal.add_argument("--fit", metavar="START:END[,...]",
                     help="ArduCopter 4.x logs: the fit windows in log seconds, the hover "
                     "(Loiter) window first, then the excitation (ACRO) ones (default: by the "
                     "rule of calibration/segments.py, printed)")  # fmt: skip
    cal.add_argument("--mass", type=float, metavar="KG",
                     help="ArduCopter 4.x logs: the vehicle's mass, kg (default: the Solo's "
                     "1.5, Table 1)")  # fmt: skip
    cal.add_argument("--arm", type=float, metavar="M",
                     help="ArduCopter 4.x logs: centre-to-rotor arm length, m (default: the "
                     "Solo's 0.205)")  # fmt: skip
    cal.add_argument("--inertia", metavar="IXX,IYY,IZZ",
                     help="ArduCopter 4.x logs: principal moments of inertia, kg m^2 (default: "
                     "the Solo's, scaled by mass x arm^2 when --mass or --arm is "
                     "given)")  # fmt: skip
    cal.add_argument("--rotor-inertia", type=float, metavar="KG_M2",
                     help="ArduCopter 4.x logs: one rotor's (propeller and motor bell) inertia "
                     "about its shaft, kg m^2, for the spin-up reaction on yaw (default: the "
                     "Solo's assumed 2.5e-5)")  # fmt: skip
    cal.add_argument("--hover-rotor-speed", type=float, metavar="RAD_S",
                     help="ArduCopter 4.x logs: the rotors' speed at hover, rad/s (default: "
                     "the Solo's derived 525)")  # fmt: skip
    cal.add_argument("--holdout", metavar="START:END[,...]",
                     help="ArduCopter 4.x logs: the windows no fit reads, kept for validate "
                     "(default: the rule's, the last third of the longest hover and of each "
                     "excitation stretch)")  # fmt: skip
    st = sub.add_parser(
        "sitl", help="fly ArduCopter SITL against the MuJoCo Solo (ArduPilot's JSON backend)",
        description="Serve ArduPilot's JSON physics backend with the solo plant, launch the "
        "given arducopter SITL binary against it, and log the flight to MCAP.",
        epilog="MAVLink: ArduPilot's own sockets, TCP 5760 (SITL waits for a client there), 5762, "
        "5763, plus 10 per instance; they bind 0.0.0.0. ArduPilot is not part of solo-sim: see "
        "docs/sitl.md for building arducopter.",
    )  # fmt: skip
    st.add_argument("--arducopter", metavar="PATH", help="the SITL binary (default: $ARDUCOPTER)")
    st.add_argument("--connect-only", action="store_true",
                    help="launch nothing: serve an arducopter the user started")  # fmt: skip
    st.add_argument("--speedup", type=float, default=1.0, help="SITL's --speedup (1)")
    st.add_argument("--frame-rate", type=int, metavar="HZ",
                    help="physics frames per simulated second, which SITL follows (default: "
                         "the rate of SITL's first packet, 1200)")  # fmt: skip
    st.add_argument("--plant", help="the plant (default: solo, PWM-driven motors)")
    st.add_argument("--vehicle", type=Path, metavar="PATH",
                    help="a vehicle file (its own [vehicle] and [plant] tables, in place of "
                         "--plant's) or a folder solo-sim calibrate wrote (docs/sitl.md)"
                    )  # fmt: skip
    st.add_argument("--params", type=Path, action="append", default=[], metavar="FILE",
                    help="parameter file loaded after the Solo's (repeatable)")  # fmt: skip
    st.add_argument("--out", type=Path, default=DEFAULT_OUT / "sitl",
                    help="output folder (default: logs/sitl)")  # fmt: skip
    st.add_argument("--duration", type=float, metavar="S",
                    help="stop after S simulated seconds (default: until Ctrl-C)")  # fmt: skip
    st.add_argument("--instance", type=int, default=0, metavar="N",
                    help="SITL instance: JSON port 9002 + 10 N (0)")  # fmt: skip
    st.add_argument("--seed", type=int, default=0, help="wind and IMU-noise seed (0)")
    st.add_argument("--imu-noise", action="store_true",
                    help="add the plant's gyro and accelerometer noise and gyro bias")  # fmt: skip
    st.add_argument("--live", action="store_true",
                    help="also serve the flight on a Foxglove WebSocket at 127.0.0.1")  # fmt: skip
    st.add_argument("--port", type=int, default=8765, help="--live port (8765)")
    sr = sub.add_parser(
        "sitl-replay", help="replay a real log's sticks through a real ArduCopter in SITL, scored",
        description="Fly ArduCopter SITL on the solo plant: take off to the log's altitude, "
        "Loiter, play the log's pilot sticks (RCIN 1-4) in lockstep with simulated time, land; "
        "then score SITL's DataFlash log against the real one as `validate` does (who = sitl).",
        epilog="ArduPilot is not part of solo-sim: see docs/sitl.md for building arducopter.",
    )  # fmt: skip
    sr.add_argument("log", type=Path, help="the real flight's DataFlash log (.bin)")
    sr.add_argument("--arducopter", metavar="PATH", help="the SITL binary (default: $ARDUCOPTER)")
    sr.add_argument("--window", metavar="START:END",
                    help="log seconds to score (default 150:217)")  # fmt: skip
    sr.add_argument("--speedup", type=float, default=100.0,
                    help="SITL's --speedup (100: as fast as lockstep goes)")  # fmt: skip
    sr.add_argument("--frame-rate", type=int, default=1200, metavar="HZ",
                    help="physics frames per simulated second (1200)")  # fmt: skip
    sr.add_argument("--instance", type=int, default=0, metavar="N",
                    help="SITL instance: ports + 10 N (0)")  # fmt: skip
    sr.add_argument("--seed", type=int, default=0, help="the plant's turbulence seed (0)")
    sr.add_argument("--timeout", type=float, default=300.0, metavar="S",
                    help="wall seconds each flight step may take (300)")  # fmt: skip
    sr.add_argument("--out", type=Path, default=DEFAULT_OUT / "sitl-replay",
                    help="output folder (default: logs/sitl-replay)")  # fmt: skip
    rc = sub.add_parser("recover", help="salvage a killed run's log into a valid, indexed file")
    rc.add_argument("log", type=Path, help="the log (e.g. the .mcap.tmp a killed run left)")
    rc.add_argument("--out", type=Path, help="output file, or a folder for "
                    "<stem>.recovered.mcap in it (default: beside the log)")  # fmt: skip
    rc.add_argument("--force", action="store_true",
                    help="overwrite an existing output file (never the log itself)")  # fmt: skip
    return p


def _cmd_check(args: argparse.Namespace) -> int:
    from .logging.check import check

    rep = check(args.log)
    span = (
        "" if rep.first_ns is None else f", {rep.first_ns / 1e9:.3f} to {rep.last_ns / 1e9:.3f} s"
    )
    counts = ", ".join(f"{t} {n}" for t, n in sorted(rep.messages.items()))
    print(f"{args.log}: {'valid' if rep.ok else 'INVALID'} ({counts or 'no messages'}{span})")
    for p in rep.problems:
        print(f"  {p}")
    return 0 if rep.ok else 1


def _cmd_recover(args: argparse.Namespace) -> int:
    from .logging.check import check
    from .logging.recover import recover

    rec = recover(args.log, args.out, force=args.force)
    rep = check(rec.path)
    of = "" if rec.expected in (None, rec.kept) else f" of {rec.expected}"
    notes = "".join(f"; {n}" for n in rec.notes())
    state = "valid" if rep.ok else "INVALID"
    print(f"recovered {rec.kept}{of} messages into {rec.path} ({state}){notes}")
    for p in rep.problems:
        print(f"  {p}")
    return 0 if rep.ok else 1


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep import SWEEP_FLAGS, run_sweep

    sweep = resolve_file(args.sweep, "sweep")
    table, counts = run_sweep(sweep, args.out, args.workers, args.scheduler, args.resume,
                              args.logs, SWEEP_FLAGS)  # fmt: skip
    print(f"table: {table}")
    print(", ".join(f"{n} {s}" for s, n in sorted(counts.items())))
    return 0 if set(counts) <= {"ok"} else 1


def _cmd_run(args: argparse.Namespace) -> int:
    from .controllers import display_name
    from .metrics import format_table
    from .runner import flown_on, out_folder, run_scenario
    from .scenario import OVERRIDE_FLAGS, late_steps_warning, load_scenario, with_overrides
    from .sim import scenario_vehicle

    video = args.video_options
    scn = with_overrides(
        load_scenario(resolve_file(args.scenario)), duration_s=args.duration, seed=args.seed,
        controller=args.controller, plant=args.plant, names=OVERRIDE_FLAGS,
    )  # fmt: skip
    scn = _with_vehicle(scn, args)
    if args.live and not 1 <= args.port <= 65535:
        raise InputError(f"--port: must be between 1 and 65535, got {args.port}")
    # The checks run_scenario makes before it writes anything, made here first so that a warning
    # never comes before the one line of an input error (the vehicle is cached: no cost).
    model = scenario_vehicle(scn).model
    live = None
    kwargs = {}
    if args.live:  # a port in use is found before any output exists
        from .logging.live import LIVE_BLOCK_S, LiveServer

        live = LiveServer(model, port=args.port)
        kwargs = {"on_block": live.publish, "block_s": LIVE_BLOCK_S}
    try:
        with out_folder(args.out):
            if line := late_steps_warning(scn):
                _warn(line)
            if live is not None:
                print(f"live: Foxglove WebSocket on ws://127.0.0.1:{live.port}", flush=True)
            out = run_scenario(scn, args.out, video=video, **kwargs)
    finally:
        if live is not None:
            live.close()
    print(
        f"{printable(scn.name)} with {display_name(scn.controller.name)} on "
        f"{flown_on(scn.plant.preset, scn.vehicle_name)}, seed {scn.seed}: "
        f"{out.result.status}" + (f" ({out.result.reason})" if out.result.reason else "")
    )
    print(format_table(out.metrics))
    print(f"log: {out.log_path}\nmetrics: {out.metrics_path}")
    if out.video_path is not None:
        print(f"video: {out.video_path}")
    return 0 if out.result.status == "ok" else 1


def _cmd_sitl(args: argparse.Namespace) -> int:
    from .sitl.run import run_sitl

    return run_sitl(args)


def _cmd_sitl_replay(args: argparse.Namespace) -> int:
    from .sitl.replay import run_sitl_replay

    return run_sitl_replay(args)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .paper.reproduce import reproduce

    report, failed = reproduce(args.out, video=args.video_options,
                               plant=_vehicle(args) or args.plant)  # fmt: skip
    print(f"report: {report}")
    print(report.read_text(encoding="utf-8").split("## Metrics")[0].strip())
    return _outcome(failed)


def _cmd_compare(args: argparse.Namespace) -> int:
    from .paper.compare import compare, parse_controllers
    from .scenario import OVERRIDE_FLAGS

    report, failed = compare(
        [resolve_file(s) for s in args.scenarios],
        parse_controllers(args.controllers),
        args.out,
        duration_s=args.duration,
        video=args.video_options,
        plant=args.plant,
        warn=_warn,
        override_names=OVERRIDE_FLAGS,
        vehicle=_vehicle(args),
    )
    print(f"report: {report}")
    print(report.read_text(encoding="utf-8").split("## Metrics")[0].strip())
    return _outcome(failed)


def _cmd_replay(args: argparse.Namespace) -> int:
    from .paper.compare import parse_controllers
    from .validation.replay import replay, write_replay

    rp = replay(args.log, args.window, parse_controllers(args.controllers), args.actuation,
                plant=_vehicle(args) or args.plant or "paper")  # fmt: skip
    report = write_replay(rp, args.log, args.out)
    print(f"report: {report}")
    print(report.read_text(encoding="utf-8").split("Where the model")[0].strip())
    return _outcome(rp.failed)


def _cmd_validate(args: argparse.Namespace) -> int:
    from .calibration.compat import is_4x
    from .files import check_out_dir
    from .validation.flightlog import read_version
    from .validation.report import summary_lines, validate, write_validation

    check_out_dir(args.out, "--out")  # before minutes of flying, and without creating it
    vehicle = _vehicle(args)
    if is_4x(read_version(args.log)):
        return _validate_4x(args, vehicle)
    v = validate(args.log, args.window, vehicle or args.plant or "solo", warn=_warn)
    report = write_validation(v, args.log, args.out)
    print(f"report: {report}")
    for line in summary_lines(v):
        print(line)
    failed = [f"{n.replace('_', ' ')}: {st}" for n, st in v.status.items() if st != "ok"]
    return _outcome(failed)


def _validate_4x(args: argparse.Namespace, vehicle) -> int:
    """``validate`` on an ArduCopter 4.x log: a twin's rate loop on its held-out windows."""
    from .validation.rate4x import summary_lines, validate_4x, write_validation_4x

    if vehicle is None:
        raise InputError(f"--vehicle: {args.log} is an ArduCopter 4.x log, which validate scores "
                         "a twin on: give --vehicle DIR, the folder solo-sim calibrate "
                         f"{args.log} --out DIR wrote")  # fmt: skip
    v = validate_4x(args.log, vehicle, args.window, warn=_warn)
    report = write_validation_4x(v, args.out)
    print(f"report: {report}")
    for line in summary_lines(v):
        print(line)
    return 0


def _outcome(failed: list[str]) -> int:
    """The last line of a command that flies many runs, and its exit status: 1 if any of them,
    in any section, did not finish ok."""
    if not failed:
        print("every run finished ok")
        return 0
    runs = f"{len(failed)} run{'s' if len(failed) > 1 else ''}"
    print(f"{runs} did not finish ok: " + "; ".join(failed))
    return 1


def _cmd_controllers(args: argparse.Namespace) -> int:
    import dataclasses

    from .controllers import available, canonical_name, controller_class, display_name
    from .controllers.base import gain_text

    names = dict(available())
    for n in args.names:
        names[canonical_name(n)] = ""
    for name, source in names.items():
        cls = controller_class(name, "solo-sim controllers")
        source = source or getattr(cls, "source", cls.__module__)
        kind = "Python callback" if hasattr(cls, "target") else "compiled"
        rate = f", runs at {cls.native_rate_hz} Hz" if cls.native_rate_hz else ""
        print(f"{display_name(name)}  ({kind}{rate}; {source})")
        doc = (cls.__doc__ or "").strip().splitlines()
        if doc:
            print(f"    {doc[0]}")
        gains = cls.default_gains()
        for f in dataclasses.fields(gains):
            print(f"    gains.{f.name.rstrip('_')} = {gain_text(getattr(gains, f.name))}")
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from .calibration import calibrate
    from .calibration.airframe import airframe

    frame = airframe(args.mass, args.arm, args.inertia, args.rotor_inertia,
                     args.hover_rotor_speed)  # fmt: skip
    toml, report = calibrate(args.log, args.out, out_option="--out", fit=args.fit,
                             holdout=args.holdout, frame=frame)  # fmt: skip
    print(f"calibration: {toml}\nreport: {report}")
    # What to do with the file: a scenario's [plant] table names it (absolute here, so the lines
    # work from a scenario in any folder; json's string is a TOML basic string).
    path = json.dumps(str(toml.resolve()), ensure_ascii=False)
    print(
        "to fly the solo plant with these numbers, put in a scenario file (solo-sim run it):\n"
        f'  [plant]\n  preset = "solo"\n  calibration = {path}'
    )
    return 0


COMMANDS = {
    "run": _cmd_run,
    "reproduce": _cmd_reproduce,
    "compare": _cmd_compare,
    "replay-log": _cmd_replay,
    "validate": _cmd_validate,
    "sweep": _cmd_sweep,
    "calibrate": _cmd_calibrate,
    "controllers": _cmd_controllers,
    "check": _cmd_check,
    "recover": _cmd_recover,
    "sitl": _cmd_sitl,
    "sitl-replay": _cmd_sitl_replay,
}


def main(argv: list[str] | None = None) -> int:
    return stdio.guarded(lambda: _main(argv))


def _main(argv: list[str] | None) -> int:
    args = _parser().parse_args(argv)
    with interrupts.handling():
        try:
            args.video_options = _video_options(args)
            status = COMMANDS[args.command](args)
            interrupts.check()  # a stop that arrived where Python could not raise it
            return status
        except SoloSimError as exc:
            print(f"solo-sim: error: {exc}", file=sys.stderr)
            return exc.exit_code
        except OSError as exc:  # an output the commands write without a handler of their own
            if stdio.lost_reader(exc):
                raise  # `| head` has read what it wanted: stdio.guarded ends it quietly
            if interrupts.caused(exc):
                return interrupts.report()
            where = f"{exc.filename}: " if exc.filename else ""
            print(f"solo-sim: error: {printable(where)}{exc.strerror or exc}", file=sys.stderr)
            return 1
        except BaseException as exc:
            if interrupts.caused(exc):
                return interrupts.report()
            raise


if __name__ == "__main__":
    sys.exit(main())
