"""The fit and held-out windows found from a log's own records (calibration/segments.py)."""

from pathlib import Path

import pytest

from solo_sim.calibration import segments as seg
from solo_sim.errors import InputError
from solo_sim.validation.flightlog import default_log_path, read_events

LOG = default_log_path()
SITL_LOG = Path(__file__).parents[1] / "data" / "sitl-solo" / "solo_sitl_seed22.bin"


def test_copter_33s_untimed_events_take_the_time_of_the_record_before_them():
    events = dict((i, t) for t, i in read_events(LOG))
    # data/solo-flight/README.md's timeline: armed at 72.6 s, take-off from 83.1 s.
    assert events[seg.ARMED] == pytest.approx(72.6, abs=0.1)
    assert 82.5 < events[seg.NOT_LANDED] < 83.2


def test_the_solo_log_is_airborne_from_take_off_to_the_ground_strike():
    t_up, t_end, why = seg.airborne(LOG)
    assert 82.5 < t_up < 83.2
    assert why == "ground strike" and 239.09 <= t_end < 239.2  # the README's strike at 239.09 s


def test_the_rule_on_the_solo_log_holds_out_the_last_third_of_its_loiter_and_fits_acro():
    s = seg.split(LOG)
    assert [x.mode for x in s.stretches] == ["LOITER", "ACRO"]
    loiter, acro = s.stretches
    assert loiter.start_s == pytest.approx(s.airborne_s[0] + seg.SETTLE_S)
    assert loiter.end_s == pytest.approx(217.2 - seg.EDGE_S, abs=0.05)  # ACRO from 217.2 s
    assert acro.ends == "ground strike" and acro.start_s == pytest.approx(217.2 + seg.EDGE_S,
                                                                          abs=0.05)  # fmt: skip
    # Of each, two thirds fitted, the last third held out, nothing of it in any fit window.
    for stretch, fit, held in ((loiter, s.hover, s.holdout[0]),
                               (acro, s.excitation[0], s.holdout[1])):  # fmt: skip
        assert fit[0] == stretch.start_s and held[1] == stretch.end_s and fit[1] == held[0]
        assert held[1] - held[0] == pytest.approx(stretch.length_s / 3, abs=0.01)
    assert len(s.excitation) == 1 and len(s.holdout) == 2
    w = s.windows()
    assert w.holdout == s.holdout and w.validation is None
    assert all(hi <= a or lo >= b for lo, hi in w.fit for a, b in s.holdout)
    text = "\n".join(s.lines())
    assert "held out" in text and "ground strike" in text


def test_the_rule_on_a_sitl_log_fits_each_acro_burst_and_leaves_the_landing_out():
    s = seg.split(SITL_LOG)
    modes = [x.mode for x in s.stretches]
    assert modes.count("ACRO") == 3 and "LAND" in modes
    land = next(x for x in s.stretches if x.mode == "LAND")
    assert land.ends == "landed"
    assert (land.start_s, land.end_s) not in s.windows().fit
    assert land.start_s >= max(hi for _, hi in s.holdout)
    assert len(s.excitation) == 3 and all(hi - lo >= 2 * seg.MIN_S / 3 for lo, hi in s.excitation)
    assert len(s.holdout) == 4  # the Loiter's last third and each burst's


@pytest.mark.parametrize(
    ("size", "message"),
    [(700_000, "never armed"),
     (800_000, "no airborne data"),
     (1_500_000, "the rule finds no excitation stretch (ACRO, AUTOTUNE, DRIFT")],
)  # fmt: skip
def test_a_log_the_rule_cannot_use_is_one_line_naming_what_it_lacks(tmp_path, size, message):
    """The real log cut short: before arming, between arming and take-off, in its Loiter."""
    cut = tmp_path / "cut.bin"
    cut.write_bytes(LOG.read_bytes()[:size])
    with pytest.raises(InputError) as e:
        seg.split(cut)
    assert message in str(e.value) and str(cut) in str(e.value) and "\n" not in str(e.value)


def test_windows_given_by_hand_are_checked():
    assert seg.parse_windows("86:150,217.2:239", "--fit") == ((86.0, 150.0), (217.2, 239.0))
    for bad, why in (("86-150", "is not START:END"), ("150:86", "need 0 <= START < END"),
                     ("nan:3", "need 0 <= START < END")):  # fmt: skip
        with pytest.raises(InputError, match=why):
            seg.parse_windows(bad, "--holdout")


@pytest.mark.parametrize(
    ("params", "frame"),
    [({"FRAME": 1.0}, "x"), ({"FRAME": 0.0}, "plus"),
     ({"FRAME_CLASS": 1.0, "FRAME_TYPE": 1.0}, "x"),
     ({"FRAME_CLASS": 1.0, "FRAME_TYPE": 0.0}, "plus")],
)  # fmt: skip
def test_the_frame_is_read_from_either_generations_parameters(params, frame):
    from solo_sim.calibration.frame import frame_of

    assert frame_of(params, "f.bin") == frame


@pytest.mark.parametrize(
    ("params", "message"),
    [({"FRAME_CLASS": 2.0, "FRAME_TYPE": 1.0}, "f.bin: FRAME_CLASS 2 (hexa) is not a quad"),
     ({"FRAME_CLASS": 1.0, "FRAME_TYPE": 3.0}, "f.bin: FRAME_TYPE 3 (H) is not supported"),
     ({"FRAME": 10.0}, "f.bin: FRAME 10 (Y6B) is not supported"),
     ({}, "f.bin: no FRAME_CLASS/FRAME_TYPE or FRAME parameter")],
)  # fmt: skip
def test_an_airframe_calibrate_cannot_model_is_named_with_what_it_supports(params, message):
    from solo_sim.calibration.frame import SUPPORTED, frame_of

    with pytest.raises(InputError) as e:
        frame_of(params, "f.bin")
    assert str(e.value).startswith(message)
    assert (SUPPORTED in str(e.value)) == bool(params)


def test_the_bundled_logs_are_quad_x():
    from solo_sim.calibration.frame import frame_of
    from solo_sim.validation.flightlog import read_params

    assert frame_of(read_params(LOG), LOG) == "x"
    assert frame_of(read_params(SITL_LOG), SITL_LOG) == "x"


def test_calibrating_the_solo_log_writes_its_twin_folder(tmp_path):
    """The 3.3 path writes the same folder as the 4.x one: its vehicle.toml flies the log's
    calibration on Table 1's airframe, and its arducopter.parm is the shipped solo.parm's."""
    from solo_sim.calibration import calibrate
    from solo_sim.resources import resolve_file
    from solo_sim.scenario import load_scenario
    from solo_sim.sitl.params import SOLO_PARM
    from solo_sim.vehicle_file import load_vehicle, with_vehicle

    calibrate(LOG, tmp_path, progress=lambda _: None)
    vf = load_vehicle(tmp_path / "vehicle.toml")
    scn = with_vehicle(load_scenario(resolve_file("nominal")), vf)
    assert scn.plant.calibration == str((tmp_path / "calibration.toml").resolve())
    assert scn.plant.frame == "x" and scn.vehicle.mass_kg == 1.5

    def body(text: str) -> list[str]:
        return [ln for ln in text.splitlines() if not ln.startswith("#")]

    assert body(vf.arducopter_params.read_text()) == body(SOLO_PARM.read_text())
