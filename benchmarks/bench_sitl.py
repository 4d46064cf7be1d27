"""How fast the SITL bridge serves ArduPilot's JSON backend, against a fake of ArduPilot's side.

    python benchmarks/bench_sitl.py [--quick]

``solo-sim sitl --connect-only`` serves; tests/sitl_fake.py (Python, as SITL would: lockstep, one
packet, one reply) flies at full speed, at SITL's default frame rate (1200 Hz) and at 400 Hz
(ArduCopter's loop rate). Reported: frames per second flown in lockstep, the bridge's own time
per frame (parse, physics, reply, logging: ``busy_s`` in sitl.json) and so the frame rate it
could serve if ArduPilot answered at once, the machine's UDP round trip between two processes,
and the ``--speedup`` each supports. Writes benchmarks/results_sitl.md (not with --quick).

With a real binary (``--arducopter PATH`` or ``$ARDUCOPTER``; the rows are left out without
one) it also flies ArduCopter SITL itself, idle on the ground with a MAVLink client attached,
at ``--frame-rate`` 1200, 800 and 400 Hz (``SIM_RATE_HZ`` the same) and ``--speedup 100``, and
reports the frames per second it sustained in lockstep and the version ArduCopter announced.
"""

import argparse
import json
import os
import platform
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

import sitl_fake  # noqa: E402

SOLO_SIM = str(Path(sys.executable).parent / "solo-sim")


def round_trip_us(n: int) -> float:
    """A bare UDP ping-pong between two Python processes (the lockstep's floor here)."""
    echo = ("import socket\ns = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)\n"
            "s.bind(('127.0.0.1', 0))\nprint(s.getsockname()[1], flush=True)\n"
            "while True:\n    d, a = s.recvfrom(4096)\n    if d == b'q':\n        break\n"
            "    s.sendto(d, a)\n")  # fmt: skip
    proc = subprocess.Popen([sys.executable, "-c", echo], stdout=subprocess.PIPE, text=True)
    port = int(proc.stdout.readline())
    c = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    c.settimeout(5)
    for _ in range(200):
        c.sendto(b"x" * 40, ("127.0.0.1", port))
        c.recvfrom(4096)
    t = time.perf_counter()
    for _ in range(n):
        c.sendto(b"x" * 40, ("127.0.0.1", port))
        c.recvfrom(4096)
    rtt = (time.perf_counter() - t) / n * 1e6
    c.sendto(b"q", ("127.0.0.1", port))
    proc.wait()
    return rtt


