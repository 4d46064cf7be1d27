"""What a newcomer meets first: --version, --help, bundled scenarios by name, typos, warnings."""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import solo_sim
from solo_sim.cli import BUILTIN_CONTROLLERS, resolve_file
from solo_sim.controllers.base import gain_text
from solo_sim.errors import ScenarioError
from solo_sim.resources import scenarios_dir
from solo_sim.scenario import late_steps, late_steps_warning, parse_scenario

from .test_cli import _one_line_error, solo

BUNDLED = "disturbance, nominal, parametric"
WARNING = "solo-sim: warning: "


def _heavy_modules_after(argv: list[str]) -> list[str]:
    """The heavy modules ``solo-sim ARGV`` imports (it exits through argparse)."""
    code = (
        "import json, sys\n"
        "from solo_sim.cli import main\n"
        "try:\n"
        f"    main({argv!r})\n"
        "except SystemExit as e:\n"
        "    assert e.code == 0, e.code\n"
        "heavy = {m.split('.')[0] for m in sys.modules} & {'mujoco', 'numba', 'matplotlib'}\n"
        "print(json.dumps(sorted(heavy)))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_version_prints_the_package_version_without_loading_mujoco():
    r = solo("--version")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"solo-sim {solo_sim.__version__}"
    assert _heavy_modules_after(["--version"]) == []


def test_builtin_controller_names_in_help_are_the_registry():
    from solo_sim.controllers import REGISTRY

    assert BUILTIN_CONTROLLERS == tuple(REGISTRY)


def test_run_help_lists_controllers_forms_and_bundled_scenarios_quickly():
    r = solo("run", "--help")
    assert r.returncode == 0, r.stderr
    text = " ".join(r.stdout.split())  # argparse wraps lines
    assert ", ".join(BUILTIN_CONTROLLERS) in text
    assert "FILE.py:NAME" in text and "package.module:NAME" in text
    assert f"({BUNDLED})" in text
    assert _heavy_modules_after(["run", "--help"]) == []


def test_a_bundled_scenario_runs_by_name_from_any_folder(tmp_path):
    r = solo("run", "nominal", "--duration", "0.1", "--out", "o", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "o" / "nominal_atsmc_seed0.mcap").is_file()
    assert r.stdout.startswith("nominal with")


def test_an_unknown_name_lists_the_bundled_scenarios(tmp_path):
    r = solo("run", "nomnal", "--out", "o", cwd=tmp_path)
    _one_line_error(
        r, f"nomnal: no such scenario file, nor a bundled scenario (bundled: {BUNDLED})"
    )
    assert r.stderr.strip().endswith("did you mean 'nominal'?")
    # A sweep file is bundled too, but it is not a scenario.
    _one_line_error(solo("run", "sweep_payload", cwd=tmp_path), "sweep_payload: no such scenario")
    _one_line_error(
        solo("sweep", "nosuch", "--out", "s", cwd=tmp_path),
        "nosuch: no such sweep file, nor a bundled sweep (bundled: sweep_payload)",
    )
    # A path (a folder or a .toml suffix) is never looked up among the bundled files.
    _one_line_error(
        solo("run", "nominal.toml", cwd=tmp_path), "nominal.toml: no such scenario file"
    )
    _one_line_error(solo("run", "sub/nominal", cwd=tmp_path), "sub/nominal: no such scenario file")
    assert not (tmp_path / "o").exists() and not (tmp_path / "s").exists()


def test_a_file_in_the_folder_wins_over_a_bundled_name(tmp_path):
    (tmp_path / "nominal").write_text("bogus = 1\n")
    _one_line_error(solo("run", "nominal", cwd=tmp_path), "nominal: bogus: unknown key")


def test_resolve_file_finds_bundled_sweeps_and_keeps_paths():
    assert resolve_file("sweep_payload", "sweep") == scenarios_dir() / "sweep_payload.toml"
    assert resolve_file("nominal") == scenarios_dir() / "nominal.toml"
    assert resolve_file("mine.toml") == Path("mine.toml")
    with pytest.raises(ScenarioError, match=r"bundled: sweep_payload\)"):
        resolve_file("nominal", "sweep")


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("durattion_s = 1\n", "durattion_s: unknown key (did you mean 'duration_s'?)"),
        ("[sim]\nphsyics_rate_hz = 1000\n", "sim.phsyics_rate_hz: unknown key (did you mean "
         "'physics_rate_hz'?)"),
        ("[refrence]\nroll_deg = []\n", "refrence: unknown key (did you mean 'reference'?)"),
        ("[plant]\nmotor_time_constnt_s = 0.01\n", "plant.motor_time_constnt_s: unknown key "
         "(did you mean 'motor_time_constant_s'?)"),
        ("bogus = 2\n", "bogus: unknown key"),  # nothing close: no suggestion
    ],
)  # fmt: skip
def test_a_mistyped_key_gets_a_did_you_mean(content, message):
    with pytest.raises(ScenarioError) as exc:
        parse_scenario(content, "f.toml")
    assert str(exc.value) == f"f.toml: {message}"


