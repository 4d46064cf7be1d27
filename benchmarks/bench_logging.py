"""Where a logged run's time goes, and what a log costs against the same run unlogged.

    python benchmarks/bench_logging.py [--quick]

On the paper plant's 5 s nominal run (1 kHz, 20 blocks of 0.25 s): the logged run against the
unlogged one (wall and CPU time, interleaved pairs, median), then each stage of logging timed
alone on that run's own blocks (best of N), then zstd levels on the same records. Writes
benchmarks/results_logging.md (not with ``--quick``, the CI smoke check).
"""

import argparse
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import mujoco
import zstandard
from zlib_ng.zlib_ng import crc32

from solo_sim.logging import writer
from solo_sim.logging.mcap_log import McapLog, scene_stream, trace_streams
from solo_sim.runner import run_scenario
from solo_sim.scenario import load_scenario
from solo_sim.sim import run, warm_up
from solo_sim.trace import Trace

ROOT = Path(__file__).resolve().parent.parent
NOMINAL = ROOT / "scenarios" / "nominal.toml"
BLOCK = 250  # ticks: sim.BLOCK_S at 1 kHz


def best_ms(fn, repeat: int) -> float:
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return min(out) * 1e3


def paired(repeat: int, scn, tmp: Path) -> dict[str, float]:
    """Medians over interleaved pairs (unlogged, logged) of wall and CPU time and their ratios:
    this machine's speed drifts over seconds, so neighbours are compared. Both are
    ``run_scenario``, the command line's job (the run and its metrics), without and with an
    output folder: what differs is the log (and ``metrics.json``)."""
    rows = []
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        run_scenario(scn, None)
        uw, uc = time.perf_counter() - w, time.process_time() - c
        w, c = time.perf_counter(), time.process_time()
        run_scenario(scn, tmp)
        lw, lc = time.perf_counter() - w, time.process_time() - c
        rows.append((uw, lw, lw / uw, lc / uc, lc - uc))
    med = [statistics.median(col) for col in zip(*rows, strict=True)]
    return {"unlogged_ms": med[0] * 1e3, "logged_ms": med[1] * 1e3, "wall": med[2], "cpu": med[3],
            "cpu_over_ms": med[4] * 1e3}  # fmt: skip


class _Capture:
    """A stand-in for the writer's compressor that keeps each chunk's records."""

    def __init__(self, **kwargs) -> None:
        self.records: list[bytes] = []
        self._z = zstandard.ZstdCompressor(**kwargs)

    def compress(self, raw) -> bytes:
        self.records.append(bytes(raw))
        return self._z.compress(raw)


def stages(scn, repeat: int) -> tuple[list[tuple[str, float]], list[bytes], int]:
    result = run(scn)
    model, trace = result.vehicle.model, result.trace
    blocks = [Trace(trace.data[j : j + BLOCK], trace.control_rate_hz, first_tick=j)
              for j in range(0, len(trace), BLOCK)]  # fmt: skip
    streams = [[*trace_streams(b), scene_stream(model, b)] for b in blocks]
    with tempfile.TemporaryDirectory() as d:
        capture = _Capture(level=writer.ZSTD_LEVEL)
        log = McapLog(Path(d) / "x.mcap")
        log._writer._zstd = capture  # the records the writer compresses, exactly
        for s in streams:
            log.log(s)
        log.discard()

        def write_all() -> None:
            w = McapLog(Path(d) / "y.mcap")
            for s in streams:
                w.log(s)
            w.finish()

        records = capture.records
        z = zstandard.ZstdCompressor(level=writer.ZSTD_LEVEL)
        zstd_ms = best_ms(lambda: [z.compress(r) for r in records], repeat)
        crc_ms = best_ms(lambda: [crc32(r) for r in records], repeat)
        out = [
            ("encode /tf, /solo/state, /solo/control", best_ms(
                lambda: [trace_streams(b) for b in blocks], repeat)),
            ("encode /scene (50 Hz)", best_ms(lambda: [scene_stream(model, b) for b in blocks],
                                              repeat)),
            ("merge, pack records, compress, CRC, write, indexes (all of McapLog.log)",
             best_ms(write_all, repeat)),
            (f"  of which zstd level {writer.ZSTD_LEVEL}", zstd_ms),
            ("  of which CRC-32 of the records", crc_ms),
        ]  # fmt: skip
    return out, records, len(trace)


