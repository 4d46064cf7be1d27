"""Faults and what a user is left with: killed runs, Ctrl-C, broken and full disks, bad numbers,
hostile inputs. Each test backs a row of docs/reliability.md."""

import copy
import json
import math
import os
import signal
import subprocess
import sys
import time
import tomllib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solo_sim.controllers import REGISTRY
from solo_sim.errors import InputError
from solo_sim.logging.check import check
from solo_sim.logging.recover import recover
from solo_sim.scenario import parse_scenario, scenario_from_data
from solo_sim.sim import run

from .conftest import REPO

NOMINAL = REPO / "scenarios" / "nominal.toml"
EXE = os.path.join(os.path.dirname(sys.executable), "solo-sim")

KILL_SCRIPT = """
import os, signal, sys
from solo_sim.runner import run_scenario
from solo_sim.scenario import load_scenario, with_overrides
scn = with_overrides(load_scenario(sys.argv[1]), duration_s=60.0)
def die(block):
    if block["t_s"][-1] >= 2.0:
        os.kill(os.getpid(), signal.SIGKILL)
run_scenario(scn, sys.argv[2], on_block=die)
"""


def test_sigkill_leaves_a_log_that_recovers_to_within_half_a_second(tmp_path):
    r = subprocess.run([sys.executable, "-c", KILL_SCRIPT, str(NOMINAL), str(tmp_path)],
                       capture_output=True, timeout=120)  # fmt: skip
    assert r.returncode == -signal.SIGKILL
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["nominal_atsmc_seed0.mcap.tmp"]  # no final name for an unfinished run
    assert not check(tmp_path / names[0]).ok
    out, kept = recover(tmp_path / names[0])
    rep = check(out)
    assert rep.ok and kept > 0
    assert rep.last_ns >= 2.0e9 - 0.5e9  # killed at t >= 2 s: at most 0.5 s lost


