"""Controllers from the user's own files: plain-Python callbacks and compiled ones, found by
file path, module, or installed entry point, through the same loop, logs and commands."""

import dataclasses
import math
import sys
import textwrap

import numpy as np
import pytest

from solo_sim.controllers import available, controller_class
from solo_sim.errors import InputError
from solo_sim.runner import run_scenario
from solo_sim.scenario import with_overrides
from solo_sim.sim import controller_for, run, scenario_vehicle

from .conftest import REPO, scenario_from
from .test_cli import solo

PD = f"{REPO / 'examples' / 'pd_controller.py'}:PD"
STEPS = "duration_s = 3.0\n[reference]\nroll_deg = [[0.1, 5.0]]\nyaw_deg = [[0.5, -20.0]]\n"


def write(tmp_path, text: str, name: str = "mine.py"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_a_python_class_tracks_its_references_through_the_compiled_loop():
    res = run(with_overrides(scenario_from(STEPS), controller=PD))
    assert res.status == "ok", res.reason
    tr = res.trace
    assert math.degrees(tr["roll"][-1]) == pytest.approx(5.0, abs=0.05)
    assert math.degrees(tr["yaw"][-1]) == pytest.approx(-20.0, abs=0.05)
    assert np.all(np.isnan(tr["sigma_roll"])) and np.all(np.isnan(tr["alpha_yaw"]))


def test_a_function_gets_time_state_and_reference_in_the_papers_conventions(tmp_path):
    f = write(
        tmp_path,
        """
        SEEN = []
        def control(t, state, ref):
            SEEN.append((t, state, ref))
            return (0.0, 0.0, 0.0)
    """,
    )
    scn = with_overrides(scenario_from(STEPS, initial_attitude_rad=(0.1, -0.05, 0.3)),
                         controller=f"{f}:control", duration_s=0.2)  # fmt: skip
    run(scn)
    seen = sys.modules[next(m for m in sys.modules if m.startswith("solo_sim_user_mine"))].SEEN
    t, state, ref = seen[0]
    assert t == 0.0 and seen[3][0] == pytest.approx(0.003)
    assert (state.roll, state.pitch, state.yaw) == pytest.approx((0.1, -0.05, 0.3))
    assert ref._fields == ("roll", "pitch", "yaw", "roll_rate", "pitch_rate", "yaw_rate",
                           "roll_acc", "pitch_acc", "yaw_acc")  # fmt: skip
    assert seen[-1][2].roll == pytest.approx(math.radians(5.0))


def test_gains_become_keyword_arguments_and_reset_gets_the_seed(tmp_path):
    f = write(
        tmp_path,
        """
        class Gainful:
            def __init__(self, k=1.0, axes=[1.0, 2.0, 3.0]):
                self.k, self.axes = k, axes
            def reset(self, seed):
                self.seed = seed
            def __call__(self, t, state, ref):
                return (0.0, 0.0, 0.0)
    """,
    )
    text = f'seed = 7\n[controller]\nname = "{f}:Gainful"\n[controller.gains]\nk = 2.5\n'
    scn = scenario_from(text)
    ctl = controller_for(scn, scenario_vehicle(scn))
    assert ctl.callback.k == 2.5 and ctl.callback.axes == (1.0, 2.0, 3.0)
    assert ctl.callback.seed == 7
    with pytest.raises(
        InputError, match=r"controller.gains.gamma: unknown gain for mine.py:Gainful"
    ):
        scenario_from(text.replace("k = 2.5", "gamma = 1.0"))


@pytest.mark.parametrize(
    ("ret", "shown"),
    [("(1.0, 2.0)", "(1.0, 2.0)"), ("(0.0, float('nan'), 0.0)", "(0.0, nan, 0.0)"),
     ("'abc'", "'abc'"), ("None", "None")],
)  # fmt: skip
def test_a_wrong_return_stops_the_run_naming_the_controller_and_the_tick(tmp_path, ret, shown):
    f = write(tmp_path, f"""
        def bad(t, state, ref):
            return (0.0, 0.0, 0.0) if t < 0.0105 else {ret}
    """, f"bad{abs(hash(ret))}.py")  # fmt: skip
    res = run(with_overrides(scenario_from(STEPS), controller=f"{f}:bad"))
    assert res.status == "failed"
    assert res.reason == (f"controller {f.name}:bad: returned {shown} at tick 11 (t = 0.0110 s); "
                          "expected 3 torques in N m (roll, pitch, yaw), finite")  # fmt: skip
    assert len(res.trace) == 11  # the ticks before it


def test_an_exception_in_the_callback_stops_the_run_and_the_cli_keeps_the_log(tmp_path):
    f = write(
        tmp_path,
        """
        def boom(t, state, ref):
            if t > 0.2:
                raise ZeroDivisionError("no")
            return (0.0, 0.0, 0.0)
    """,
    )
    r = solo("run", REPO / "scenarios" / "nominal.toml", "--controller", f"{f}:boom",
             "--out", tmp_path / "o")  # fmt: skip
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert "failed (controller mine.py:boom: raised ZeroDivisionError: no at tick 201" in r.stdout
    log = tmp_path / "o" / "nominal_mine.py-boom_seed0.mcap"
    c = solo("check", log)
    assert c.returncode == 0 and "/solo/state 201" in c.stdout


def test_rotor_thrusts_from_the_controller_are_delivered_as_asked(tmp_path):
    f = write(
        tmp_path,
        """
        class Thrusts:
            output = "rotor_thrusts"
            def __call__(self, t, state, ref):
                h = 1.5 * 9.81 / 4
                return (h, h + 0.01, h, h - 0.01)  # roll right on the "+" frame
    """,
    )
    res = run(with_overrides(scenario_from("duration_s = 0.2\n"), controller=f"{f}:Thrusts"))
    assert res.status == "ok"
    tr = res.trace
    np.testing.assert_allclose(tr["rotor_thrust2"] - tr["rotor_thrust4"], 0.02, rtol=1e-12)
    assert tr["thrust"][0] == pytest.approx(1.5 * 9.81)
    assert tr["tau_roll"][0] == pytest.approx(0.205 * 0.02)
    assert tr["roll"][-1] > 0.0  # the right side went down


def test_a_compiled_controller_from_a_file(tmp_path):
    compiled = f"{REPO / 'examples' / 'compiled_pd.py'}:CompiledPD"
    res = run(with_overrides(scenario_from(STEPS), controller=compiled))
    assert res.status == "ok"
    assert math.degrees(res.trace["roll"][-1]) == pytest.approx(5.0, abs=0.05)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (None, "{f}: no such controller file"),
        ("def f(:\n", "{f} line 1: SyntaxError"),
        ("import numpy\nraise RuntimeError('half')\n", "{f} line 2: RuntimeError: half"),
        ("x = 3\n", "{f} has no 'PD'"),
        ("PD = 3\n", "mine.py:PD is a int, not a controller"),
        ("class PD:\n    def __init__(self, k='x'):\n        pass\n",
         "mine.py:PD: parameter 'k' needs a number or a list of numbers as its default"),
    ],
)  # fmt: skip
def test_a_broken_controller_file_is_one_input_error_line(tmp_path, text, message):
    f = tmp_path / "mine.py"
    if text is not None:
        f.write_text(text)
    with pytest.raises(InputError) as e:
        controller_class(f"{f}:PD", "--controller")
    assert str(e.value).startswith("--controller: " + message.format(f=f)), str(e.value)
    assert "\n" not in str(e.value)


