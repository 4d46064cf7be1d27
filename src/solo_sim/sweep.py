"""``solo-sim sweep``: many runs of one base scenario, on a local process pool or a Dask cluster.

A sweep file (TOML) names a base scenario and what to vary, by dotted keys into the scenario's
own TOML (``vehicle.payload_mass_kg``, ``sim.control_rate_hz``, ``controller.gains.alpha_min``,
``seed``...). ``[grid]`` lists are combined in every way, ``[zip]`` lists (equal lengths) vary
together, ``[random]`` draws ``samples`` values per key from the sweep's own seeded generator
(``{uniform = [lo, hi]}`` or ``{integers = [lo, hi]}``, both ends included for integers), and
``controllers`` repeats everything per controller. ``vehicle = "PATH"`` (a vehicle.toml or a
folder ``solo-sim calibrate`` wrote, relative to the sweep file) flies every run on that vehicle:
its ``[plant]`` replaces the base scenario's and its ``[vehicle]`` keys the base's, and the
dotted keys under ``vehicle.`` and ``plant.`` vary the vehicle's own numbers; each row and log
names it. Every run is validated before any starts.

Results: ``results.jsonl`` gets one line per finished run, flushed and fsynced as it finishes
(the durable record, and what ``--resume`` reads); ``results.parquet`` is rewritten from it every
few seconds and at the end, rows sorted by run index, so pandas or polars open it at any time.
Each run is keyed by a hash of its resolved parameters; ``--resume`` skips keys already recorded.
A run that raises is ``failed``, one past ``timeout_s`` is ``timeout``, one whose worker process
died is ``crashed``; the sweep goes on. The table is the same whatever the executor and worker
count, apart from the ``wall_s`` column.
"""

import copy
import fcntl
import hashlib
import itertools
import json
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from . import interrupts
from .cores import checked_threads
from .errors import (
    InputError,
    ScenarioError,
    SoloSimError,
    checked_path,
    load_toml,
    read_input_text,
    shown,
)
from .files import staged
from .logging.mcap_log import LogBusyError, LogWriteError
from .scenario import scenario_from_data
from .vehicle_file import VehicleFile, load_vehicle, vehicle_path, with_vehicle

JOURNAL, TABLE = "results.jsonl", "results.parquet"
PARQUET_EVERY_S = 5.0
DEFAULT_TIMEOUT_S = 600.0
KILL_GRACE_S = 2.0


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: everything a worker needs, nothing it must look up."""

    index: int
    key: str
    params: dict[str, Any]  # dotted key -> value, as varied
    data: dict[str, Any]  # the base scenario's TOML data with the parameters applied
    source: str
    timeout_s: float
    logs_dir: str | None
    vehicle: VehicleFile | None = None  # the sweep's vehicle, this run's parameters applied


@dataclass(frozen=True)
class Sweep:
    path: Path
    name: str
    runs: list[RunSpec]
    param_names: list[str]


def _set(data: dict[str, Any], dotted: str, value: Any, where: str) -> None:
    keys = dotted.split(".")
    node = data
    for k in keys[:-1]:
        nxt = node.setdefault(k, {})
        if not isinstance(nxt, dict):
            raise ScenarioError(f"{where}: {dotted}: {k} is not a table in the base scenario")
        node = nxt
    node[keys[-1]] = value


def _key(base_text: str, params: dict[str, Any], vehicle: VehicleFile | None) -> str:
    what: dict[str, Any] = {"base": base_text, "params": params}
    # Another vehicle is another run; a sweep without one keeps the keys it always had.
    if vehicle is not None:
        what["vehicle"] = {"name": vehicle.name, "vehicle": vehicle.vehicle, "plant": vehicle.plant}
    blob = json.dumps(what, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _sweep_vehicle(data: dict[str, Any], path: Path) -> VehicleFile | None:
    """The sweep file's ``vehicle`` (relative to the sweep file), read; None without one."""
    ref = data.get("vehicle")
    if ref is None:
        return None
    if not isinstance(ref, str) or not ref:
        raise ScenarioError(f"{path}: vehicle: expected the path of a vehicle file or folder")
    try:
        return load_vehicle(vehicle_path(path.parent / ref), f"{path}: vehicle")
    except InputError as exc:  # a sweep file's problems are all ScenarioErrors
        raise ScenarioError(str(exc)) from None


