"""The Foxglove layout foxglove/solo-sim.json refers only to topics and fields that logs have.

Every topic named anywhere in the layout (Plot message paths, 3D panel topics, the Image panel's
topic) must be one of the log's topics, every field of a Plot path must exist in that topic's
schema, and the layout must show what it is meant to: the vehicle followed in 3D, the follow
camera, attitude against reference, torques, sliding variables, adaptive gains, rotor thrusts.
"""

import json
import re
from collections.abc import Iterator
from typing import Any

import pytest

from solo_sim.logging.mcap_log import TOPICS
from solo_sim.logging.schemas import (
    CONTROL_FIELDS,
    CONTROL_REPEATED,
    ESTIMATE_FIELDS,
    IMU_FIELDS,
    SITL_FIELDS,
    SITL_REPEATED,
    STATE_FIELDS,
    WIND_FIELDS,
)

from .conftest import REPO

LAYOUT = REPO / "foxglove" / "solo-sim.json"
SITL_LAYOUT = REPO / "foxglove" / "solo-sim-sitl.json"
# Fields a Plot path may name after each topic, and which of them are repeated (indexable).
PLOTTABLE = {
    "/solo/state": set(STATE_FIELDS),
    "/solo/control": set(CONTROL_FIELDS) | set(CONTROL_REPEATED),
    "/solo/imu": set(IMU_FIELDS),
    "/solo/estimate": set(ESTIMATE_FIELDS),
    "/solo/wind": set(WIND_FIELDS),
    "/sitl/pwm": set(SITL_FIELDS) | set(SITL_REPEATED),
}
REPEATED = {"/solo/control": set(CONTROL_REPEATED), "/sitl/pwm": set(SITL_REPEATED)}
# rotor_thrust, rotor_cmd and rotor_pwm_us carry one value per rotor (docs/reference.md, the log);
# /sitl/pwm.pwm_us one per servo channel ArduPilot sent (16).
ROTORS = 4
LENGTHS = {"/solo/control": ROTORS, "/sitl/pwm": 16}
FRAMES = {"world", "base_link"}  # /tf: world -> base_link; /scene entities use both
# A message path: topic, then .field or .field[index] segments (Foxglove message path syntax).
_PATH = re.compile(r"(?P<topic>/[A-Za-z0-9_/]+)(?P<rest>(\.[A-Za-z_]\w*(\[-?\d+\])?)*)")
_SEGMENT = re.compile(r"\.(?P<field>[A-Za-z_]\w*)(\[(?P<index>-?\d+)\])?")


@pytest.fixture(scope="module", params=[LAYOUT, SITL_LAYOUT], ids=lambda p: p.name)
def any_layout(request) -> dict[str, Any]:
    return json.loads(request.param.read_text())


@pytest.fixture(scope="module")
def layout() -> dict[str, Any]:
    return json.loads(LAYOUT.read_text())


def _panel_type(panel_id: str) -> str:
    return panel_id.split("!", 1)[0]


def _leaves(node: Any) -> Iterator[str]:
    if isinstance(node, str):
        yield node
    else:
        yield from _leaves(node["first"])
        yield from _leaves(node["second"])


def _strings(value: Any) -> Iterator[str]:
    """Every string in a JSON value, dictionary keys included."""
    if isinstance(value, str):
        yield value
    elif isinstance(value, dict):
        for k, v in value.items():
            yield k
            yield from _strings(v)
    elif isinstance(value, list):
        for v in value:
            yield from _strings(v)


def _parse(path: str) -> tuple[str, list[tuple[str, int | None]]]:
    m = _PATH.fullmatch(path)
    assert m is not None, f"not a plain message path: {path!r}"
    segments = [
        (s["field"], None if s["index"] is None else int(s["index"]))
        for s in _SEGMENT.finditer(m["rest"])
    ]
    return m["topic"], segments


def _plot_paths(layout: dict[str, Any]) -> list[str]:
    return [
        p["value"]
        for pid, cfg in layout["configById"].items()
        if _panel_type(pid) == "Plot"
        for p in cfg["paths"]
    ]


def _referenced_topics(layout: dict[str, Any]) -> set[str]:
    topics = {_parse(p)[0] for p in _plot_paths(layout)}
    for pid, cfg in layout["configById"].items():
        if _panel_type(pid) in ("3D", "Image"):
            topics |= set(cfg.get("topics", {}))
            image = cfg.get("imageMode", {})
            topics |= {image[k] for k in ("imageTopic", "calibrationTopic") if image.get(k)}
    return topics