def levels(records: list[bytes], repeat: int) -> list[tuple[str, float, float]]:
    total = sum(map(len, records))
    rows = []
    for level in (-7, -5, -3, -1, 1, 3):
        z = zstandard.ZstdCompressor(level=level)
        size = sum(len(z.compress(r)) for r in records)
        rows.append((f"zstd {level}", best_ms(lambda z=z: [z.compress(r) for r in records],
                                              repeat), total / size))  # fmt: skip
    try:
        import lz4.frame
    except ImportError:  # not a dependency: measured where installed
        return rows
    size = sum(len(lz4.frame.compress(r)) for r in records)
    rows.append(("lz4", best_ms(lambda: [lz4.frame.compress(r) for r in records], repeat),
                 total / size))  # fmt: skip
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="smoke check: small sizes, no file")
    quick = ap.parse_args().quick
    repeat = 2 if quick else 15
    scn = load_scenario(NOMINAL)
    warm_up(["atsmc"])
    with tempfile.TemporaryDirectory() as d:
        run_scenario(scn, Path(d))  # first-log imports and caches are not the steady cost
        pair = paired(repeat, scn, Path(d))
        size = sum(f.stat().st_size for f in Path(d).glob("*.mcap"))
    parts, records, ticks = stages(scn, repeat)
    raw = sum(map(len, records))
    overhead = pair["logged_ms"] - pair["unlogged_ms"]
    lines = [
        "# Logging cost",
        "",
        f"`python benchmarks/bench_logging.py{' --quick' if quick else ''}` on "
        f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"MuJoCo {mujoco.__version__}; the paper plant's 5 s nominal run ({ticks} ticks, "
        f"{len(records)} blocks); medians of {repeat} interleaved pairs, stages best of {repeat}.",
        "",
        "| measurement | result | target | |",
        "|---|---|---|---|",
        f"| unlogged run (`run_scenario` without a folder: the run and its metrics) | "
        f"{pair['unlogged_ms']:.1f} ms | | |",
        f"| logged run (`run_scenario`: MCAP and metrics.json) | {pair['logged_ms']:.1f} ms | | |",
        f"| logged / unlogged, wall | {pair['wall']:.2f}x | <= 2x | "
        f"{'met' if pair['wall'] <= 2 else 'missed'} |",
        f"| logged / unlogged, CPU time | {pair['cpu']:.2f}x | <= 2x | "
        f"{'met' if pair['cpu'] <= 2 else 'missed'} |",
        f"| records per tick (before compression) | {raw / ticks:.0f} bytes | | |",
        f"| log size | {size / 1e6:.2f} MB = {size / 1e6 * 60 / 5:.1f} MB per simulated minute"
        f" ({raw / size:.2f}x compression) | | |",
        "",
        f"## Where the time goes (the logged run is {overhead:.1f} ms of wall time and "
        f"{pair['cpu_over_ms']:.1f} ms of CPU time over the unlogged one)",
        "",
        "| stage, whole run | ms |",
        "|---|---|",
        *(f"| {name} | {ms:.1f} |" for name, ms in parts),
        "",
        "Stages are timed alone, on one thread and warm caches. In the run, a block is encoded "
        "and written on the log's own thread while the next block is simulated (the compiled "
        "encoders, zstd and the writes release the GIL), so on this 2-core machine most of the "
        "logging's wall time is hidden and the wall ratio is well below the CPU ratio. The CPU "
        "ratio counts both threads; it is what logging costs where every core is busy (a sweep "
        "with a worker per core). Sharing the caches and memory with the simulation makes each "
        "stage slower in the run than alone, so the sum of the stages is below the CPU "
        "overhead.",
        "",
        "## Compression level (the same records, whole run)",
        "",
        "| codec | ms | ratio |",
        "|---|---|---|",
        *(f"| {name} | {ms:.1f} | {ratio:.2f} |" for name, ms, ratio in levels(records, repeat)),
        "",
        f"The writer uses zstd level {writer.ZSTD_LEVEL} (`logging/writer.py`).",
        "",
    ]
    text = "\n".join(lines)
    print(text)
    if not quick:
        (ROOT / "benchmarks" / "results_logging.md").write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