def test_module_names_and_entry_points(tmp_path, monkeypatch):
    write(tmp_path, "def ctl(t, s, r):\n    return (0.0, 0.0, 0.0)\n", "userctl.py")
    dist = tmp_path / "userctl-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: userctl\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[solo_sim.controllers]\nmine = userctl:ctl\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert controller_class("userctl:ctl").name == "userctl:ctl"
    assert "mine" in available() and available()["mine"] == "entry point userctl:ctl"
    assert (
        run(with_overrides(scenario_from("duration_s = 0.05\n"), controller="mine")).status == "ok"
    )
    with pytest.raises(InputError, match=r"cannot import 'nosuchpkg.mod': ModuleNotFoundError"):
        controller_class("nosuchpkg.mod:X")


def test_a_scenario_names_its_controller_file_relative_to_itself(tmp_path):
    sub = tmp_path / "study"
    sub.mkdir()
    write(sub, "def c(t, s, r):\n    return (0.0, 0.0, 0.0)\n", "here.py")
    scn_file = sub / "s.toml"
    scn_file.write_text('duration_s = 0.05\n[controller]\nname = "here.py:c"\n')
    from solo_sim.scenario import load_scenario

    scn = load_scenario(scn_file)
    assert scn.controller.name == f"{(sub / 'here.py').resolve()}:c"


def test_sweeps_and_compare_take_controller_files(tmp_path):
    from solo_sim.paper.compare import compare
    from solo_sim.sweep import run_sweep

    sweep = tmp_path / "s.toml"
    base = REPO / "scenarios" / "nominal.toml"
    sweep.write_text(f'base = "{base}"\ncontrollers = ["atsmc", "{PD}"]\n'
                     '[grid]\n"duration_s" = [0.5]\n')  # fmt: skip
    _, counts = run_sweep(sweep, tmp_path / "sw", workers=2)  # forked workers load the file
    assert counts == {"ok": 2}
    report, failed = compare([REPO / "scenarios" / "nominal.toml"], ["atsmc", PD], tmp_path / "c",
                             duration_s=2.5, progress=lambda _: None)  # fmt: skip
    assert "| nominal | pd_controller.py:PD | ok |" in report.read_text()
    # The solo-plant section counts too: the plain PD does not hold its disturbance scenario.
    assert len(failed) == 1 and failed[0].startswith(
        "disturbance with pd_controller.py:PD on the solo plant: diverged (roll or pitch left the "
        "paper's envelope A.4 (|angle| > 90 deg) at t = "
    ), failed


