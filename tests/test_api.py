"""The Python API: every form of scenario validated like a file, results named like the log."""

import json
import math
import re
import subprocess
import sys
import tomllib

import numpy as np
import pytest

import solo_sim
from solo_sim.scenario import Scenario, SimConfig

from .conftest import REPO

NOMINAL = REPO / "scenarios" / "nominal.toml"


def test_simulate_takes_a_name_a_path_text_and_a_dict_and_gives_the_same_run():
    text = NOMINAL.read_text()
    runs = [
        solo_sim.simulate(form, duration_s=1.0)
        for form in ("nominal", NOMINAL, str(NOMINAL), text, solo_sim.api.scenario_text(NOMINAL))
    ]
    for r in runs[1:]:
        np.testing.assert_array_equal(r["roll"], runs[0]["roll"])
    r = runs[0]
    assert r.status == "ok" and r.reason is None
    assert r.t[-1] == pytest.approx(1.0 - 1e-3)
    assert r["tau_roll"].shape == r.t.shape
    assert r.metrics["axes"]["roll"]["step_time_s"] == 0.5


@pytest.mark.parametrize(
    ("form", "message"),
    [
        ("duration_s = -1\n", "<string>: duration_s: must be > 0 and <= 1000, got -1"),
        ({"duration_s": "long"}, "<dict>: duration_s: expected a number, got 'long'"),
        ({"bogus": 1}, "<dict>: bogus: unknown key"),
        ("no_such_scenario", "no_such_scenario: no such scenario file, nor a bundled scenario"),
        (3.5, "scenario: expected a name, a path, TOML text, a dict or a Scenario; got float"),
    ],
)
def test_every_form_is_validated_like_a_file(form, message):
    with pytest.raises(solo_sim.InputError) as e:
        solo_sim.simulate(form)
    assert str(e.value).startswith(message) and "\n" not in str(e.value)


def test_a_scenario_built_in_code_is_validated_on_construction():
    with pytest.raises(solo_sim.InputError, match=r"sim.control_rate_hz: 300 Hz does not divide"):
        SimConfig(1000, 300)
    with pytest.raises(solo_sim.InputError, match=r"code: duration_s: must be > 0"):
        Scenario(name="x", source="code", text="", duration_s=-1.0)
    with pytest.raises(solo_sim.InputError, match=r"code: duration_s: 0.0005 s is not a whole"):
        Scenario(name="x", source="code", text="", duration_s=0.0005)


def test_a_callable_is_a_controller_and_its_errors_name_it():
    def hold(t, state, ref):
        return (-0.05 * state.p, -0.05 * state.q, -0.05 * state.r)

    r = solo_sim.simulate("nominal", controller=hold, duration_s=0.2)
    assert r.status == "ok" and r.scenario.controller.name == "python:hold"
    bad = solo_sim.simulate("nominal", controller=lambda t, s, ref: "x", duration_s=0.2)
    assert bad.status == "failed" and "returned 'x' at tick 0" in bad.reason
    with pytest.raises(solo_sim.InputError, match="simulate: unknown override 'speed'"):
        solo_sim.simulate("nominal", speed=2)


def test_a_callback_logs_under_the_name_it_was_given_and_keeps_it(tmp_path):
    def readable_pd(t, state, ref):
        return (-0.05 * state.p, -0.05 * state.q, -0.05 * state.r)

    def another(t, state, ref):
        return (0.0, 0.0, 0.0)

    another.__name__ = "readable_pd"  # a different callback of the same name
    for ctl in (readable_pd, readable_pd, another):
        r = solo_sim.simulate("nominal", controller=ctl, duration_s=0.1, out_dir=tmp_path)
        assert r.status == "ok"
    assert solo_sim.api.controller_name(readable_pd) == "python:readable_pd"
    assert solo_sim.api.controller_name(another) == "python:readable_pd#2"
    logs = sorted(p.name for p in tmp_path.glob("*.mcap"))
    assert logs == ["nominal_readable_pd-2_seed0.mcap", "nominal_readable_pd_seed0.mcap"]
    meta = json.loads((tmp_path / "metrics.json").read_text(encoding="utf-8"))
    assert meta["log"] == "nominal_readable_pd-2_seed0.mcap"
    r = solo_sim.simulate("nominal", controller=lambda t, s, ref: (0, 0, 0), duration_s=0.1,
                          out_dir=tmp_path / "lambda")  # fmt: skip
    (log,) = (tmp_path / "lambda").glob("*.mcap")
    assert re.fullmatch(r"nominal_lambda(-\d+)?_seed0\.mcap", log.name), log.name


def test_results_go_to_pandas_and_to_an_mcap_that_checks(tmp_path):
    from solo_sim.logging.check import check

    r = solo_sim.simulate("nominal", controller="atsmc", duration_s=0.5, plant="solo")
    df = r.to_pandas()
    assert list(df.columns) == [c for c in r.columns if c != "t_s"]
    assert df["roll"].iloc[-1] == r["roll"][-1]
    path = r.write_mcap(tmp_path / "x.mcap")
    rep = check(path)
    assert rep.ok and rep.messages["/solo/imu"] == 500 and rep.messages["/solo/state"] == 500


def test_to_pandas_without_pandas_names_the_extra_in_one_line():
    # A real failed import: None in sys.modules makes `import pandas` raise ImportError.
    code = (
        "import sys\n"
        "sys.modules['pandas'] = None\n"
        "import solo_sim\n"
        "r = solo_sim.simulate('nominal', duration_s=0.1)\n"
        "try:\n"
        "    r.to_pandas()\n"
        "except solo_sim.InputError as e:\n"
        "    print(e)\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout == (
        "to_pandas: needs pandas, the optional extra 'pandas': pip install -e '.[pandas]' "
        "(or pip install pandas)\n"
    )
    extras = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    assert extras["project"]["optional-dependencies"]["pandas"] == ["pandas>=2.0"]