def test_ctrl_c_closes_the_log_properly_and_exits_130(tmp_path):
    p = subprocess.Popen([EXE, "run", str(NOMINAL), "--duration", "900", "--out", str(tmp_path)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    deadline = time.monotonic() + 60
    tmp = tmp_path / "nominal_atsmc_seed0.mcap.tmp"
    while not (tmp.exists() and tmp.stat().st_size > 200_000):  # a few blocks are on disk
        assert time.monotonic() < deadline
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130
    partial = tmp_path / "nominal_atsmc_seed0.partial.mcap"
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("solo-sim: error: interrupted (SIGINT) at t = ")
    assert lines[0].endswith(f"); partial log: {partial}")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["metrics.json", partial.name]
    rep = check(partial)
    assert rep.ok and rep.last_ns > 0
    meta = json.loads((tmp_path / "metrics.json").read_text(encoding="utf-8"))
    assert meta["status"] == "interrupted" and meta["log"] == partial.name
    assert meta["reason"].startswith("SIGINT at t = ")


def test_check_finds_truncation_and_corruption(tmp_path):
    from solo_sim.cli import main

    good = tmp_path / "a"
    assert main(["run", str(NOMINAL), "--duration", "0.5", "--out", str(good)]) == 0
    log = next(good.glob("*.mcap"))
    assert check(log).ok
    data = log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    assert check(cut).problems[0].startswith("truncated")
    import io

    from mcap.reader import make_reader

    chunk = make_reader(io.BytesIO(data)).get_summary().chunk_indexes[0]
    bad = bytearray(data)
    bad[chunk.chunk_start_offset + chunk.chunk_length // 2] ^= 0xFF  # inside compressed data
    flipped = tmp_path / "flipped.mcap"
    flipped.write_bytes(bytes(bad))
    assert not check(flipped).ok
    r = subprocess.run([EXE, "check", str(flipped)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "INVALID" in r.stdout
    r = subprocess.run([EXE, "check", str(tmp_path / "none.mcap")], capture_output=True,
                       text=True, timeout=60)  # fmt: skip
    assert r.returncode == 2 and "no such log file" in r.stderr


def test_a_diverged_run_has_a_valid_log_and_marked_metrics(tmp_path):
    import json

    f = tmp_path / "u.toml"
    f.write_text("duration_s = 2.0\n[sim]\ncontrol_rate_hz = 50\n[controller.gains]\n"
                 "alpha_min = [20.0, 20.0, 20.0]\nalpha_max = [21.0, 21.0, 21.0]\n"
                 "[reference]\nroll_deg = [[0.1, 10.0]]\n")  # fmt: skip
    r = subprocess.run([EXE, "run", str(f), "--out", str(tmp_path / "o")], capture_output=True,
                       text=True, timeout=120)  # fmt: skip
    assert r.returncode == 1
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["status"] == "diverged"
    rep = check(tmp_path / "o" / "u_atsmc_seed0.mcap")
    assert rep.ok and rep.last_ns < 2e9


def test_same_scenario_and_seed_give_byte_identical_logs(tmp_path):
    text = (
        f'base = "{REPO / "scenarios" / "disturbance.toml"}"\n[grid]\n"duration_s" = [0.5]\n'
        '"disturbance.torque_std_n_m" = [[0.1, 0.1, 0.1]]\n"seed" = [1, 2]\n'
    )
    sweep = tmp_path / "s.toml"
    sweep.write_text(text)
    from distributed import LocalCluster

    from solo_sim.sweep import run_sweep

    run_sweep(sweep, tmp_path / "pool", workers=2, logs=True)
    run_sweep(sweep, tmp_path / "again", workers=1, logs=True)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:  # fmt: skip
        run_sweep(sweep, tmp_path / "dask", scheduler=cluster.scheduler_address, logs=True)
    logs = sorted(p.name for p in (tmp_path / "pool" / "logs").glob("*.mcap"))
    assert len(logs) == 2
    for name in logs:
        a = (tmp_path / "pool" / "logs" / name).read_bytes()
        assert a == (tmp_path / "again" / "logs" / name).read_bytes()
        assert a == (tmp_path / "dask" / "logs" / name).read_bytes()


# --- hostile inputs -------------------------------------------------------------------------

BASE = tomllib.loads(NOMINAL.read_text())
VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(-10**20, 10**20),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
    st.lists(st.floats(allow_nan=True), max_size=4),
    st.lists(st.lists(st.integers(-5, 5), max_size=3), max_size=3),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=2),
)  # fmt: skip
PATHS = st.sampled_from([
    ("duration_s",), ("seed",), ("name",), ("sim", "physics_rate_hz"), ("sim", "control_rate_hz"),
    ("sim", "actuation"), ("controller", "name"), ("controller", "gains", "mu"),
    ("controller", "gains", "lambda"), ("reference", "roll_deg"), ("reference", "yaw_deg"),
    ("disturbance", "torque_mean_n_m"), ("disturbance", "torque_std_n_m"),
    ("disturbance", "start_s"), ("vehicle", "payload_mass_kg"), ("vehicle", "inertia_delta"),
    ("vehicle", "payload_offset_m"), ("vehicle", "rotor_max_thrust_n"), ("thrust", "altitude_hold"),
    ("initial", "roll_deg"), ("bogus",), ("sim", "bogus"),
])  # fmt: skip


def _mutated(edits):
    """The base scenario's data with each (path, value) of ``edits`` set."""
    data = copy.deepcopy(BASE)
    for path, value in edits:
        _mutate(data, path, value)
    return data


def _mutate(data, path, value):
    node = data
    for k in path[:-1]:
        if not isinstance(node.get(k), dict):
            node[k] = {}
        node = node[k]
    node[path[-1]] = value
    return data


@settings(max_examples=300)
@given(st.lists(st.tuples(PATHS, VALUES), min_size=1, max_size=4))
def test_random_scenario_mutations_give_input_errors_never_tracebacks(edits):
    data = _mutated(edits)
    try:
        scn = scenario_from_data(data, "m.toml", "")
    except InputError as exc:
        msg = str(exc)
        assert msg.startswith("m.toml") or msg.startswith("--")
        assert "\n" not in msg
        return
    # Accepted: then it is a physical, runnable scenario (a short run never raises).
    import dataclasses

    run(dataclasses.replace(scn, duration_s=5 / scn.sim.control_rate_hz))


@settings(max_examples=200)
@given(st.integers(0, 2000), st.text(max_size=6))
def test_random_text_edits_of_a_scenario_file_give_input_errors(pos, insert):
    text = NOMINAL.read_text()
    pos = min(pos, len(text))
    mutated = text[:pos] + insert + text[pos:]
    try:
        parse_scenario(mutated, "m.toml")
    except InputError as exc:
        assert str(exc).startswith("m.toml") and "\n" not in str(exc)


NUMERIC = [
    (("duration_s",), [0.0, -1.0, math.nan, math.inf, 1e9]),
    (("sim", "physics_rate_hz"), [0, -1000, 10**9]),
    (("disturbance", "torque_mean_n_m"), [[math.nan, 0, 0], [math.inf, 0, 0], [1e6, 0, 0]]),
    (("disturbance", "torque_std_n_m"), [[-0.1, 0, 0], [math.nan, 0, 0]]),
    (("disturbance", "start_s"), [-1.0, math.nan]),
    (("vehicle", "payload_mass_kg"), [-0.1, math.nan, math.inf, 1e4]),
    (("vehicle", "payload_size_m"), [[0.0, 0.1, 0.1], [-0.1, 0.1, 0.1]]),
    (("vehicle", "payload_offset_m"), [[0, 0, math.nan], [0, 0, 1e3]]),
    (("vehicle", "rotor_max_thrust_n"), [0.0, -1.0, math.nan, 1e6]),
    (("vehicle", "inertia_delta"), [[[math.nan, 0, 0], [0, 0, 0], [0, 0, 0]],
                                    [[10.0, 0, 0], [0, 0, 0], [0, 0, 0]]]),
    (("controller", "gains", "alpha_min"), [[0.0, 2.0, 2.0], [-1.0, 2.0, 2.0], [math.nan] * 3]),
    (("controller", "gains", "mu"), [[0.0, 0.25, 0.25], [1.0, 0.25, 0.25]]),
    (("initial", "pitch_deg"), [90.0, math.nan]),
]  # fmt: skip


@pytest.mark.parametrize(("path", "bad"), [(p, b) for p, bs in NUMERIC for b in bs],
                         ids=lambda v: str(v))  # fmt: skip
def test_every_numeric_field_rejects_unphysical_values(path, bad):
    data = _mutate(copy.deepcopy(BASE), path, bad)
    with pytest.raises(InputError) as err:
        scenario_from_data(data, "n.toml", "")
    key = ".".join(path).replace("controller.gains.", "controller.gains.")
    assert str(err.value).startswith(f"n.toml: {key}")


# Integers past the float range, arrays and tables nested hundreds deep, keys with control
# characters: each must still give one short printable line naming the file.
BIG = 10**400


def _nested(depth: int, table: bool) -> object:
    value: object = 1
    for _ in range(depth):
        value = {"a": value} if table else [value]
    return value


HOSTILE = st.one_of(
    st.integers(10**308, BIG), st.integers(-BIG, -(10**308)),
    st.lists(st.integers(10**308, BIG), min_size=1, max_size=3),
    st.builds(_nested, st.integers(1, 800), st.booleans()),
    st.text(alphabet=st.characters(categories=["Cc", "Cf", "Zl", "Zp", "Lo"]), max_size=6),
)  # fmt: skip
ODD_KEYS = st.text(alphabet=st.characters(categories=["Cc", "Cf", "Zl", "Lo", "Ll"]), max_size=5)
HOSTILE_PATHS = PATHS | st.tuples(ODD_KEYS) | st.tuples(st.sampled_from(["sim", "plant"]), ODD_KEYS)


def _one_line(msg: str, where: str) -> bool:
    return msg.startswith((where, "--")) and msg.isprintable()


@settings(max_examples=300)
@given(st.lists(st.tuples(HOSTILE_PATHS, VALUES | HOSTILE), min_size=1, max_size=4))
def test_random_hostile_mutations_give_one_printable_line(edits):
    data = _mutated(edits)
    try:
        scn = scenario_from_data(data, "m.toml", "")
    except InputError as exc:
        assert _one_line(str(exc), "m.toml") and len(str(exc)) < 300, str(exc)
        return
    import dataclasses

    run(dataclasses.replace(scn, duration_s=5 / scn.sim.control_rate_hz))


HOSTILE_TEXT = st.sampled_from([
    str(BIG), "-" + str(BIG), "1" * 5000, "[" * 600, "{a = " * 400, "[" + "a." * 2000 + "a]\n",
    '\n"a\\nb" = 1\n', '\n"\\u001b[31m" = 2\n', "\x00", "\r", "\x1b", "\u2028", "飞行器",
])  # fmt: skip


@settings(max_examples=200)
@given(st.integers(0, 2000), HOSTILE_TEXT)
def test_random_hostile_text_edits_give_one_printable_line(pos, insert):
    text = NOMINAL.read_text()
    pos = min(pos, len(text))
    try:
        parse_scenario(text[:pos] + insert + text[pos:], "m.toml")
    except InputError as exc:  # (a long bare word can be echoed whole, as a controller name)
        assert _one_line(str(exc), "m.toml"), str(exc)


def _past_float_range(example):
    # ``example``'s shape (a number, a vector, a matrix) with its first number made 10**400.
    if isinstance(example, list):
        return [_past_float_range(example[0]), *example[1:]]
    return BIG


@pytest.mark.parametrize(("path", "examples"), NUMERIC, ids=[".".join(p) for p, _ in NUMERIC])
def test_every_numeric_field_rejects_an_integer_past_the_float_range(path, examples):
    data = _mutate(copy.deepcopy(BASE), path, _past_float_range(examples[0]))
    with pytest.raises(InputError) as err:
        scenario_from_data(data, "n.toml", "")
    assert str(err.value).startswith(f"n.toml: {'.'.join(path)}: ")
    assert _one_line(str(err.value), "n.toml") and len(str(err.value)) < 300


# One case of each fault through the command line: exit 2, one stderr line, nothing written.
CLI_FAULTS = [
    (f"duration_s = {BIG}\n", "duration_s: must be a finite number, got an integer past the "
     "float range (about 1e400)"),
    (f"[plant]\nlatency_s = {BIG}\n", "plant.latency_s: must be a finite number"),
    (f"[controller.gains]\nmu = [{BIG}, 0.25, 0.25]\n", "controller.gains.mu: must be a finite"),
    ("seed = " + "1" * 5000 + "\n", "not valid TOML: an integer has more than 4300 digits"),
    ("x = " + "[" * 600 + "]" * 600 + "\n",
     "not valid TOML: arrays or inline tables nested too deeply"),
    ('"a\\nb" = 1\n', "a\\nb: unknown key"),
    ('[sim]\nactuation = "\\u001b[31mred\\r"\n',
     "sim.actuation: must be one of ideal, rotor; got '\\x1b[31mred\\r'"),
]  # fmt: skip


@pytest.mark.parametrize(("text", "message"), CLI_FAULTS, ids=[m[:40] for _, m in CLI_FAULTS])
def test_hostile_scenario_files_are_one_error_line_and_exit_2(tmp_path, text, message):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    out = tmp_path / "out"
    r = subprocess.run([EXE, "run", str(f), "--out", str(out), "--duration", "0.1"],
                       capture_output=True, text=True, timeout=120)  # fmt: skip
    assert r.returncode == 2, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"solo-sim: error: {f}: {message}"), r.stderr
    assert not out.exists() and sorted(x.name for x in tmp_path.iterdir()) == ["bad.toml"]


SWEEP_KEYS = st.sampled_from(["base", "seed", "controllers", "timeout_s", "grid", "zip", "random",
                              "name", "vehicle", "junk"])  # fmt: skip


@settings(max_examples=150)
@given(st.dictionaries(SWEEP_KEYS, VALUES, max_size=4))
def test_random_sweep_files_give_input_errors_never_tracebacks(tmp_path_factory, data):
    from solo_sim.sweep import load_sweep

    folder = tmp_path_factory.mktemp("sw")
    lines = [f'base = "{NOMINAL}"']
    for k, v in data.items():
        if k == "base":
            continue
        lines.append(f"{k} = {_toml(v)}")
    f = folder / "s.toml"
    f.write_text("\n".join(lines) + "\n")
    try:
        load_sweep(f)
    except InputError as exc:
        assert str(exc).startswith(str(folder)) and "\n" not in str(exc)


def _toml(v) -> str:
    if v is None:
        return '""'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return (
            "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
        )
    if isinstance(v, int):
        return str(max(min(v, 2**63 - 1), -(2**63)))
    if isinstance(v, str):
        return '"' + v.encode("unicode_escape").decode().replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return "{" + ", ".join(f'"k{i}" = {_toml(x)}' for i, x in enumerate(v.values())) + "}"


# --- controllers and mixer ------------------------------------------------------------------

finite = st.floats(-50.0, 50.0)


@settings(max_examples=200)
@given(st.sampled_from(sorted(REGISTRY)), st.lists(finite, min_size=9, max_size=9),
       st.lists(finite, min_size=9, max_size=9), st.integers(1, 4))  # fmt: skip
def test_any_finite_state_gives_finite_torques(name, x, ref, ticks):
    cls = REGISTRY[name]
    ctl = cls(1e-3)
    prm, state = ctl.parameter_vector(), ctl.initial_state()
    x = np.array(x)
    x[1] = np.clip(x[1], -1.5, 1.5)  # pitch inside the envelope, where Eq. 1 is defined
    out = np.zeros(9)
    for _ in range(ticks):
        cls.kernel(x, np.array(ref), prm, state, out)
        assert np.all(np.isfinite(out[:3])), out
        assert np.all(np.isfinite(state))


@settings(max_examples=60)
@given(st.floats(-80.0, 80.0), st.floats(-80.0, 80.0), st.floats(-179.0, 179.0),
       st.sampled_from(sorted(REGISTRY)))  # fmt: skip
def test_rotor_mode_keeps_every_thrust_within_limits_and_reports_saturation(r, p, y, name):
    text = (
        f"duration_s = 0.02\n[sim]\nactuation = 'rotor'\n[controller]\nname = '{name}'\n"
        f"[reference]\nroll_deg = [[0.0, {r}]]\npitch_deg = [[0.0, {p}]]\n"
        f"yaw_deg = [[0.0, {y}]]\n"
    )
    from solo_sim.scenario import with_overrides

    scn = parse_scenario(text, "r.toml")
    res = run(with_overrides(scn, controller=name))
    tr = res.trace
    applied = np.stack([tr[f"rotor_thrust{i}"] for i in range(1, 5)], axis=1)
    cmd = np.stack([tr[f"rotor_cmd{i}"] for i in range(1, 5)], axis=1)
    assert applied.min() >= 0.0 and applied.max() <= res.vehicle.rotor_max_thrust_n
    outside = np.any((cmd < 0) | (cmd > res.vehicle.rotor_max_thrust_n), axis=1)
    np.testing.assert_array_equal(tr["saturated"] == 1.0, outside)
