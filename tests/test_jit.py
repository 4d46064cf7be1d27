"""Compiled code: kernels that import numba only when needed, entry points run from machine code.

The machine-code tests run real processes on a cache folder of their own: the first compiles
with numba and saves machine code, the next must run it without importing numba, and give the
bytes numba gives.
"""

import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from solo_sim.jit import Kernel, machine_code, njit
from solo_sim.jit.entry_point import Entry


def _env(cache, **extra):
    env = {**os.environ, "SOLO_SIM_CACHE_DIR": str(cache), "MUJOCO_GL": "disable", **extra}
    env.pop("SOLO_SIM_NO_MACHINE_CODE", None)
    env.update(extra)
    return env


def _python(code, env, *args):
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(code), *args], env=env,
                       capture_output=True, text=True, timeout=900)  # fmt: skip
    assert r.returncode == 0, r.stderr
    return r.stdout


RUN = """
import sys
from solo_sim.cli import main
try:
    main(["run", sys.argv[1], "--duration", "1", "--out", sys.argv[2], *sys.argv[3:]])
except SystemExit as e:
    assert e.code == 0, e.code
print("numba imported" if "numba" in sys.modules else "numba not imported")
"""


@pytest.mark.parametrize("plant", ["paper", "solo"])
def test_a_second_run_uses_machine_code_without_numba_and_logs_the_same_bytes(tmp_path, plant):
    cache = tmp_path / "cache"
    # On the paper plant, two first runs at once: both compile and save the same files (each
    # written under a temporary name and renamed); neither may see the other's half-written file.
    argv = [sys.executable, "-c", RUN, "nominal"]
    firsts = [
        subprocess.Popen([*argv, str(tmp_path / f"first{k}"), "--plant", plant], env=_env(cache),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for k in range(2 if plant == "paper" else 1)
    ]  # fmt: skip
    for p in firsts:
        out, err = p.communicate(timeout=900)
        assert p.returncode == 0, err
        assert out.strip().endswith("numba imported")
    saved = sorted(f.name.split("-")[0] for f in (cache / "machine").glob("*.json"))
    assert "pack_messages" in saved and "_encode" in saved and "_scene_values" in saved
    assert sum(n.startswith("solo_sim_loop_") for n in saved) == 1
    if plant == "solo":
        assert "_run_filter" in saved
    assert not [f for f in (cache / "machine").iterdir() if f.suffix not in (".o", ".json")]

    second = _python(RUN, _env(cache), "nominal", str(tmp_path / "second"), "--plant", plant)
    assert second.strip().endswith("numba not imported")
    numba_run = _python(RUN, _env(cache, SOLO_SIM_NO_MACHINE_CODE="1"), "nominal",
                        str(tmp_path / "numba"), "--plant", plant)  # fmt: skip
    assert numba_run.strip().endswith("numba imported")
    (log,) = (tmp_path / "second").glob("*.mcap")
    assert log.read_bytes() == (tmp_path / "numba" / log.name).read_bytes()
    assert log.read_bytes() == (tmp_path / "first0" / log.name).read_bytes()


def test_importing_the_run_path_does_not_import_numba(tmp_path):
    code = """
    import sys
    import solo_sim.cli, solo_sim.sim, solo_sim.runner, solo_sim.batch, solo_sim.controllers
    import solo_sim.plant.pipeline, solo_sim.logging.mcap_log
    print(sorted(m for m in sys.modules if m == "numba" or m.startswith("numba.")))
    """
    assert _python(code, _env(tmp_path)).strip() == "[]"


TOY = """
import sys
from pathlib import Path
import numpy as np
from solo_sim.jit import machine_code, njit
from solo_sim.jit.entry_point import Entry

@njit(nogil=True)
def scale(a, b, k):
    s = 0
    for i in range(a.size):
        if a[i] < 0.0:
            raise ValueError("a negative value")
        b[i] = a[i] * k + np.sin(a[i])
        s += i
    return s, a.size

entry = Entry(scale, name="toy.scale")
a, b = np.linspace(0.0, 3.0, 7), np.zeros(7)
print(entry(a, b, 2.5), b.tolist(), "numba" in sys.modules, entry.not_saved)
"""


def test_machine_code_gives_numbas_results_and_reports_an_exception(tmp_path):
    env = _env(tmp_path)
    first = _python(TOY, env)
    assert first.strip().endswith("True None")  # compiled by numba, machine code saved
    second = _python(TOY + """
try:
    entry(-a, b, 1.0)
except RuntimeError as e:
    print(e)
print("numba" in sys.modules)
entry(a.astype(np.float32), b, 1.0)
print("numba" in sys.modules)
""", env)  # fmt: skip
    lines = second.strip().splitlines()
    assert lines[0] == first.strip().splitlines()[0].replace("True None", "False None")
    assert lines[1] == (
        "scale: the compiled code raised an exception (SOLO_SIM_NO_MACHINE_CODE=1 runs it "
        "under numba, which shows it)"
    )
    # float32 is another type: numba compiles it, the float64 machine code is not used
    assert lines[2:] == ["False", "True"]


def test_a_corrupt_or_foreign_machine_code_file_is_not_loaded(tmp_path):
    env = _env(tmp_path)
    _python(TOY, env)
    (obj,) = (tmp_path / "machine").glob("*.o")
    data = bytearray(obj.read_bytes())
    data[len(data) // 2] ^= 0xFF
    obj.write_bytes(bytes(data))
    # numba runs it instead (and saves it again); LLVM is never handed the corrupt object
    assert _python(TOY, env).strip().endswith("True None")
    assert machine_code.load(obj.with_suffix("")) is not None


def test_what_machine_code_cannot_carry_runs_on_numba_and_says_why():
    @njit
    def allocates(a):
        b = np.zeros(a.size)
        b[:] = a
        return int(b.sum())

    entry = Entry(allocates, name="test_jit.allocates")
    assert entry(np.ones(3)) == 3
    assert (
        entry.not_saved
        == "Unsupported: calls NRT_Allocate, NRT_MemInfo_alloc, NRT_MemInfo_alloc_aligned"
    )

    @njit
    def strided(a):
        return int(a[1])

    entry = Entry(strided, name="test_jit.strided")
    assert entry(np.arange(6.0)[::2]) == 2
    assert entry.not_saved == "Unsupported: argument of layout 'A': only C-contiguous arrays"


_CALLED = []


def test_object_mode_is_never_saved_as_machine_code():
    """Object mode needs the environment numba sets when it loads code itself; machine code
    loaded without numba would call Python with a null one."""

    @njit(from_numba=("objmode",))
    def calls_python(a):
        with objmode():  # noqa: F821 (numba's, set when compiled: from_numba)
            _CALLED.append(1)
        return a.size

    entry = Entry(calls_python, name="test_jit.calls_python")
    assert entry(np.zeros(2)) == 2 and _CALLED == [1]
    assert entry.not_saved == "Unsupported: uses numba's object mode"


def test_kernels_are_numba_functions_inside_compiled_code_including_a_users():
    import numba

    from solo_sim.frames import wrap_angle

    assert isinstance(wrap_angle, Kernel)

    @numba.njit
    def users(x):
        return wrap_angle(x) * 2.0

    assert users(3.0 * math.pi) == pytest.approx(2.0 * math.pi)


def test_a_kernel_as_plain_python_gives_the_compiled_results_bit_for_bit():
    from solo_sim.controllers.sliding import adapted_gain
    from solo_sim.frames import mj_quat_to_paper_euler, paper_euler_to_mj_quat
    from solo_sim.plant.motors import torque_per_servo

    rng = np.random.default_rng(7)
    for phi, theta, psi in rng.uniform(-3.0, 3.0, (200, 3)):
        assert paper_euler_to_mj_quat.python(phi, theta, psi) == paper_euler_to_mj_quat(
            phi, theta, psi
        )
        q = paper_euler_to_mj_quat(phi, theta, psi)
        assert mj_quat_to_paper_euler.python(*q) == mj_quat_to_paper_euler(*q)
    args = (0.13, 0.016, 1100.0, 1900.0, 7.2)
    assert torque_per_servo.python(*args) == torque_per_servo(*args)
    for sigma, measure in rng.normal(0.0, 0.5, (200, 2)):
        args = (2.05, sigma, abs(measure) ** 0.6, 4.0, 0.01, 2.001, math.inf, 1e-3, 1e-3)
        assert adapted_gain.python(*args) == adapted_gain(*args)


BATCH = """
import hashlib, sys
from solo_sim.batch import run_batch
from solo_sim.scenario import load_scenario, with_overrides
from solo_sim.resources import scenarios_dir
scn = with_overrides(load_scenario(scenarios_dir() / "disturbance.toml"), duration_s=0.5)
for threads in (1, 2):
    res = run_batch(scn, list(range(6)), threads=threads)
    print(hashlib.sha256(b"".join(t.data.tobytes() for t in res.traces)).hexdigest(), res.status)
print("numba imported" if "numba" in sys.modules else "numba not imported")
"""


def test_a_batch_on_machine_code_is_the_same_bytes_on_one_thread_or_two(tmp_path):
    """Machine code is called through ctypes, which releases the GIL: two threads run vehicles
    at once, each on its own MjData and arrays."""
    first = _python(BATCH, _env(tmp_path)).split("\n")
    second = _python(BATCH, _env(tmp_path)).split("\n")
    assert first[2] == "numba imported" and second[2] == "numba not imported"
    assert first[0] == first[1] == second[0] == second[1]
    assert "'ok'" in first[0]


LOOPS = """
import hashlib, sys
from solo_sim.scenario import load_scenario, with_overrides
from solo_sim.resources import scenarios_dir
from solo_sim.sim import run
scn = load_scenario(scenarios_dir() / "disturbance.toml")
for name in ("atsmc", "pid", "smc", "aqcsm"):
    r = run(with_overrides(scn, controller=name, duration_s=1.5))
    print(name, hashlib.sha256(r.trace.data.tobytes()).hexdigest())
print("numba imported" if "numba" in sys.modules else "numba not imported")
"""


def test_several_loops_loaded_in_one_process_each_run_their_own_controller(tmp_path):
    """numba names a wrapper after its module, its name and a per-process counter: wrappers
    saved by different processes shared a symbol, and a process that loaded both ran one
    controller's loop for another's. Each controller's loop is saved by its own process here,
    then all are loaded into one."""
    for name in ("atsmc", "pid", "smc", "aqcsm"):
        one = LOOPS.replace('("atsmc", "pid", "smc", "aqcsm")', f"({name!r},)")
        _python(one, _env(tmp_path))
    machine = _python(LOOPS, _env(tmp_path)).splitlines()
    numba_only = _python(LOOPS, _env(tmp_path, SOLO_SIM_NO_MACHINE_CODE="1")).splitlines()
    assert machine[-1] == "numba not imported" and numba_only[-1] == "numba imported"
    assert machine[:-1] == numba_only[:-1]
    assert len({line.split()[1] for line in machine[:-1]}) == 4  # four different flights