def fly(rate: int, seconds: float, out: Path, instance: int) -> dict:
    proc = subprocess.Popen([SOLO_SIM, "sitl", "--connect-only", "--duration", f"{seconds:g}",
                             "--out", str(out), "--instance", str(instance)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    proc.stdout.readline()  # serving
    fake = sitl_fake.FakeArduPilot(9002 + 10 * instance, rate_hz=rate)
    frames = round(seconds * rate)
    warm = min(frames // 10, rate)
    for _ in range(warm):
        fake.step([1000] * 4)
    t = time.perf_counter()
    for _ in range(frames - warm):
        fake.step([1100] * 4)
    lockstep = (frames - warm) / (time.perf_counter() - t)
    fake.close()
    proc.communicate(timeout=120)
    summary = json.loads((out / "sitl.json").read_text())
    return {"rate": rate, "lockstep": lockstep, "busy_us": summary["busy_s"] / frames * 1e6,
            "capacity": summary["capacity_frames_per_s"]}  # fmt: skip


def fly_real(binary: str, rate: int, seconds: float, out: Path, instance: int) -> dict:
    """ArduCopter SITL on the solo plant at ``rate`` frames per simulated second for
    ``seconds``, with a MAVLink client reading everything it sends (SITL waits for one)."""
    from pymavlink import mavutil

    out.mkdir(parents=True)
    parm = out / "rate.parm"
    parm.write_text(f"SIM_RATE_HZ {rate}\n", encoding="utf-8")
    proc = subprocess.Popen([SOLO_SIM, "sitl", "--arducopter", binary, "--speedup", "100",
                             "--frame-rate", str(rate), "--params", str(parm), "--duration",
                             f"{seconds:g}", "--out", str(out / "o"), "--instance", str(instance)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    proc.stdout.readline()  # serving
    version = ""
    m = mavutil.mavlink_connection(f"tcp:127.0.0.1:{5760 + 10 * instance}", retries=30)
    if m.wait_heartbeat(timeout=30) is not None:
        m.mav.command_long_send(m.target_system, m.target_component,
                                mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE,
                                0, mavutil.mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                                0, 0, 0, 0, 0, 0)  # fmt: skip
    while proc.poll() is None:
        msg = m.recv_match(blocking=True, timeout=1.0)
        if msg is not None and msg.get_type() == "AUTOPILOT_VERSION" and not version:
            v = msg.flight_sw_version  # major, minor, patch, release type (255: official)
            githash = bytes(msg.flight_custom_version).rstrip(b"\0").decode(errors="replace")
            kind = "" if v & 0xFF == 255 else "-dev"
            version = f"V{v >> 24}.{(v >> 16) & 0xFF}.{(v >> 8) & 0xFF}{kind} ({githash})"
    m.close()
    proc.communicate(timeout=120)
    summary = json.loads((out / "o" / "sitl.json").read_text())
    return {"rate": rate, "frames_per_s": summary["frames_per_s"], "version": version,
            "restarts": summary["restarts"], "simulated_s": summary["simulated_s"]}  # fmt: skip


def _verdict(real: list[dict], rate: int, bar: float) -> str:
    pace = next(r["frames_per_s"] / r["rate"] for r in real if r["rate"] == rate)
    return f"{rate} Hz {pace:.1f}x, {'met' if pace >= bar else 'missed'}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="smoke check: short flights, no file")
    ap.add_argument("--arducopter", default=os.environ.get("ARDUCOPTER") or None,
                    help="a real SITL binary to time as well (default: $ARDUCOPTER)")  # fmt: skip
    args = ap.parse_args()
    quick = args.quick
    seconds = 0.5 if quick else 20.0
    rtt = round_trip_us(500 if quick else 5000)
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for k, rate in enumerate((1200, 400)):
            rows.append(fly(rate, seconds, Path(d) / str(rate), 60 + k))
        real = [fly_real(args.arducopter, rate, 5.0 if quick else 60.0,
                         Path(d) / f"real{rate}", 70 + k)
                for k, rate in enumerate((1200, 800, 400))] if args.arducopter else []  # fmt: skip
    lines = [
        "# SITL bridge speed",
        "",
        f"`python benchmarks/bench_sitl.py{' --quick' if quick else ''}` on {platform.machine()}, "
        f"{os.cpu_count()} cores, Python {platform.python_version()}; {seconds:g} s flights of "
        "the solo plant, logged, against tests/sitl_fake.py at full speed (the first tenth, at "
        "most 1 s, not timed).",
        "",
        f"UDP round trip between two Python processes here: {rtt:.0f} µs.",
        "",
        "| SITL frame rate | flown in lockstep with the fake | bridge's own time per frame | "
        "frames/s the bridge could serve | `--speedup` that is |",
        "|---|---|---|---|---|",
        *(f"| {r['rate']} Hz | {r['lockstep']:.0f} frames/s = {r['lockstep'] / r['rate']:.1f}x "
          f"real time | {r['busy_us']:.0f} µs | {r['capacity']:.0f} | "
          f"{r['capacity'] / r['rate']:.1f}x |" for r in rows),
        "",
        "The lockstep rate is bounded by the round trip plus both sides' work per frame; the "
        "fake (Python, json.loads per reply) is slower than ArduPilot's C++ side, so a real "
        "`arducopter` reaches between the two columns. Target: `--speedup 10` or more.",
        "",
    ]  # fmt: skip
    if real:
        lines += [
            f"Against a real ArduCopter SITL (`{args.arducopter}`, AUTOPILOT_VERSION "
            f"{real[0]['version'] or 'not received'}), idle on the ground with a MAVLink client "
            "attached, "
            "`--speedup 100`, `--frame-rate` and `SIM_RATE_HZ` the same "
            f"({real[0]['simulated_s']:.0f} s simulated each):",
            "",
            "| frame rate | frames/s in lockstep | real time | restarts |",
            "|---|---|---|---|",
            *(f"| {r['rate']} Hz | {r['frames_per_s']:.0f} | {r['frames_per_s'] / r['rate']:.1f}x "
              f"| {r['restarts']} |" for r in real),
            "",
            "Targets (issue 22): at least 10x real time at 400 Hz and 5x at 1200 Hz: "
            + "; ".join(_verdict(real, rate, bar) for rate, bar in ((400, 10.0), (1200, 5.0)))
            + ". ArduCopter 4.7 will not arm at 400 Hz with its default 400 Hz loop (`PreArm: "
            "Gyro 0 rate 400Hz < loop ratex1.8 720Hz`, docs/sitl.md); 800 Hz is the lowest that "
            "flies. The lockstep pace follows the machine's wake-up latency (the UDP round trip "
            "above), which drifts here from run to run: docs/sitl.md lists the runs.",
            "",
        ]  # fmt: skip
    else:
        lines += ["A real ArduCopter: not measured (no `--arducopter` or `$ARDUCOPTER`).", ""]
    text = "\n".join(lines)
    print(text)
    if not quick:
        (ROOT / "benchmarks" / "results_sitl.md").write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
