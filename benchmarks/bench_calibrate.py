"""How long ``solo-sim calibrate`` takes, per log, and where the time goes.

    python benchmarks/bench_calibrate.py [--quick] [--long LOG.bin] [--runs N]

Runs ``solo-sim calibrate LOG --out TMP`` as a user does (a fresh process each time: imports,
numba's cache, the log's parse, every fit and file) on the committed logs (the 4.x SITL logs
and log171), and on a long log (``--long`` or ``$SOLO_SIM_LONG_LOG``; its row is left out
without one: no 10-minute log is committed, data/sitl-solo/README.md says how to fly one).
Each log ``--runs`` times (3): this machine is shared and its speed drifts, so every run is
reported, not only the median. Where the time went: the seconds each progress line of the
last run carries (calibration/progress.py), per stage. Target (issue 23): a 10-minute log
under 60 s. Writes benchmarks/results_calibrate.md (not with ``--quick``, the CI smoke check:
one run of the short SITL log).
"""

import argparse
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SOLO_SIM = str(Path(sys.executable).parent / "solo-sim")
COMMITTED = [
    ROOT / "data" / "sitl-solo" / "solo_sitl_seed22.bin",
    ROOT / "data" / "sitl-quad-plus" / "quad_plus_sitl_seed23.bin",
    ROOT / "data" / "sitl-quad-x-heavy" / "quad_x_heavy_sitl_seed23.bin",
    ROOT / "data" / "solo-flight" / "log171.bin",
]
TARGET_S = 60.0  # issue 23: a 10-minute log
STAMP = re.compile(r"^(?P<text>\S.*?) \[(?P<t>\d+\.\d) s\]$")  # a stage's line, not a tick's
AIRBORNE = re.compile(r"^airborne (?P<a>[\d.]+)-(?P<b>[\d.]+) s")


def run_once(log: Path) -> tuple[float, list[str]]:
    """Wall seconds of one ``solo-sim calibrate`` and its console lines."""
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        done = subprocess.run([SOLO_SIM, "calibrate", str(log), "--out", d], capture_output=True,
                              text=True, check=False)  # fmt: skip
        wall = time.perf_counter() - t
    if done.returncode != 0:
        sys.exit(f"bench_calibrate: {log}: exit {done.returncode}: {done.stderr.strip()}")
    return wall, done.stdout.replace(d, "OUT").splitlines()


def stages(lines: list[str], wall: float) -> list[tuple[str, float]]:
    """(stage, seconds) from the stage lines' stamps: each stage lasts until the next one's
    line, the last until the run's own total (its "wrote ... in N s" line); what the process
    spent outside ``calibrate`` (imports, the exit) is the wall time less that total."""
    marks = [(m["text"], float(m["t"])) for s in lines if (m := STAMP.match(s))]
    total = next(float(s.rsplit(" in ", 1)[1][:-2]) for s in lines if s.startswith("wrote "))
    ends = [t for _, t in marks[1:]] + [total]
    rows = [("the process's start and exit (imports, numba's cache)", wall - total),
            ("the log's version and PARMs", marks[0][1] if marks else total)]  # fmt: skip
    return rows + [(_short(text), end - t) for (text, t), end in zip(marks, ends, strict=True)]


def _short(text: str) -> str:
    return text if len(text) <= 70 else text[:67] + "..."


def airborne_s(lines: list[str]) -> str:
    m = next((m for s in lines if (m := AIRBORNE.match(s))), None)
    return "log171's windows" if m is None else f"{float(m['b']) - float(m['a']):.0f} s"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="smoke check: one run, no file")
    ap.add_argument("--long", type=Path, default=os.environ.get("SOLO_SIM_LONG_LOG"),
                    help="a long log ($SOLO_SIM_LONG_LOG)")  # fmt: skip
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    logs = COMMITTED[:1] if args.quick else COMMITTED
    if args.long is not None and not args.quick:
        logs = [*logs, Path(args.long)]
    runs = 1 if args.quick else args.runs
    rows, breakdown = [], []
    for log in logs:
        walls, lines = [], []
        for _ in range(runs):
            wall, lines = run_once(log)
            walls.append(wall)
        rows.append((log, walls, lines))
        breakdown.append((log, stages(lines, walls[-1])))
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    out = [
        "# `solo-sim calibrate` wall time",
        "",
        f"`python benchmarks/bench_calibrate.py{' --quick' if args.quick else ''}"
        f"{' --long LOG' if args.long and not args.quick else ''}` on {platform.machine()}, "
        f"{os.cpu_count()} cores (shared with other work: load average {load} at the end), "
        f"Python {platform.python_version()}; each run a fresh `solo-sim calibrate LOG --out "
        "TMP` process, numba's cache warm.",
        "",
        "| log | size | airborne | runs (wall s) | median | target |",
        "|---|---|---|---|---|---|",
    ]
    for log, walls, lines in rows:
        long = log not in COMMITTED
        med = statistics.median(walls)
        verdict = (f"< {TARGET_S:g} s: {'met' if max(walls) < TARGET_S else 'missed'}"
                   if long else "")  # fmt: skip
        out.append(f"| `{log.name}`{' (long)' if long else ''} | {log.stat().st_size / 1e6:.1f} MB "
                   f"| {airborne_s(lines)} | {', '.join(f'{w:.1f}' for w in walls)} | "
                   f"{med:.1f} | {verdict} |")  # fmt: skip
    out += [
        "",
        "A 10-minute log (not committed: 16 MB): `python examples/sitl_known_truth.py "
        "--arducopter PATH --cycles 6` flies one, 654 s airborne (docs/sitl.md).",
        "",
        "## Where the time goes (the last run of each log, from its progress lines)",
        "",
    ]
    for log, parts in breakdown:
        out += [f"`{log.name}`:", "", "| stage | s |", "|---|---|"]
        out += [f"| {text} | {s:.1f} |" for text, s in parts]
        out.append("")
    text = "\n".join(out)
    print(text)
    if not args.quick:
        (ROOT / "benchmarks" / "results_calibrate.md").write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
