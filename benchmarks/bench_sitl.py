"""How fast the SITL bridge serves ArduPilot's JSON backend, against a fake of ArduPilot's side.

    python benchmarks/bench_sitl.py [--quick]

``solo-sim sitl --connect-only`` serves; tests/sitl_fake.py (Python, as SITL would: lockstep, one
packet, one reply) flies at full speed, at SITL's default frame rate (1200 Hz) and at 400 Hz
(ArduCopter's loop rate). Reported: frames per second flown in lockstep, the bridge's own time
per frame (parse, physics, reply, logging: ``busy_s`` in sitl.json) and so the frame rate it
could serve if ArduPilot answered at once, the machine's UDP round trip between two processes,
and the ``--speedup`` each supports. Writes benchmarks/results_sitl.md (not with --quick).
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="smoke check: short flights, no file")
    quick = ap.parse_args().quick
    seconds = 0.5 if quick else 20.0
    rtt = round_trip_us(500 if quick else 5000)
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for k, rate in enumerate((1200, 400)):
            rows.append(fly(rate, seconds, Path(d) / str(rate), 60 + k))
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
    text = "\n".join(lines)
    print(text)
    if not quick:
        (ROOT / "benchmarks" / "results_sitl.md").write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