def _run_vehicle(vf: VehicleFile, params: dict[str, Any], where: str) -> VehicleFile:
    """``vf`` with the run's ``vehicle.`` and ``plant.`` parameters applied to its tables."""
    tables = {"vehicle": copy.deepcopy(vf.vehicle), "plant": copy.deepcopy(vf.plant)}
    for k, v in params.items():
        if k.split(".")[0] in tables:
            _set(tables, k, v, where)
    return replace(vf, vehicle=tables["vehicle"], plant=tables["plant"])


def _flown(spec: RunSpec, source: str, text: str):
    """The run's scenario: its data, on its vehicle if the sweep has one (a bad vehicle value
    named by the run and the vehicle file's key)."""
    scn = scenario_from_data(copy.deepcopy(spec.data), source, text)
    if spec.vehicle is None:
        return scn
    try:
        return with_vehicle(scn, spec.vehicle)
    except InputError as exc:
        raise ScenarioError(f"{source}: {exc}") from None


def _draw(spec: Any, n: int, rng: np.random.Generator, where: str) -> list[Any]:
    if not isinstance(spec, dict) or len(spec) != 1:
        raise ScenarioError(f"{where}: expected {{uniform = [lo, hi]}} or {{integers = [lo, hi]}}")
    ((kind, bounds),) = spec.items()
    if (not isinstance(bounds, list) or len(bounds) != 2
            or not all(isinstance(b, int | float) and not isinstance(b, bool) for b in bounds)
            or not all(math.isfinite(b) for b in bounds) or bounds[0] > bounds[1]):  # fmt: skip
        raise ScenarioError(f"{where}: expected [lo, hi] with finite lo <= hi, got {bounds!r}")
    if kind == "uniform":
        return [float(v) for v in rng.uniform(bounds[0], bounds[1], n)]
    if kind == "integers":
        if not all(isinstance(b, int) for b in bounds):
            raise ScenarioError(f"{where}: integers bounds must be integers, got {bounds!r}")
        return [int(v) for v in rng.integers(bounds[0], bounds[1], n, endpoint=True)]
    raise ScenarioError(f"{where}: unknown distribution {kind!r} (uniform, integers)")


def _table(data: dict[str, Any], key: str, where: str) -> dict[str, Any]:
    t = data.get(key, {})
    if not isinstance(t, dict):
        raise ScenarioError(f"{where}: {key}: expected a table")
    return t


