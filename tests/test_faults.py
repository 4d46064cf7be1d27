"""Faults reproduced for real: signals sent to real processes, a second real writer, a real full
filesystem, a port really in use, a GL backend really missing. Each backs a row of
docs/reliability.md."""

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from solo_sim.logging.check import check

from .conftest import REPO

NOMINAL = REPO / "scenarios" / "nominal.toml"
EXE = os.path.join(os.path.dirname(sys.executable), "solo-sim")
STEM = "nominal_atsmc_seed0"


def _lines(text: str) -> list[str]:
    return [ln for ln in text.strip().splitlines() if not ln.startswith("solo-sim: warning: ")]


def _wait_for(cond, timeout_s: float = 120.0, what: str = "") -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


# --- stop requests (Ctrl-C, SIGTERM) ------------------------------------------------------------

# The run sends itself the signal at one precise moment of finishing: a real signal to a real
# process, where only the moment is chosen (as the SIGKILL test in test_reliability.py does).
SIGNAL_AT = """
import os, signal, sys
from solo_sim import cli, files, runner
from solo_sim.logging import mcap_log
sig = getattr(signal, sys.argv[2])
def hook(owner, name):
    real = getattr(owner, name)
    def fire(*a, **k):
        setattr(owner, name, real)  # once: a second signal would mean "stop at once"
        os.kill(os.getpid(), sig)
        return real(*a, **k)
    setattr(owner, name, fire)
owner, name = {
    "metrics": (runner, "compute_metrics"),   # the last block is logged, nothing finished
    "close": (mcap_log.McapLog, "close"),       # finishing: the log's summary is being written
    "commit": (mcap_log.McapLog, "commit"),     # finishing: the log is about to be renamed
}[sys.argv[1]]
hook(owner, name)
sys.exit(cli.main(["run", sys.argv[3], "--duration", "1", "--out", sys.argv[4]]))
"""


@pytest.mark.parametrize(
    ("moment", "sig"), [("metrics", "SIGINT"), ("close", "SIGINT"), ("commit", "SIGTERM")]
)
def test_a_stop_after_the_last_block_leaves_a_whole_log_and_its_metrics(tmp_path, moment, sig):
    r = subprocess.run([sys.executable, "-c", SIGNAL_AT, moment, sig, str(NOMINAL), str(tmp_path)],
                       capture_output=True, text=True, timeout=300)  # fmt: skip
    assert r.returncode == 128 + getattr(signal, sig), r.stderr
    (line,) = _lines(r.stderr)
    assert line.startswith(f"solo-sim: error: interrupted ({sig}) ")
    names = sorted(p.name for p in tmp_path.iterdir())
    meta = json.loads((tmp_path / "metrics.json").read_text(encoding="utf-8"))
    if moment == "metrics":  # stopped before finishing began: a partial log, marked metrics
        assert names == ["metrics.json", f"{STEM}.partial.mcap"]
        assert meta["status"] == "interrupted" and meta["log"] == f"{STEM}.partial.mcap"
        assert meta["metrics"]["axes"]["roll"]["iae_rad_s"] > 0
    else:  # stopped while finishing: the finish completes first, and says so
        assert "its log and metrics are complete" in line
        assert names == ["metrics.json", f"{STEM}.mcap"]
        assert meta["status"] == "ok" and meta["log"] == f"{STEM}.mcap"
    rep = check(tmp_path / meta["log"])
    assert rep.ok and rep.last_ns == 999_000_000  # the whole second, in both cases