def test_a_mistyped_key_on_the_command_line(tmp_path):
    f = tmp_path / "typo.toml"
    f.write_text("durattion_s = 1\n")
    r = solo("run", f, "--out", tmp_path / "o")
    _one_line_error(r, f"{f}: durattion_s: unknown key")
    assert r.stderr.strip().endswith("(did you mean 'duration_s'?)")


SHORT = "duration_s = 0.2\n[reference]\nroll_deg = [[0.1, 5.0]]\n"


def test_a_byte_order_mark_is_accepted(tmp_path):
    f = tmp_path / "bom.toml"
    f.write_bytes(b"\xef\xbb\xbf" + SHORT.encode())
    r = solo("run", f, "--out", tmp_path / "o")
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""  # every step is flown: no warning
    assert (tmp_path / "o" / "bom_atsmc_seed0.mcap").is_file()
    assert parse_scenario("\ufeff" + SHORT, "s").duration_s == 0.2


def test_late_steps_are_those_at_or_after_the_end():
    scn = parse_scenario(
        "duration_s = 1.0\n[reference]\nroll_deg = [[0.5, -10.0], [1.0, 5.0]]\n"
        "yaw_deg = [[3.0, 45.0]]\n",
        "s.toml",
    )
    assert late_steps(scn) == ["roll 5 deg at 1 s", "yaw 45 deg at 3 s"]
    assert late_steps_warning(scn) == (
        "s.toml: reference: the run ends at 1 s, so these steps are never flown: "
        "roll 5 deg at 1 s, yaw 45 deg at 3 s"
    )
    assert late_steps(parse_scenario(SHORT, "s")) == []
    assert late_steps_warning(parse_scenario(SHORT, "s")) is None


def _warnings(stderr: str) -> list[str]:
    lines = stderr.strip().splitlines()
    assert all(line.startswith(WARNING) for line in lines), stderr
    return [line.removeprefix(WARNING) for line in lines]


def test_run_warns_of_a_step_after_the_end(tmp_path):
    f = tmp_path / "late.toml"
    f.write_text("duration_s = 0.2\n[reference]\nroll_deg = [[0.1, 5.0], [0.3, -5.0]]\n")
    r = solo("run", f, "--out", tmp_path / "o")
    assert r.returncode == 0, r.stderr
    assert _warnings(r.stderr) == [
        f"{f}: reference: the run ends at 0.2 s, so this step is never flown: roll -5 deg at 0.3 s"
    ]
    r = solo("run", "nominal", "--duration", "0.6", "--out", "o", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    (line,) = _warnings(r.stderr)
    assert line.endswith("never flown: pitch 10 deg at 1 s, yaw 45 deg at 2 s"), line
    assert "metrics:" in r.stdout  # the run went on


def test_compare_warns_when_duration_cuts_off_steps_and_takes_bundled_names(tmp_path):
    r = solo("compare", "nominal", "disturbance", "--controllers", "atsmc", "--duration", "0.6",
             "--plant", "solo", "--out", "c", cwd=tmp_path)  # fmt: skip
    assert r.returncode == 0, r.stderr
    lines = _warnings(r.stderr)
    assert [line.split(": reference: ")[0] for line in lines] == [
        str(scenarios_dir() / "nominal.toml"),
        str(scenarios_dir() / "disturbance.toml"),
    ]
    assert all(line.endswith("pitch 10 deg at 1 s, yaw 45 deg at 2 s") for line in lines)
    assert (tmp_path / "c" / "compare.md").is_file()


def test_the_controllers_command_prints_the_pid_gains_as_the_log_holds_them():
    r = solo("controllers")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert "    gains.rate_p = (0.1288, 0.168, 0.66)" in lines
    assert "    gains.rate_i = (0.1288, 0.168, 0.066)" in lines
    assert "    gains.rate_d = (0.0072, 0.008, 0.0)" in lines
    assert "    gains.rate_filt_hz = (40.0, 40.0, 7.6)" in lines
    # No float32 widened to float64 printed with float64's digits (torque_full_scale_n_m is
    # l F_max, a float64 product: its repr is already its shortest decimal).
    float32_lines = [ln for ln in lines if "torque_full_scale_n_m" not in ln]
    assert not [ln for ln in float32_lines if re.search(r"\d\.\d*(0000|9999)\d", ln)]


@given(
    st.floats(allow_nan=False, allow_infinity=False)
    | st.floats(width=32, allow_nan=False).map(float)
)
def test_a_gain_prints_as_the_shortest_decimal_that_reads_back_as_it(value):
    text = gain_text(value)
    widened = abs(value) <= float(np.finfo(np.float32).max) and float(np.float32(value)) == value
    if widened:  # a float32 widened to float64: read back at float32 precision
        assert np.float32(float(text)) == np.float32(value)
        assert len(text) <= min(len(str(np.float32(value))), len(repr(value)))
    else:
        assert text == repr(value) and float(text) == value


def test_a_nan_gain_prints_as_nan():
    # NaN reads back as NaN, never equal to itself: the round-trip above cannot hold for it.
    assert gain_text(float("nan")) == "nan" and gain_text((float("nan"), 0.5)) == "(nan, 0.5)"