def load_sweep(path: str | Path, logs_dir: Path | None = None) -> Sweep:
    """Read, expand and validate a sweep file: every run's scenario is checked here."""
    path = Path(path)
    text = read_input_text(path, "sweep", ScenarioError, encoding="utf-8")
    data = load_toml(text, str(path), ScenarioError)
    known = {"base", "name", "seed", "controllers", "timeout_s", "grid", "zip", "random", "vehicle"}
    for k in data:
        if k not in known:
            raise ScenarioError(f"{path}: {k}: unknown key")
    base_ref = data.get("base")
    if not isinstance(base_ref, str):
        raise ScenarioError(f"{path}: base: expected the path of the base scenario file")
    base_path = (path.parent / base_ref).resolve()
    try:
        base_text = base_path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{path}: base: no such scenario file {base_path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: base: cannot read {base_path}: {exc}") from None
    base_data = load_toml(base_text, str(base_path), ScenarioError)
    vehicle = _sweep_vehicle(data, path)
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"{path}: seed: expected an integer >= 0, got {seed!r}")
    timeout = data.get("timeout_s", DEFAULT_TIMEOUT_S)
    if (
        isinstance(timeout, bool)
        or not isinstance(timeout, int | float)
        or not (math.isfinite(timeout) and timeout > 0)
    ):
        raise ScenarioError(f"{path}: timeout_s: expected a number of seconds > 0, got {timeout!r}")
    controllers = data.get("controllers", [None])
    if not isinstance(controllers, list) or not controllers:
        raise ScenarioError(f"{path}: controllers: expected a non-empty list of names")

    grid = _table(data, "grid", str(path))
    for k, v in grid.items():
        if not isinstance(v, list) or not v:
            raise ScenarioError(f"{path}: grid.{k}: expected a non-empty list of values")
    zipped = _table(data, "zip", str(path))
    lengths = {len(v) if isinstance(v, list) else -1 for v in zipped.values()}
    if zipped and (len(lengths) != 1 or min(lengths) < 1):
        raise ScenarioError(f"{path}: zip: expected non-empty lists of one common length")
    rnd = dict(_table(data, "random", str(path)))
    samples = rnd.pop("samples", 1 if rnd else 0)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 0:
        raise ScenarioError(f"{path}: random.samples: expected an integer >= 0, got {samples!r}")
    rng = np.random.default_rng(seed)
    draws = {k: _draw(v, samples, rng, f"{path}: random.{k}") for k, v in rnd.items()}

    combos: Iterator[tuple] = itertools.product(*grid.values())
    zip_rows = list(zip(*zipped.values(), strict=True)) or [()]
    rnd_rows = list(zip(*draws.values(), strict=True)) or [()]
    names = [*grid, *zipped, *draws]
    runs = []
    for g, z, r, ctl in itertools.product(list(combos), zip_rows, rnd_rows, controllers):
        params = dict(zip(names, (*g, *z, *r), strict=True))
        if ctl is not None:
            params["controller.name"] = ctl
        run_data = copy.deepcopy(base_data)
        where = f"{path} (run {len(runs)})"
        run_vehicle = None if vehicle is None else _run_vehicle(vehicle, params, where)
        for k, v in params.items():
            if run_vehicle is None or k.split(".")[0] not in ("vehicle", "plant"):
                _set(run_data, k, v, where)
        spec = RunSpec(len(runs), _key(base_text, params, run_vehicle), params, run_data, where,
                       float(timeout), str(logs_dir) if logs_dir else None,
                       run_vehicle)  # fmt: skip
        _flown(spec, where, base_text)  # validates, names file and key
        runs.append(spec)
    if len({r.key for r in runs}) != len(runs):
        raise ScenarioError(f"{path}: two runs have the same parameters; every run must differ")
    all_names = names + (["controller.name"] if controllers != [None] else [])
    return Sweep(path, str(data.get("name", path.stem)), runs, all_names)


class _Timeout(Exception):
    pass


def execute(spec: RunSpec) -> dict[str, Any]:
    """Run one sweep run and return its result row. Never raises for a run's own failure."""
    from .runner import run_scenario

    start = time.perf_counter()
    row = _identity(spec)

    def deadline(_block) -> None:
        if time.perf_counter() - start > spec.timeout_s:
            raise _Timeout

    try:
        scn = replace(_flown(spec, spec.source, ""), name=f"run{spec.index:06d}-{spec.key}")
        out = run_scenario(scn, Path(spec.logs_dir) if spec.logs_dir else None,
                           write_metrics=False, on_block=deadline)  # fmt: skip
        row.update(status=out.result.status, reason=out.result.reason or "")
        row.update(flatten_metrics(out.metrics))
    except _Timeout:
        row.update(status="timeout", reason=f"exceeded timeout_s = {spec.timeout_s:g} s")
    except Exception as exc:  # a run's failure is data: the sweep goes on
        row.update(status="failed", reason=f"{type(exc).__name__}: {exc}")
    row["wall_s"] = time.perf_counter() - start
    return row


def flatten_metrics(m: dict[str, Any]) -> dict[str, Any]:
    out = {f"{axis}.{k}": v for axis, am in m["axes"].items() for k, v in am.items()}
    out.update({k: v for k, v in m.items() if k != "axes"})
    return out


def _identity(spec: RunSpec) -> dict[str, Any]:
    """The columns that say which run a row is: its index, key, vehicle (if the sweep names
    one) and parameters."""
    row: dict[str, Any] = {"run": spec.index, "key": spec.key}
    if spec.vehicle is not None:
        row["vehicle"] = spec.vehicle.name
    return row | {f"param.{k}": v for k, v in spec.params.items()}


