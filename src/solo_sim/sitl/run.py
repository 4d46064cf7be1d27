"""``solo-sim sitl``: check the options, serve the JSON backend, run arducopter, report."""

import json
import math

from .. import interrupts
from ..errors import InputError
from ..files import write_text
from ..resources import resolve_file
from ..runner import prepare_out_dir
from ..scenario import OVERRIDE_FLAGS, load_scenario, with_overrides
from ..vehicle_file import open_vehicle, with_vehicle
from .bridge import json_port, serve
from .launch import ArduCopter, command, find_binary
from .params import sitl_defaults


def check_speedup_and_instance(args) -> None:
    """The options every command that launches arducopter takes (sitl, sitl-replay)."""
    if not (math.isfinite(args.speedup) and 0.0 < args.speedup <= 1000.0):
        raise InputError(f"--speedup: must be > 0 and <= 1000, got {args.speedup:g}")
    if not 0 <= args.instance <= 99:
        raise InputError(f"--instance: must be between 0 and 99, got {args.instance}")


def _checked(args) -> None:
    check_speedup_and_instance(args)
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise InputError(f"--duration: must be > 0 s, got {args.duration:g}")
    if args.live and not 1 <= args.port <= 65535:
        raise InputError(f"--port: must be between 1 and 65535, got {args.port}")
    if args.frame_rate is not None and not 100 <= args.frame_rate <= 10000:
        raise InputError(f"--frame-rate: must be between 100 and 10000 Hz, got {args.frame_rate}")
    for p in args.params:
        if not p.is_file():
            raise InputError(f"--params: {p}: no such file")


def run_sitl(args) -> int:
    _checked(args)
    vehicle = None if args.vehicle is None else open_vehicle(args.vehicle, args.plant)
    scn = with_overrides(load_scenario(resolve_file("nominal")), plant=args.plant or "solo",
                         seed=args.seed, names=OVERRIDE_FLAGS)  # fmt: skip
    if vehicle is not None:
        scn = with_vehicle(scn, vehicle)
    if scn.plant.allocation != "firmware":
        what = f"--vehicle: {vehicle.path}: plant" if vehicle else "--plant"
        raise InputError(f"{what}: SITL drives the motors with PWM on an X frame or a + frame "
                         f"behind the firmware's allocation; the {scn.plant.preset} plant's "
                         f"allocation is {scn.plant.allocation!r} (use solo)")  # fmt: skip
    binary = None if args.connect_only else find_binary(args.arducopter)
    out = prepare_out_dir(args.out)
    port = json_port(args.instance)
    own = [vehicle.arducopter_params] if vehicle and vehicle.arducopter_params else []
    defaults = sitl_defaults(scn.plant.frame, out, [*own, *(p.resolve() for p in args.params)])
    argv = None if binary is None else command(binary, args.speedup, defaults, args.instance)
    live = None
    if args.live:
        from ..logging.live import LiveServer
        from ..sim import scenario_vehicle

        live = LiveServer(scenario_vehicle(scn).model, port=args.port, paced=False)
        print(f"live: Foxglove WebSocket on ws://127.0.0.1:{live.port}", flush=True)
    child: list[ArduCopter] = []

    def started() -> None:
        print(f"sitl: JSON physics on 127.0.0.1:{port}; ArduPilot's MAVLink on TCP "
              f"{5760 + 10 * args.instance} (it waits for a client there), "
              f"{5762 + 10 * args.instance} and {5763 + 10 * args.instance}, bound to 0.0.0.0",
              flush=True)  # fmt: skip
        if argv is not None:
            child.append(ArduCopter(argv, out / "arducopter.log"))
            print(f"sitl: started {' '.join(argv)} (pid {child[0].proc.pid}, output "
                  f"{child[0].log_path})", flush=True)  # fmt: skip
        else:
            print("sitl: --connect-only: start arducopter with --model JSON:127.0.0.1 "
                  f"-I{args.instance} --defaults {','.join(map(str, defaults))}",
                  flush=True)  # fmt: skip

    meta = {"plant": scn.plant.preset, "vehicle": str(vehicle.path if vehicle else ""),
            "seed": str(args.seed), "speedup": f"{args.speedup:g}",
            "arducopter": str(binary or "connect-only"),
            "defaults": ",".join(map(str, defaults))}  # fmt: skip
    try:
        served = serve(scn, out, port=port, duration_s=args.duration, seed=args.seed,
                       frame_rate_hz=args.frame_rate,
                       imu_noise=args.imu_noise, live=live, meta=meta, started=started,
                       alive=lambda: child[0].exited() if child else None)  # fmt: skip
    finally:
        kept = [c.stop() for c in child]
        if live is not None:
            live.close()
    stats = served.stats
    summary = {"status": served.status, "reason": served.reason, **_stats(stats),
               "logs": [p.name for p in served.logs],
               "arducopter": str(binary) if binary else None}  # fmt: skip
    write_text(out / "sitl.json", json.dumps(summary, indent=2) + "\n")
    print(f"sitl: {served.status}" + (f" ({served.reason})" if served.reason else "")
          + f": {stats.line()}")  # fmt: skip
    for p in served.logs:
        print(f"log: {p}")
    for k in kept:
        if k is not None:
            print(f"ArduCopter's own logs: {k}")
    if served.status == "interrupted":
        return interrupts.exit_status()
    return 1 if served.status in ("diverged", "failed") else 0


def _stats(stats) -> dict:
    return {"frames": stats.frames, "frames_per_s": round(stats.frames_per_s, 1),
            "frame_rate_hz": stats.frame_rate_hz, "simulated_s": stats.simulated_s,
            "wall_s": round(stats.wall_s, 3), "busy_s": round(stats.busy_s, 3),
            "capacity_frames_per_s": round(stats.capacity_frames_per_s, 1),
            "replies_resent": stats.resent,
            "bad_packets": stats.bad_packets, "restarts": stats.restarts}  # fmt: skip