def test_the_controllers_command_lists_builtins_and_describes_files():
    r = solo("controllers", PD)
    assert r.returncode == 0
    for name in ("atsmc", "smc", "atsm", "aqcsm", "pid"):
        assert f"\n{name}  (compiled" in "\n" + r.stdout
    assert "pd_controller.py:PD  (Python callback" in r.stdout
    assert "gains.kp = (36.0, 36.0, 16.0)" in r.stdout


def test_a_callback_logs_like_any_controller(tmp_path):
    out = run_scenario(with_overrides(scenario_from(STEPS), controller=PD), tmp_path)
    assert out.log_path.name == "t_pd_controller.py-PD_seed0.mcap"
    assert out.metrics["axes"]["roll"]["settling_time_s"] is not None
    assert dataclasses.asdict(controller_class(PD).default_gains())["kd"] == (12.0, 12.0, 8.0)


def test_replay_and_dask_workers_take_controller_files(tmp_path):
    from distributed import LocalCluster

    from solo_sim.sweep import run_sweep
    from solo_sim.validation.flightlog import default_log_path
    from solo_sim.validation.replay import replay

    rp = replay(default_log_path(), "150:155", [PD], "ideal", progress=lambda _: None)
    assert rp.status[PD] == "ok" and rp.rms[PD]["roll"] < 5.0
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'base = "{REPO / "scenarios" / "nominal.toml"}"\ncontrollers = ["{PD}"]\n'
                     '[grid]\n"duration_s" = [0.3]\n"seed" = [1, 2]\n')  # fmt: skip
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:  # fmt: skip
        _, counts = run_sweep(sweep, tmp_path / "dask", scheduler=cluster.scheduler_address)
    assert counts == {"ok": 2}  # the worker process imported the file itself


RAISING = """
class Boom:
    def __init__(self, kp=1.0):
        raise RuntimeError("no calibration table")
    def __call__(self, t, state, ref):
        return (0.0, 0.0, 0.0)

class BadReset:
    def reset(self, seed):
        raise ValueError(f"cannot seed {seed}")
    def __call__(self, t, state, ref):
        return (0.0, 0.0, 0.0)

class Picky:
    def __init__(self, kp=1.0):
        if kp <= 0.0:
            raise ValueError(f"kp must be positive, got {kp}")
    def __call__(self, t, state, ref):
        return (0.0, 0.0, 0.0)

class PickyDefault(Picky):
    def __init__(self, kp=-1.0):
        super().__init__(kp)
"""


@pytest.mark.parametrize(
    ("controller", "gains", "code", "message"),
    [
        ("Boom", "", 1, "controller mine.py:Boom: __init__ raised RuntimeError: no calibration "
                        "table (mine.py line 4)"),
        ("BadReset", "", 1, "controller mine.py:BadReset: reset(5) raised ValueError: cannot seed "
                            "5 (mine.py line 10)"),
        # A ValueError refusing gains the user wrote is the user's input; one refusing the
        # controller's own defaults is the controller's failure.
        ("Picky", "kp = -2.0", 2, "{scn}: controller.gains: mine.py:Picky refused them: "
                                  "ValueError: kp must be positive, got -2.0 (mine.py line 17)"),
        ("PickyDefault", "", 1, "controller mine.py:PickyDefault: __init__ raised ValueError: kp "
                                "must be positive, got -1.0 (mine.py line 17)"),
    ],
)  # fmt: skip
def test_a_controller_that_raises_before_flying_is_one_line_and_leaves_no_out_folder(
    tmp_path, controller, gains, code, message
):
    write(tmp_path, RAISING)
    scn = tmp_path / "s.toml"
    scn.write_text(f'duration_s = 0.1\nseed = 5\n[controller]\nname = "mine.py:{controller}"\n'
                   f"[controller.gains]\n{gains}\n")  # fmt: skip
    kept = tmp_path / "kept"  # a folder that was there: kept, and still empty
    kept.mkdir()
    r = solo("run", scn, "--out", kept / "new" / "deeper")
    assert (r.returncode, r.stderr) == (code, f"solo-sim: error: {message.format(scn=scn)}\n")
    assert r.stdout == ""
    assert list(kept.iterdir()) == []


def test_a_controller_file_that_raises_on_import_is_input(tmp_path):
    f = write(tmp_path, "import math\nraise ImportError('no module named foo')\n")
    r = solo("run", "nominal", "--controller", f"{f}:PD", "--out", tmp_path / "o")
    assert r.returncode == 2 and not (tmp_path / "o").exists()
    assert (
        r.stderr == f"solo-sim: error: --controller: {f} line 2: ImportError: no module named foo\n"
    )