def crashed_row(spec: RunSpec, why: str, wall_s: float = float("nan")) -> dict[str, Any]:
    """The row of a run that gave none: ``wall_s`` as its supervisor timed it (NaN: unknown)."""
    return _identity(spec) | {"status": "crashed", "reason": why, "wall_s": wall_s}


# --- executors ----------------------------------------------------------------------------


def _die_with(parent: int) -> None:
    """End this worker the moment its supervisor dies, however it dies (``kill -9`` included).

    An orphaned worker would otherwise wait in ``recv()`` for ever, holding the terminal and the
    sweep's journal lock, and race a resumed sweep for the same log files.
    """
    if sys.platform.startswith("linux"):
        import ctypes

        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGKILL)
    else:  # no parent-death signal: watch for being re-parented

        def watch() -> None:
            while os.getppid() == parent:
                time.sleep(0.2)
            os._exit(1)

        threading.Thread(target=watch, daemon=True).start()
    if os.getppid() != parent:  # it died before the signal was armed
        os._exit(1)


def _worker(conn, parent: int) -> None:
    _die_with(parent)
    # Ctrl-C reaches the whole process group: the supervisor decides, and ends its workers.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    os.environ.setdefault("MUJOCO_GL", "disable")
    while True:
        try:
            spec = conn.recv()
        except EOFError:
            return
        if spec is None:
            return
        conn.send(execute(spec))


def run_local(specs: list[RunSpec], workers: int, on_row: Callable[[dict], None]) -> None:
    """A process pool that survives its workers: one pipe per worker, so the supervisor knows
    which run each worker holds; a worker that dies costs only that run (``crashed``), and one
    stuck past its run's timeout (plus a grace period) is killed (``timeout``)."""
    import multiprocessing as mp
    from multiprocessing.connection import wait

    fork = sys.platform.startswith("linux")
    ctx = mp.get_context("fork" if fork else "spawn")
    if fork:
        from .sim import warm_up

        warm_up([s.data.get("controller", {}).get("name", "atsmc") for s in specs])
    pending = list(reversed(specs))
    busy: dict[Any, tuple[Any, RunSpec, float]] = {}  # conn -> (process, spec, started)
    idle: list[tuple[Any, Any]] = []

    def spawn():
        parent, child = ctx.Pipe()
        p = ctx.Process(target=_worker, args=(child, os.getpid()), daemon=True)
        p.start()
        child.close()
        return p, parent

    for _ in range(min(workers, len(specs))):
        idle.append(spawn())
    finished = False
    try:
        while pending or busy:
            while pending and idle:
                p, conn = idle.pop()
                spec = pending.pop()
                try:
                    conn.send(spec)
                except OSError:  # the worker died while idle: the run goes to a new one
                    p.join()
                    pending.append(spec)
                    idle.append(spawn())
                    continue
                busy[conn] = (p, spec, time.monotonic())
            ready = wait([*busy, *(p.sentinel for p, _, _ in busy.values())], timeout=1.0)
            for conn, (p, spec, started) in list(busy.items()):
                if conn in ready:
                    try:
                        row = conn.recv()
                    except (EOFError, OSError):
                        row = None
                    if row is not None:
                        del busy[conn]
                        idle.append((p, conn))
                        on_row(row)
                        continue
                # The run checks its own deadline between blocks; this catches a run stuck inside
                # one call (a hang in C, a sleep), a little after the deadline.
                overdue = time.monotonic() - started > spec.timeout_s + KILL_GRACE_S
                if not p.is_alive() or overdue:
                    if overdue:
                        p.kill()
                    p.join()
                    del busy[conn]
                    why = (
                        ("timeout", "killed: no result within timeout_s")
                        if overdue
                        else ("crashed", f"the worker process died (exit code {p.exitcode})")
                    )
                    row = crashed_row(spec, why[1], time.monotonic() - started)
                    row["status"] = why[0]
                    on_row(row)
                    if pending:
                        idle.append(spawn())
        finished = True
    finally:
        # Done: each worker is told to stop. Stopped (Ctrl-C, a journal that cannot be written):
        # the runs in flight are abandoned at once; --resume runs them again.
        for p, conn in idle + [(p, c) for c, (p, _, _) in busy.items()]:
            if finished:
                try:
                    conn.send(None)
                except OSError:
                    pass
                p.join(timeout=5)
            if p.is_alive():
                p.kill()
                p.join()