def test_batch_and_sweeps_are_reachable_from_the_package():
    scn = solo_sim.load("nominal")
    batch = solo_sim.run_batch(scn.__class__(**{**scn.__dict__, "duration_s": 0.1}), [1, 2])
    assert batch.status == ["ok", "ok"]
    assert callable(solo_sim.run_sweep)
    assert math.isclose(solo_sim.State(*range(9)).yaw_rate, 8)


def test_every_exception_solo_sim_raises_is_reachable_from_errors_and_the_package():
    import importlib
    import pkgutil

    import solo_sim
    from solo_sim import errors

    for m in pkgutil.walk_packages(solo_sim.__path__, "solo_sim."):
        importlib.import_module(m.name)

    def subclasses(cls):
        for sub in cls.__subclasses__():
            yield sub
            yield from subclasses(sub)

    defined = {c for c in subclasses(errors.SoloSimError) if c.__module__.startswith("solo_sim.")}
    assert len(defined) >= 12
    for cls in defined:
        assert getattr(errors, cls.__name__) is cls, cls
        assert getattr(solo_sim, cls.__name__) is cls, cls
        assert cls.__name__ in solo_sim.__all__


@pytest.mark.parametrize(
    ("overrides", "message"),
    [({"duration_s": "1"}, "duration_s: expected a number, got '1'"),
     ({"duration_s": True}, "duration_s: expected a number, got True"),
     ({"duration_s": float("nan")}, "duration_s: must be finite, got nan"),
     ({"duration_s": -1.0}, "duration_s: must be > 0 and <= 1000, got -1"),
     ({"duration_s": 0.0005}, f"{NOMINAL}: duration_s: 0.0005 s is not a whole number of control "
                              "periods (1/1000 s)"),
     ({"seed": "abc"}, "seed: expected an integer, got 'abc'"),
     ({"seed": 1.5}, "seed: expected an integer, got 1.5"),
     ({"seed": -1}, "seed: must be between 0 and 2^63 - 1, got -1"),
     ({"plant": "moon"}, "plant: must be one of paper, solo; got 'moon'"),
     ({"plant": 3}, "plant: must be one of paper, solo; got 3"),
     ({"controller": "nope"}, "controller: unknown controller 'nope' (known: aqcsm, atsm, atsmc, "
                              "pid, smc; or FILE.py:NAME, package.module:NAME)"),
     ({"out_dir": 3}, "out_dir: expected a path (str or pathlib.Path), got 3")],
)  # fmt: skip
def test_bad_arguments_are_input_errors_named_as_the_api_spells_them(overrides, message, tmp_path):
    with pytest.raises(solo_sim.InputError) as e:
        solo_sim.simulate(NOMINAL, **{"out_dir": tmp_path / "out", **overrides})
    assert str(e.value) == message
    assert not (tmp_path / "out").exists()  # refused before any output


def test_numpy_scalars_are_numbers_and_seeds():
    a = solo_sim.simulate("nominal", duration_s=np.float32(0.25), seed=np.int64(3))
    b = solo_sim.simulate("nominal", duration_s=0.25, seed=3)
    assert type(a.scenario.seed) is int and type(a.scenario.duration_s) is float
    np.testing.assert_array_equal(a["roll"], b["roll"])


@pytest.mark.parametrize(
    ("args", "message"),
    [(("nominal", [0, 1]), "scn: expected a Scenario (solo_sim.load), got 'nominal'"),
     ((None, 3), "seeds: expected a list of integers, got 3"),
     ((None, [0, "x"]), "seeds[1]: expected an integer, got 'x'"),
     ((None, [0, -2]), "seeds[1]: must be between 0 and 2^63 - 1, got -2"),
     ((None, [0], 0), "threads: expected an integer >= 1, got 0"),
     ((None, [0], "2"), "threads: expected an integer >= 1, got '2'")],
)  # fmt: skip
def test_run_batch_checks_its_arguments(args, message):
    scn = solo_sim.load("nominal")
    with pytest.raises(solo_sim.InputError) as e:
        solo_sim.run_batch(*(scn if a is None else a for a in args))
    assert str(e.value) == message


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"workers": 0}, "workers: expected an integer >= 1, got 0"),
     ({"workers": "2"}, "workers: expected an integer >= 1, got '2'"),
     ({"workers": 2000}, "workers: must be between 1 and 1024, got 2000"),
     ({"out_dir": 7}, "out_dir: expected a path (str or pathlib.Path), got 7"),
     ({"scheduler": 5}, "scheduler: expected an address (tcp://HOST:PORT), got 5")],
)  # fmt: skip
def test_run_sweep_names_its_arguments_as_python_spells_them(tmp_path, kwargs, message):
    out = tmp_path / "out"
    with pytest.raises(solo_sim.InputError) as e:
        solo_sim.run_sweep(REPO / "scenarios" / "sweep_payload.toml", **{"out_dir": out, **kwargs})
    assert str(e.value) == message
    assert not out.exists()


def test_run_sweep_says_resume_as_python_spells_it(tmp_path):
    (tmp_path / "results.jsonl").write_text("")
    with pytest.raises(solo_sim.InputError) as e:
        solo_sim.run_sweep(REPO / "scenarios" / "sweep_payload.toml", tmp_path)
    assert str(e.value) == (f"out_dir: {tmp_path} already holds a sweep (results.jsonl); pass "
                            "resume=True to finish it, or choose another folder")  # fmt: skip
