"""Fault injection: real SIGKILLs and SIGINTs at random moments of real ``solo-sim run``s.

Each trial starts ``solo-sim run`` (the real command line, in a fresh process) on a long run and
sends it SIGKILL or SIGINT at a moment drawn uniformly from the trial's window of wall time
(start-up, compiling or loading the cache, simulating, writing). Then it looks at what is left:

* SIGKILL: the ``.mcap.tmp`` goes through ``solo-sim recover``; the loss is the end of the last
  block handed to the log writer (recorded by the child just before it hands it on) minus the
  last message recovered: 0, or one block (0.25 s) when the kill came while it was written;
* SIGINT: exit 130 and a ``.partial.mcap`` that ``solo-sim check`` calls valid, or, before the
  first block, nothing; the loss is measured the same way (the promise is zero).

A trial fails if anything else happens (a traceback, another exit status, an invalid file, a
``.tmp`` left after SIGINT, an exit 0). Usage::

    python benchmarks/fault_campaign.py --kills 20 --interrupts 20 --seed 0 --jobs 2

Results go to stdout as Markdown (docs/reliability.md quotes them).
"""

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
SCENARIO = REPO / "scenarios" / "nominal.toml"
STEM = "nominal_atsmc_seed0"

# The real command line (its console script's entry point), with one addition: each block, as it
# is handed to the log writer, first appends its end time to a progress file (plain writes: the
# page cache outlives a killed process).
# The addition imports solo_sim.runner early, so it guards that import as solo_sim.entry guards
# the command line's.
CHILD = """
import os, sys
from solo_sim import entry
try:
    from solo_sim import runner
except KeyboardInterrupt:
    print("solo-sim: interrupted (SIGINT)", file=sys.stderr)
    sys.exit(130)
progress = os.open(sys.argv[1], os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
real_run = runner.run
def run(scn, on_block=None, **kw):
    def each(block):
        os.write(progress, f"{float(block['t_s'][-1])!r}\\n".encode())
        on_block(block)
    return real_run(scn, each, **kw)
runner.run = run
sys.argv[1:] = ["run", sys.argv[2], "--duration", "600", "--out", sys.argv[3]]
sys.exit(entry.main())
"""


def _tool(*args: str) -> subprocess.CompletedProcess:
    exe = os.path.join(os.path.dirname(sys.executable), "solo-sim")
    return subprocess.run([exe, *args], capture_output=True, text=True, timeout=600)


def _last_handed(progress: Path) -> float | None:
    lines = progress.read_text().split() if progress.exists() else []
    return float(lines[-1]) if lines else None


def _last_logged_s(log: Path) -> float | None:
    from solo_sim.logging.check import check

    rep = check(log)
    return None if rep.last_ns is None else rep.last_ns / 1e9


def trial(sig: signal.Signals, delay_s: float) -> dict:
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        out, progress = d / "out", d / "progress"
        env = {**os.environ, "MUJOCO_GL": "disable"}
        p = subprocess.Popen([sys.executable, "-c", CHILD, str(progress), str(SCENARIO), str(out)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=env)  # fmt: skip
        time.sleep(delay_s)
        p.send_signal(sig)
        _, err = p.communicate(timeout=600)
        handed = _last_handed(progress)
        left = sorted(x.name for x in out.iterdir()) if out.exists() else []
        row = {"signal": sig.name, "delay_s": delay_s, "rc": p.returncode, "handed_s": handed,
               "left": left, "ok": False, "loss_s": None, "why": ""}  # fmt: skip
        if sig == signal.SIGKILL:
            if p.returncode != -signal.SIGKILL:
                row["why"] = f"exit status {p.returncode}"
            elif handed is None:  # killed before the first block reached the log
                row["ok"] = all(name.endswith(".mcap.tmp") for name in left)
                row["why"] = "" if row["ok"] else f"left {left}"
            else:
                r = _tool("recover", str(out / f"{STEM}.mcap.tmp"), "--out", str(d / "r.mcap"))
                last = _last_logged_s(d / "r.mcap") if r.returncode == 0 else None
                row["ok"] = r.returncode == 0 and last is not None
                row["loss_s"] = None if last is None else handed - last
                row["why"] = "" if row["ok"] else (r.stdout + r.stderr).strip()[-300:]
        else:
            tracebacks = "Traceback" in err or "Exception ignored" in err
            if p.returncode != 130 or tracebacks or any(n.endswith(".tmp") for n in left):
                row["why"] = f"exit {p.returncode}, left {left}: {err.strip()[-300:]}"
            elif handed is None:
                row["ok"] = f"{STEM}.partial.mcap" not in left or _tool(
                    "check", str(out / f"{STEM}.partial.mcap")).returncode == 0  # fmt: skip
            else:
                partial = out / f"{STEM}.partial.mcap"
                last = _last_logged_s(partial) if partial.exists() else None
                row["ok"] = last is not None and _tool("check", str(partial)).returncode == 0
                row["loss_s"] = None if last is None else handed - last
                row["why"] = "" if row["ok"] else f"left {left}"
        return row


def summary(rows: list[dict], sig: str) -> list[str]:
    mine = [r for r in rows if r["signal"] == sig]
    losses = np.array([r["loss_s"] for r in mine if r["loss_s"] is not None])
    early = sum(r["handed_s"] is None for r in mine)
    out = [f"- {sig}: {sum(r['ok'] for r in mine)} of {len(mine)} trials as promised; "
           f"{early} before the first block reached the log"]  # fmt: skip
    if losses.size:
        kept = "recovered" if sig == "SIGKILL" else "partial"
        out.append(f"  - simulated time lost (handed to the writer, not in the {kept} log; "
                   f"one block is 0.25 s), s: "
                   f"min {losses.min():.3f}, median {np.median(losses):.3f}, "
                   f"max {losses.max():.3f} over {losses.size} trials")  # fmt: skip
    out += [f"  - FAILED at {r['delay_s']:.2f} s: {r['why']}" for r in mine if not r["ok"]]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--kills", type=int, default=20)
    ap.add_argument("--interrupts", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument(
        "--window",
        type=float,
        nargs=2,
        default=(0.5, 12.0),
        metavar=("LO", "HI"),
        help="wall-time window for the signal after start, s (default 0.5 12)",
    )
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    sigs = [signal.SIGKILL] * args.kills + [signal.SIGINT] * args.interrupts
    delays = rng.uniform(*args.window, len(sigs))
    order = rng.permutation(len(sigs))
    plan = [(sigs[k], float(delays[k])) for k in order]
    start = time.monotonic()
    with ThreadPoolExecutor(args.jobs) as pool:
        rows = []
        for n, row in enumerate(pool.map(lambda a: trial(*a), plan), 1):
            rows.append(row)
            print(f"[{n}/{len(plan)}] {row['signal']} at {row['delay_s']:.2f} s: "
                  f"{'ok' if row['ok'] else 'FAILED'}", file=sys.stderr, flush=True)  # fmt: skip
    print(f"Fault campaign: seed {args.seed}, {len(plan)} trials, signal at a uniform random "
          f"moment in [{args.window[0]:g}, {args.window[1]:g}] s of wall time after start, "
          f"{args.jobs} at a time, {time.monotonic() - start:.0f} s in all.\n")  # fmt: skip
    for sig in ("SIGKILL", "SIGINT"):
        print("\n".join(summary(rows, sig)))
    return 0 if all(r["ok"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