def connect_dask(address: str, where: str = "--scheduler"):
    """A client of the Dask scheduler at ``address``; unreachable is an input error."""
    from distributed import Client

    if not isinstance(address, str):
        raise InputError(f"{where}: expected an address (tcp://HOST:PORT), got {shown(address)}")
    try:
        return Client(address, timeout="20s")
    except (OSError, ValueError) as exc:
        raise InputError(f"{where}: cannot reach the Dask scheduler at {address}: {exc}") from None


def run_dask(specs: list[RunSpec], client, on_row: Callable[[dict], None]) -> None:
    """The same runs as Dask tasks, one run per task, on ``client``'s cluster."""
    from distributed import as_completed

    with client:
        futures = {client.submit(execute, s, key=f"solo-sim-{s.key}", pure=False, retries=0): s
                   for s in specs}  # fmt: skip
        for fut in as_completed(futures):
            spec = futures[fut]
            try:
                on_row(fut.result())
            except Exception as exc:  # a lost worker costs one run
                on_row(crashed_row(spec, f"{type(exc).__name__}: {exc}"))


# --- results ------------------------------------------------------------------------------


def read_journal(path: Path) -> list[dict[str, Any]]:
    """Rows recorded so far; a last line cut short by a kill is ignored."""
    rows = []
    if not path.exists():
        return rows
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return rows


class SweepInterrupted(SoloSimError):
    """A stop request during a sweep: the journal holds every run finished; --resume goes on."""

    def __init__(self, journal: Path, done: int, total: int) -> None:
        super().__init__(f"interrupted ({interrupts.signal_name()}): {done} of {total} runs are "
                         f"recorded in {journal}; --resume finishes the sweep")  # fmt: skip
        self.exit_code = interrupts.exit_status()