def test_sigterm_mid_run_behaves_like_ctrl_c(tmp_path):
    p = subprocess.Popen([EXE, "run", str(NOMINAL), "--duration", "900", "--out", str(tmp_path)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    tmp = tmp_path / f"{STEM}.mcap.tmp"
    _wait_for(lambda: tmp.exists() and tmp.stat().st_size > 200_000, what="a few blocks")
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 128 + signal.SIGTERM
    (line,) = _lines(err)
    assert line.startswith("solo-sim: error: interrupted (SIGTERM) at t = ")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["metrics.json", f"{STEM}.partial.mcap"]
    assert check(tmp_path / f"{STEM}.partial.mcap").ok


# A plain-Python controller that takes TICK_S of wall time per tick and counts its calls in a
# file, one byte each: a block of 250 ticks takes 50 s, so only a stop inside the block is quick.
SLOW_CONTROLLER = """
import os, time


def control(t, state, ref):
    with open(os.environ["CALLS_FILE"], "ab") as f:
        f.write(b".")
    time.sleep(float(os.environ["TICK_S"]))
    return (0.0, 0.0, 0.0)


class Stubborn:
    # Catches the first stop (as a broad except does) and carries on for a minute.
    def __init__(self):
        self.caught = False

    def __call__(self, t, state, ref):
        with open(os.environ["CALLS_FILE"], "ab") as f:
            f.write(b".")
        try:
            time.sleep(float(os.environ["TICK_S"]))
        except KeyboardInterrupt:
            if self.caught:
                raise
            self.caught = True
            time.sleep(60.0)
        return (0.0, 0.0, 0.0)
"""
TICK_S = 0.2
STOPPED = re.compile(
    r"solo-sim: error: interrupted \((SIG\w+)\) at (t = (\d+\.\d{3}) s of simulation "
    r"\((\d+) ticks?\)); partial log: (.+)"
)


def _slow_run(tmp_path: Path, name: str, duration_s: float, tick_s: float):
    controller = tmp_path / "slow.py"
    controller.write_text(SLOW_CONTROLLER, encoding="utf-8")
    calls = tmp_path / f"calls-{duration_s:g}"
    env = {**os.environ, "CALLS_FILE": str(calls), "TICK_S": str(tick_s)}
    out = tmp_path / f"out-{duration_s:g}"
    argv = [EXE, "run", str(NOMINAL), "--controller", f"{controller}:{name}",
            "--duration", str(duration_s), "--out", str(out)]  # fmt: skip
    return calls, subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                   text=True, env=env)  # fmt: skip


def _stop_a_slow_run(tmp_path: Path, name: str, signals: list[tuple[float, str]]):
    """A slow controller's run, signalled once two of its ticks are done: (seconds from the
    first signal to the exit, exit status, stderr, calls made, output folder)."""
    # First a short run of the same controller at full speed: compiling its loop, the log's
    # encoders and the metrics (a cold cache) is no part of what a stop costs.
    calls, warm = _slow_run(tmp_path, name, 0.01, 0.0)
    _, err = warm.communicate(timeout=300)
    assert warm.returncode == 0, err
    calls, p = _slow_run(tmp_path, name, 60.0, TICK_S)
    _wait_for(lambda: calls.exists() and calls.stat().st_size >= 3, what="two ticks done")
    start = time.monotonic()
    for delay_s, sig in signals:
        time.sleep(max(0.0, start + delay_s - time.monotonic()))
        p.send_signal(getattr(signal, sig))
    _, err = p.communicate(timeout=120)
    return time.monotonic() - start, p.returncode, err, calls.stat().st_size, tmp_path / "out-60"


def _assert_kept(err: str, sig: str, calls: int, out: Path) -> int:
    """The one status line, and a partial log and metrics holding exactly the ticks it names
    (more than none): every tick the controller finished; the one a stop cut short not."""
    (line,) = _lines(err)
    m = STOPPED.fullmatch(line)
    assert m, line
    ticks, partial = int(m[4]), Path(m[5])
    assert m[1] == sig and ticks > 0 and m[3] == f"{ticks / 1000:.3f}"  # nominal: 1 kHz
    assert ticks <= calls <= ticks + 1
    assert sorted(x.name for x in out.iterdir()) == ["metrics.json", partial.name]
    assert partial.name.endswith(".partial.mcap")
    rep = check(partial)
    assert rep.ok, rep.problems
    assert rep.messages["/solo/state"] == rep.messages["/solo/control"] == ticks
    assert rep.last_ns == (ticks - 1) * 1_000_000
    meta = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    assert meta["status"] == "interrupted" and meta["log"] == partial.name
    assert meta["reason"] == f"{sig} at {m[2]}"
    assert meta["metrics"]["simulated_s"] == pytest.approx(ticks / 1000)
    return ticks


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_a_stop_ends_a_slow_python_controller_within_a_second(tmp_path, sig):
    """Ctrl-C was honoured only at the next 0.25 s block: 50 s here (245 s with a callback of
    1 s a tick), with nothing printed meanwhile. The callback now takes the stop at once."""
    wall_s, code, err, calls, out = _stop_a_slow_run(tmp_path, "control", [(0.0, sig)])
    assert code == 128 + getattr(signal, sig), err
    _assert_kept(err, sig, calls, out)
    assert wall_s < 3.0  # about 0.2 s; a block would take 50 s


def test_two_quick_ctrl_cs_keep_the_ticks(tmp_path):
    """A second Ctrl-C used to stop at once and keep an empty log (t = 0.00 s). The first now
    stops the run; the second, while the stop closes the log, must not cut that short."""
    wall_s, code, err, calls, out = _stop_a_slow_run(
        tmp_path, "control", [(0.0, "SIGINT"), (0.01, "SIGINT")]
    )
    # 130, or killed by the second SIGINT after the command ended (the shell's 130 too).
    assert code in (130, -signal.SIGINT), err
    _assert_kept(err, "SIGINT", calls, out)
    assert wall_s < 3.0


def test_a_second_ctrl_c_stops_a_callback_that_caught_the_first(tmp_path):
    """A callback that catches the first stop and carries on for a minute: the second Ctrl-C
    raises in it at once too, and the run ends at that tick with every tick before it."""
    wall_s, code, err, calls, out = _stop_a_slow_run(
        tmp_path, "Stubborn", [(0.0, "SIGINT"), (0.5, "SIGINT")]
    )
    assert code == 130, err
    _assert_kept(err, "SIGINT", calls, out)
    assert 0.5 <= wall_s < 3.5  # the first was caught; a minute if the second waited too


# From Python (no handler of solo-sim's: Python's own raises KeyboardInterrupt at once), a Ctrl-C
# while the run waits for the log's thread to write the block before: the second block's write
# is made to take 3 s, and the run signals itself 0.5 s into it.
CTRL_C_WHILE_WRITING = """
import os, signal, sys, threading, time
from solo_sim.logging import mcap_log
from solo_sim.runner import Interrupted, run_scenario
from solo_sim.scenario import load_scenario, with_overrides
# Python's own Ctrl-C handler, which this test is about: a process started with SIGINT ignored
# (a background job of a shell without job control, as a CI runner may start the suite) keeps
# it ignored, and the run would never be stopped (seen: exit 0, SIGINT's disposition SIG_IGN).
signal.signal(signal.SIGINT, signal.default_int_handler)
real = mcap_log.McapLog._write_block
def slow(self, block):
    if block.first_tick == 250:
        threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT)).start()
        time.sleep(3.0)
    real(self, block)
mcap_log.McapLog._write_block = slow
try:
    run_scenario(with_overrides(load_scenario(sys.argv[1]), duration_s=5.0), sys.argv[2])
except Interrupted as exc:
    print(exc, file=sys.stderr)
    sys.exit(exc.exit_code)
"""


def test_a_ctrl_c_while_the_log_is_written_keeps_the_log_whole(tmp_path):
    """The wait for the log's thread took the KeyboardInterrupt for the write's own error and
    deleted the file; closing it then failed with "Bad file descriptor"."""
    r = subprocess.run([sys.executable, "-c", CTRL_C_WHILE_WRITING, str(NOMINAL), str(tmp_path)],
                       capture_output=True, text=True, timeout=300)  # fmt: skip
    assert r.returncode == 130, r.stderr
    partial = tmp_path / f"{STEM}.partial.mcap"
    # The two blocks the log had; the third, whose hand-over the stop cut short, is not counted.
    assert _lines(r.stderr) == [
        f"interrupted (SIGINT) at t = 0.500 s of simulation (500 ticks); partial log: {partial}"
    ]
    assert sorted(x.name for x in tmp_path.iterdir()) == ["metrics.json", partial.name]
    rep = check(partial)
    assert rep.ok and rep.messages["/solo/state"] == 500


def test_ctrl_c_while_numba_compiles_is_never_swallowed(tmp_path):
    """A cold numba cache: the first run compiles its loop for many seconds, partly inside ctypes
    callbacks where Python drops a KeyboardInterrupt. Two runs at once, SIGINT at two moments of
    compiling: both must stop with 130, neither may run on to exit 0."""
    procs = []
    for k, delay_s in enumerate((3.0, 7.0)):
        # Cold: numba's cache and solo-sim's (loop copies and saved machine code) both empty.
        env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / f"cache{k}"),
               "SOLO_SIM_CACHE_DIR": str(tmp_path / f"solo{k}")}  # fmt: skip
        out = tmp_path / f"out{k}"
        p = subprocess.Popen([EXE, "run", str(NOMINAL), "--duration", "2", "--out", str(out)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=env)  # fmt: skip
        procs.append((p, delay_s, out))
    start = time.monotonic()
    for p, delay_s, _ in procs:
        time.sleep(max(0.0, start + delay_s - time.monotonic()))
        assert p.poll() is None, "finished before the signal: the cache was not cold"
        p.send_signal(signal.SIGINT)
    for p, _, out in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 130, err
        assert "Exception ignored" not in err
        (line,) = _lines(err)
        assert "interrupted (SIGINT)" in line
        left = sorted(x.name for x in out.iterdir()) if out.exists() else []
        assert f"{STEM}.mcap" not in left and f"{STEM}.mcap.tmp" not in left


@pytest.mark.parametrize("delay_s", [0.3, 0.6, 1.0, 1.5, 2.0])
def test_ctrl_c_during_start_up_is_one_line(tmp_path, delay_s):
    """Before the command line's handler was installed, Python printed a KeyboardInterrupt
    traceback from whatever module it was importing (1 time in 20 in the fault campaign); a
    Ctrl-C while MuJoCo's C extension initialised gave "ImportError: initialization failed",
    exit 1 (1 time in 30 with the machine loaded)."""
    # Long enough that the signal never comes after the run has ended.
    p = subprocess.Popen([EXE, "run", str(NOMINAL), "--duration", "600", "--out", str(tmp_path)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    time.sleep(delay_s)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=300)
    assert p.returncode == 130 and "Traceback" not in err, err
    assert _lines(err)[0].startswith(("solo-sim: interrupted (SIGINT)",
                                      "solo-sim: error: interrupted (SIGINT)"))  # fmt: skip


# --- two writers -------------------------------------------------------------------------------


def test_a_second_run_into_the_same_log_is_refused_and_the_first_is_whole(tmp_path):
    first = subprocess.Popen(
        [EXE, "run", str(NOMINAL), "--duration", "600", "--out", str(tmp_path)],  # ~20 s wall
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    _wait_for(lambda: (tmp_path / f"{STEM}.mcap.tmp").exists(), what="the first writer")
    second = subprocess.run([EXE, "run", str(NOMINAL), "--duration", "5", "--out", str(tmp_path)],
                            capture_output=True, text=True, timeout=300)  # fmt: skip
    assert second.returncode == 1
    assert _lines(second.stderr) == [
        f"solo-sim: error: {tmp_path / (STEM + '.mcap')}: another solo-sim process is writing "
        "this log now; wait for it to finish or choose another --out"
    ]
    assert first.wait(timeout=300) == 0
    assert sorted(x.name for x in tmp_path.iterdir()) == ["metrics.json", f"{STEM}.mcap"]
    rep = check(tmp_path / f"{STEM}.mcap")
    assert rep.ok and rep.last_ns == 599_999_000_000  # the first run's 600 s, and only them
    meta = json.loads((tmp_path / "metrics.json").read_text(encoding="utf-8"))
    assert meta["log"] == f"{STEM}.mcap" and meta["status"] == "ok"


# --- sweeps ------------------------------------------------------------------------------------

SWEEP = """
base = "{base}"
timeout_s = 300
[grid]
seed = [{seeds}]
"""


def _sweep_file(tmp_path: Path, seeds: int, duration_s: float) -> Path:
    base = tmp_path / "base.toml"
    text = NOMINAL.read_text(encoding="utf-8")
    base.write_text(f"duration_s = {duration_s}\n" + text.replace("duration_s", "# duration_s"),
                    encoding="utf-8")  # fmt: skip
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP.format(base=base.as_posix(), seeds=", ".join(map(str, range(seeds)))),
                     encoding="utf-8")  # fmt: skip
    return sweep


def _children(pid: int) -> list[int]:
    """The child processes of every thread of ``pid``; a thread that ends between the listing
    and the read (the supervisor's pool starts and stops threads) has none."""
    kids = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            kids += [int(k) for k in (task / "children").read_text().split()]
        except FileNotFoundError:
            continue
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_sweep_workers_die_with_a_killed_supervisor_and_resume_finishes(tmp_path):
    sweep = _sweep_file(tmp_path, seeds=4, duration_s=300.0)  # logged: several seconds each
    out = tmp_path / "out"
    cmd = [EXE, "sweep", str(sweep), "--out", str(out), "--workers", "2", "--logs"]
    sup = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_for(lambda: len(list((out / "logs").glob("*.mcap.tmp"))) == 2, what="two runs logging")
    workers = _children(sup.pid)
    assert len(workers) == 2
    sup.kill()
    sup.wait()
    _wait_for(lambda: not any(_alive(w) for w in workers), 10.0, "the orphaned workers to end")
    r = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines() if x]
    assert sorted(r["run"] for r in rows) == [0, 1, 2, 3]
    assert {r["status"] for r in rows} == {"ok"}
    logs = sorted((out / "logs").iterdir())
    assert [p.suffix for p in logs] == [".mcap"] * 4  # the killed runs' .tmp files were rerun
    assert all(check(p).ok for p in logs)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_worker_killed_while_idle_costs_nothing(tmp_path):
    from solo_sim.sweep import load_sweep, run_local

    specs = load_sweep(_sweep_file(tmp_path, seeds=3, duration_s=0.2)).runs
    rows = []
    # Children this process had before (an earlier test's may still be exiting) are not the pool.
    before = set(_children(os.getpid()))

    def on_row(row):
        rows.append(row)
        if len(rows) == 1:  # the one worker has just delivered: it is idle now; kill it for real
            (worker,) = set(_children(os.getpid())) - before
            os.kill(worker, signal.SIGKILL)
            _wait_for(lambda: not _alive(worker), 10.0, "the worker to die")

    run_local(specs, 1, on_row)
    assert sorted(r["run"] for r in rows) == [0, 1, 2]
    assert {r["status"] for r in rows} == {"ok"}


def test_sigterm_stops_a_sweep_that_resume_then_finishes(tmp_path):
    sweep = _sweep_file(tmp_path, seeds=4, duration_s=1000.0)  # several seconds of wall each
    out = tmp_path / "out"
    cmd = [EXE, "sweep", str(sweep), "--out", str(out), "--workers", "2"]
    sup = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: len(_children(sup.pid)) == 2, what="two workers")
    time.sleep(1.0)
    workers = _children(sup.pid)
    second = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, timeout=120)
    assert second.returncode == 1  # a second sweep in the same folder is refused, in one line
    assert _lines(second.stderr) == [
        f"solo-sim: error: --out: another solo-sim sweep is running in {out} (its results.jsonl "
        "is locked); wait for it to finish or choose another folder"
    ]
    sup.send_signal(signal.SIGTERM)
    _, err = sup.communicate(timeout=60)
    assert sup.returncode == 128 + signal.SIGTERM
    (line,) = _lines(err)
    assert line.startswith("solo-sim: error: interrupted (SIGTERM): ")
    assert line.endswith("--resume finishes the sweep")
    assert not any(_alive(w) for w in workers)
    r = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines() if x]
    assert sorted(r["run"] for r in rows) == [0, 1, 2, 3]