def test_layout_is_a_foxglove_layout_document(any_layout):
    layout = any_layout
    assert {"configById", "layout", "globalVariables", "userNodes", "playbackConfig"} <= set(layout)
    panels = list(_leaves(layout["layout"]))
    assert sorted(panels) == sorted(layout["configById"]), "tree and configs name the same panels"
    assert {_panel_type(p) for p in panels} <= {"3D", "Image", "Plot"}


def test_every_topic_is_a_log_topic(any_layout):
    layout = any_layout
    referenced = _referenced_topics(layout)
    assert referenced, "the layout references no topic"
    assert referenced <= set(TOPICS), referenced - set(TOPICS)
    # Nothing hides elsewhere: every string that looks like a topic or a path is one of the above.
    stray = (
        {s for s in _strings(layout) if s.startswith("/")} - referenced - set(_plot_paths(layout))
    )
    assert not stray, stray


def test_every_plot_field_is_in_the_schema(any_layout):
    paths = _plot_paths(any_layout)
    assert paths
    for path in paths:
        topic, segments = _parse(path)
        assert topic in PLOTTABLE, f"{path}: plots only solo-sim's own flat channels"
        assert len(segments) == 1, f"{path}: these schemas are flat"
        ((field, index),) = segments
        assert field in PLOTTABLE[topic], f"{path}: no field {field!r} in {topic}"
        if field in REPEATED.get(topic, set()):
            assert index is not None and 0 <= index < LENGTHS[topic], f"{path}: index one value"
        else:
            assert index is None, f"{path}: {field} is not repeated"


def test_panels_show_the_intended_view(layout):
    configs = layout["configById"]
    (three_d,) = (c for p, c in configs.items() if _panel_type(p) == "3D")
    assert three_d["followTf"] == "base_link"
    assert three_d["followMode"] in ("follow-pose", "follow-position")
    assert {t for t, s in three_d["topics"].items() if s.get("visible")} == {"/scene", "/tf"}
    frames = {k.removeprefix("frame:") for k in three_d.get("transforms", {})}
    frames |= {ly["frameId"] for ly in three_d.get("layers", {}).values() if "frameId" in ly}
    assert frames <= FRAMES, frames - FRAMES
    (image,) = (c for p, c in configs.items() if _panel_type(p) == "Image")
    assert image["imageMode"]["imageTopic"] == "/camera/follow"

    plots = [
        [p["value"] for p in c["paths"]] for p, c in configs.items() if _panel_type(p) == "Plot"
    ]
    for axis in ("roll", "pitch", "yaw"):
        # Each attitude angle is plotted with its reference in the same panel.
        assert any({f"/solo/state.{axis}", f"/solo/state.{axis}_ref"} <= set(p) for p in plots)
    plotted = {v for p in plots for v in p}
    for group in ("tau", "sigma", "alpha"):
        assert {f"/solo/control.{group}_{a}" for a in ("roll", "pitch", "yaw")} <= plotted
    assert {f"/solo/control.rotor_thrust[{i}]" for i in range(ROTORS)} <= plotted
    # The solo plant's channels: estimate against truth, the gyro, the motors' PWM, the wind.
    assert {"/solo/estimate.roll", "/solo/estimate.pitch"} <= plotted
    assert {f"/solo/imu.gyro_{a}" for a in "xyz"} <= plotted
    assert {f"/solo/control.rotor_pwm_us[{i}]" for i in range(ROTORS)} <= plotted
    assert {f"/solo/wind.wind_{a}" for a in "ned"} <= plotted


def test_the_sitl_view_shows_the_flight_and_what_arducopter_commanded():
    configs = json.loads(SITL_LAYOUT.read_text())["configById"]
    (three_d,) = (c for p, c in configs.items() if _panel_type(p) == "3D")
    assert three_d["followTf"] == "base_link"
    assert {t for t, s in three_d["topics"].items() if s.get("visible")} == {"/scene", "/tf"}
    plotted = {p["value"] for pid, c in configs.items() if _panel_type(pid) == "Plot"
               for p in c["paths"]}  # fmt: skip
    assert {f"/solo/state.{a}" for a in ("roll", "pitch", "yaw")} <= plotted
    assert {f"/sitl/pwm.pwm_us[{i}]" for i in range(ROTORS)} <= plotted
    assert {f"/solo/control.rotor_thrust[{i}]" for i in range(ROTORS)} <= plotted
    # No reference, σ or α: ArduCopter's targets are not on the JSON wire (NaN in the log).
    assert not {v for v in plotted if v.endswith("_ref") or ".sigma_" in v or ".alpha_" in v}