def _lock_journal(journal, out_dir: Path, where: str) -> None:
    """One sweep at a time per folder: two would run the same runs into the same log files."""
    try:
        fcntl.flock(journal.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise LogBusyError(
            f"{where}: another solo-sim sweep is running in {out_dir} (its {JOURNAL} "
            "is locked); wait for it to finish or choose another folder"
        ) from None


def _record(journal, path: Path, line: str) -> None:
    """Append one line and make it durable before the run counts as done."""
    data = (line + "\n").encode()
    try:
        while data:
            data = data[journal.write(data) :]
        os.fsync(journal.fileno())
    except OSError as exc:
        raise LogWriteError(
            f"{path}: cannot record a finished run: {exc.strerror or exc}"
        ) from None


def write_table(rows: list[dict[str, Any]], path: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = sorted(rows, key=lambda r: r["run"])
    names: list[str] = []
    for r in rows:
        names.extend(k for k in r if k not in names)
    cols = {}
    for n in names:
        vals = [r.get(n) for r in rows]
        if all(isinstance(v, list) or v is None for v in vals) and any(vals):
            cols[n] = pa.array([json.dumps(v) if v is not None else None for v in vals])
        else:
            cols[n] = pa.array(vals)
    with staged(path) as tmp:
        pq.write_table(pa.table(cols), tmp)


class Progress:
    """Runs done, failures and time left on one stderr line; silent when not a terminal."""

    def __init__(self, total: int, stream=sys.stderr) -> None:
        self.total, self.done, self.failed = total, 0, 0
        self.stream, self.start = stream, time.monotonic()
        self.live = stream.isatty()

    def update(self, row: dict[str, Any]) -> None:
        self.done += 1
        self.failed += row["status"] not in ("ok",)
        if not self.live:
            return
        elapsed = time.monotonic() - self.start
        left = elapsed / self.done * (self.total - self.done)
        bar = "#" * int(30 * self.done / max(1, self.total))
        self.stream.write(f"\r[{bar:<30}] {self.done}/{self.total} runs, {self.failed} not ok, "
                          f"{left:.0f} s left ")  # fmt: skip
        self.stream.flush()
        if self.done == self.total:
            self.stream.write("\n")


# How run_sweep's messages name its arguments: as Python spells them, or the command line's flags.
SWEEP_NAMES = {"out_dir": "out_dir", "workers": "workers", "scheduler": "scheduler",
               "resume": "resume=True", "logs": "logs"}  # fmt: skip
SWEEP_FLAGS = {"out_dir": "--out", "workers": "--workers", "scheduler": "--scheduler",
               "resume": "--resume", "logs": "--logs"}  # fmt: skip


def run_sweep(
    path: Path,
    out_dir: Path,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    logs: bool = False,
    names: Mapping[str, str] = SWEEP_NAMES,
) -> tuple[Path, dict[str, int]]:
    """Run the sweep file ``path`` into ``out_dir``.

    Parameters
    ----------
    path : pathlib.Path
        The sweep file (``docs/scenarios.md``: a base scenario and the values to sweep).
    out_dir : str or pathlib.Path
        Where the journal, the results table and (with ``logs``) the MCAP logs go.
    workers : int, optional
        Local worker processes, 1 to 1024; default: every core the process may use.
    scheduler : str, optional
        Run on the Dask cluster at this address (``tcp://HOST:PORT``) instead.
    resume : bool
        Finish an interrupted sweep in ``out_dir`` (runs already in its journal are kept).
    logs : bool
        Also write one MCAP log per run.
    names : mapping
        How messages name the arguments (the command line passes ``SWEEP_FLAGS``).

    Returns
    -------
    (pathlib.Path, dict)
        The results table's path and the number of runs per status.

    Raises
    ------
    InputError
        A bad argument or sweep file, in one line naming it as ``names`` does.
    SweepInterrupted
        Ctrl-C or SIGTERM: the journal holds every run finished; ``resume`` goes on.
    """
    from .runner import prepare_out_dir

    out_dir = checked_path(out_dir, names["out_dir"])
    workers = checked_threads(workers, names["workers"])
    if workers > 1024:
        raise InputError(f"{names['workers']}: must be between 1 and 1024, got {workers}")
    sweep = load_sweep(path, (out_dir / "logs").resolve() if logs else None)
    journal_path = out_dir / JOURNAL
    if journal_path.exists() and not resume:
        raise InputError(f"{names['out_dir']}: {out_dir} already holds a sweep ({JOURNAL}); pass "
                         f"{names['resume']} to finish it, or choose another folder")  # fmt: skip
    client = connect_dask(scheduler, names["scheduler"]) if scheduler else None  # before output
    out_dir = prepare_out_dir(out_dir, names["out_dir"])
    if logs:
        prepare_out_dir(out_dir / "logs", names["logs"])
    # Unbuffered: a line is on disk (or its write failed) when _record returns, and closing the
    # file has nothing left to flush into a full disk.
    with open(journal_path, "ab+", buffering=0) as journal:
        _lock_journal(journal, out_dir, names["out_dir"])
        rows = read_journal(journal_path)
        done_keys = {r["key"] for r in rows}
        todo = [s for s in sweep.runs if s.key not in done_keys]
        progress = Progress(len(todo))
        last_table = time.monotonic()
        # A line a kill cut short is left as it is (read_journal skips it); new rows start on a
        # line of their own.
        size = journal.seek(0, os.SEEK_END)
        if size and os.pread(journal.fileno(), 1, size - 1) != b"\n":
            _record(journal, journal_path, "")

        def on_row(row: dict[str, Any]) -> None:
            nonlocal last_table
            _record(journal, journal_path, json.dumps(row, allow_nan=True))
            rows.append(row)
            progress.update(row)
            if time.monotonic() - last_table > PARQUET_EVERY_S:
                write_table(rows, out_dir / TABLE)
                last_table = time.monotonic()

        try:
            if todo and client is not None:
                run_dask(todo, client, on_row)
            elif todo:
                run_local(todo, workers, on_row)
        except KeyboardInterrupt:
            raise SweepInterrupted(journal_path, len(rows), len(sweep.runs)) from None
        write_table(rows, out_dir / TABLE)
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    return out_dir / TABLE, counts