# --- a real full disk --------------------------------------------------------------------------


def _can_mount_tmpfs() -> bool:
    if shutil.which("unshare") is None:
        return False
    r = subprocess.run(["unshare", "-r", "-m", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt"],
                       capture_output=True)  # fmt: skip
    return r.returncode == 0


needs_tmpfs = pytest.mark.skipif(
    not _can_mount_tmpfs(),
    reason="the kernel refuses an unprivileged mount namespace (unshare -r -m), so no real small "
    "filesystem can be made here",
)


def _on_small_disk(tmp_path: Path, size: str, script: str, fill_bytes: int = 0):
    """Run ``script`` (sh) with a fresh tmpfs of ``size`` at $DISK (already holding ``fill_bytes``
    of filler and, if present, the files of ``tmp_path / "before"``), then list what it holds."""
    disk = tmp_path / "disk"
    disk.mkdir()
    before = tmp_path / "before"
    body = textwrap.dedent(f"""
        set -u
        mount -t tmpfs -o size={size} tmpfs "$DISK"
        if [ -d "{before}" ]; then cp -a "{before}/." "$DISK/"; fi
        if [ {fill_bytes} -gt 0 ]; then head -c {fill_bytes} /dev/zero > "$DISK/.filler"; fi
        {script}
        echo "rc=$?" >&2
        cd "$DISK" && find . -type f ! -name .filler -printf '%P %s\\n' | sort >&2
        for f in $(find . -name '*.json' ! -name .filler); do echo "== $f"; cat "$f"; done
    """)
    env = {**os.environ, "DISK": str(disk), "EXE": EXE, "MUJOCO_GL": "disable"}
    r = subprocess.run(["unshare", "-r", "-m", "sh", "-c", body], capture_output=True, text=True,
                       env=env, timeout=600)  # fmt: skip
    err = r.stderr.splitlines()
    k = max(i for i, ln in enumerate(err) if ln.startswith("rc="))
    files = dict(ln.rsplit(" ", 1) for ln in err[k + 1 :])
    return int(err[k][3:]), _lines("\n".join(err[:k])), files, r.stdout


@needs_tmpfs
def test_a_run_into_a_full_disk_is_one_line_and_leaves_nothing(tmp_path):
    rc, err, files, _ = _on_small_disk(
        tmp_path, "200k", f'"$EXE" run {NOMINAL} --duration 5 --out "$DISK/out"'
    )
    assert rc == 1
    assert err == [f"solo-sim: error: {tmp_path}/disk/out/{STEM}.mcap: cannot write the log: "
                   "No space left on device"]  # fmt: skip
    assert files == {}


@needs_tmpfs
def test_a_full_disk_at_metrics_json_keeps_the_earlier_files_and_leaves_nothing_new(tmp_path):
    # Room for the 1 s log (its size from the same run on a roomy disk, in 4 KiB tmpfs pages)
    # and not for one more page: metrics.json is where the disk fills.
    probe = tmp_path / "probe"
    cmd = [EXE, "run", str(NOMINAL), "--duration", "1", "--out", str(probe)]
    subprocess.run(cmd, capture_output=True, check=True, timeout=300)
    pages = -(-(probe / f"{STEM}.mcap").stat().st_size // 4096)
    before = tmp_path / "before" / "out"
    before.mkdir(parents=True)
    (before / "metrics.json").write_text('{"earlier": true}\n', encoding="utf-8")
    rc, err, files, shown = _on_small_disk(
        tmp_path, "1m", f'"$EXE" run {NOMINAL} --duration 1 --out "$DISK/out"',
        fill_bytes=1024 * 1024 - (pages + 1) * 4096,
    )  # fmt: skip
    assert rc == 1
    assert err == [f"solo-sim: error: {tmp_path}/disk/out/metrics.json: cannot write: "
                   "No space left on device"]  # fmt: skip
    assert files == {"out/metrics.json": str(len('{"earlier": true}\n'))}
    assert '{"earlier": true}' in shown


@needs_tmpfs
def test_compare_into_a_full_disk_is_one_line(tmp_path):
    rc, err, files, _ = _on_small_disk(
        tmp_path, "300k",
        f'"$EXE" compare {NOMINAL} --controllers atsmc,pid --duration 1 --out "$DISK/c"',
    )  # fmt: skip
    assert rc == 1
    (line,) = err
    assert line.startswith(f"solo-sim: error: {tmp_path}/disk/c/")
    assert line.endswith("No space left on device")
    assert not [f for f in files if f.endswith(".tmp") or "/." in f]  # no partial file left


@needs_tmpfs
def test_a_sweep_journal_on_a_full_disk_is_one_line(tmp_path):
    sweep = _sweep_file(tmp_path, seeds=3, duration_s=0.2)
    rc, err, files, _ = _on_small_disk(
        tmp_path, "64k", f'"$EXE" sweep {sweep} --out "$DISK/s" --workers 1',
        fill_bytes=64 * 1024,
    )  # fmt: skip
    assert rc == 1
    assert err == [f"solo-sim: error: {tmp_path}/disk/s/results.jsonl: cannot record a finished "
                   "run: No space left on device"]  # fmt: skip
    assert files == {"s/results.jsonl": "0"}


# --- inputs that only fail at run time ---------------------------------------------------------


def test_a_port_in_use_is_one_line_before_anything_runs(tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        out = tmp_path / "out"
        r = subprocess.run([EXE, "run", str(NOMINAL), "--duration", "1", "--live", "--port",
                            str(port), "--out", str(out)], capture_output=True, text=True,
                           timeout=300)  # fmt: skip
    assert r.returncode == 2
    (line,) = _lines(r.stderr)
    assert line.startswith(f"solo-sim: error: --port: cannot serve on 127.0.0.1:{port}: ")
    assert not out.exists()


@pytest.mark.parametrize("backend", ["bogus", "glfw"])
def test_a_gl_backend_that_cannot_render_fails_before_the_run(tmp_path, backend):
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    out = tmp_path / "out"
    r = subprocess.run([EXE, "run", str(NOMINAL), "--duration", "1", "--video", "--out", str(out)],
                       capture_output=True, text=True, timeout=300,
                       env={**env, "MUJOCO_GL": backend})  # fmt: skip
    assert r.returncode == 2
    (line,) = _lines(r.stderr)
    assert line.startswith(f"solo-sim: error: video: MUJOCO_GL={backend} gives no offscreen "
                           "OpenGL context (")  # fmt: skip
    assert not out.exists()


def test_huge_finite_gains_are_a_diverged_run_with_valid_metrics(tmp_path):
    scn = tmp_path / "huge.toml"
    text = NOMINAL.read_text(encoding="utf-8").replace('name = "nominal"', 'name = "huge"')
    scn.write_text(text.replace('[controller]\nname = "atsmc"\n', '[controller]\nname = "atsmc"\n'
                                "[controller.gains]\nlambda = [1e300, 1e300, 1e300]\n"),
                   encoding="utf-8")  # fmt: skip
    r = subprocess.run([EXE, "run", str(scn), "--duration", "1", "--out", str(tmp_path / "out")],
                       capture_output=True, text=True, timeout=300)  # fmt: skip
    assert r.returncode == 1, r.stderr
    assert "huge with atsmc on the paper plant, seed 0: diverged (" in r.stdout
    assert "Warning" not in r.stderr  # the torques' squares overflow: numpy must not say so
    meta = json.loads((tmp_path / "out" / "metrics.json").read_text(encoding="utf-8"))
    assert meta["status"] == "diverged"
    assert check(tmp_path / "out" / meta["log"]).ok


CALLBACKS = """
def big(t, state, ref):
    return (1e300, 1e300, 1e300)

def nan(t, state, ref):
    return (float("nan"), 0.0, 0.0)
"""


def test_a_callback_of_1e300_or_nan_gives_no_library_warning_nor_traceback(tmp_path):
    ctl = tmp_path / "cb.py"
    ctl.write_text(CALLBACKS, encoding="utf-8")
    out = tmp_path / "out"
    # compare also flies a callback that fails at tick 0: a run of no rows, in every table.
    run, compare = (
        subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        for cmd in ([EXE, "run", str(NOMINAL), "--controller", f"{ctl}:big", "--duration", "1",
                     "--out", str(out / "run")],
                    [EXE, "compare", str(NOMINAL), "--controllers", f"atsmc,{ctl}:big,{ctl}:nan",
                     "--duration", "1", "--out", str(out / "compare")])
    )  # fmt: skip
    assert ": diverged (MuJoCo: Nan, Inf or huge value in CTRL at ACTUATOR 0" in run.stdout
    report = (out / "compare" / "compare.md").read_text(encoding="utf-8")
    assert "| nominal | cb.py:big | diverged |" in report
    assert report.count("| nominal | cb.py:nan | failed | – | – | – | – | – | – |") == 2
    for r in (run, compare):
        assert r.returncode == 1, r.stderr
        # Only solo-sim's own lines (the late reference steps): no numpy or MuJoCo warning.
        assert "Warning" not in r.stderr and "WARNING" not in r.stderr
        assert _lines(r.stderr) == []


def test_log_names_stay_distinct_and_readable_for_any_name(tmp_path):
    from solo_sim.runner import file_stem

    assert file_stem("nominal") == "nominal" and file_stem("飞行器") == "飞行器"
    names = ["😀🚁", "🚀", "a b", "a-b", "a\x1b[31mb", "x" * 300, "x" * 301, ".hidden", "-"]
    stems = [file_stem(n) for n in names]
    assert len(set(stems)) == len(names)
    for stem in stems:
        assert stem.isprintable() and "/" not in stem and not stem.startswith(".")
        assert len(stem.encode()) <= 130  # room left for the rest of a 255-byte file name
    text = NOMINAL.read_text(encoding="utf-8")
    for k, name in enumerate(["😀🚁", "飞行器" * 60]):
        scn = tmp_path / f"s{k}.toml"
        scn.write_text(text.replace('name = "nominal"', f'name = "{name}"'), encoding="utf-8")
        cmd = [EXE, "run", str(scn), "--duration", "0.2", "--out", str(tmp_path / "o")]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
    logs = sorted(p.name for p in (tmp_path / "o").glob("*.mcap"))
    assert len(logs) == 2 and all(check(tmp_path / "o" / n).ok for n in logs)
