"""Offscreen video: frame schedule, MP4 and Annex B output, GL backend choice, size checks.

MuJoCo fixes its GL backend when it is first imported, and other tests in this process import it
without one; the rendering therefore runs once in a fresh interpreter (``_RENDER_SCRIPT``) that
writes its results to a temporary folder, and the tests here read those files.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import av
import numpy as np
import pytest
from av.video.frame import PictureType

from solo_sim import render
from solo_sim.errors import InputError
from solo_sim.render import RenderUnavailable, frame_rows, frame_times_ns, select_gl_backend
from solo_sim.trace import N_COLUMNS, Trace

FPS = 30
SIZE = (320, 240)  # small: Mesa renders on the CPU here
# 1.0 s at 1000 Hz records rows at 0, 1, ..., 999 ms; frame k is at k/30 s, and k = 30 (1.0 s) is
# after the last row, so frames k = 0 .. 29: 30 frames.
N_FRAMES = 30
SCENARIO = "duration_s = 1.0\n[reference]\nroll_deg = [[0.2, -20.0]]\n"

_RENDER_SCRIPT = """
import json, sys
from pathlib import Path
from solo_sim.render import select_gl_backend
backend = select_gl_backend()  # before anything imports mujoco
from solo_sim.render import render_run
from solo_sim.scenario import parse_scenario
from solo_sim.sim import run

out = Path(sys.argv[1])
result = run(parse_scenario(sys.argv[2], "t.toml"))
video = render_run(result.vehicle.model, result.trace, out / "run.mp4", fps=int(sys.argv[3]),
                   size=(int(sys.argv[4]), int(sys.argv[5])))
# One access unit after another, each behind its 4-byte length, to keep the boundaries.
(out / "annexb.bin").write_bytes(b"".join(len(u).to_bytes(4, "big") + u for u in video.annexb))
meta = {"backend": backend, "path": str(video.path), "width": video.width,
        "height": video.height, "fps": video.fps, "render_s": video.render_s,
        "encode_s": video.encode_s, "frame_log_time_ns": video.frame_log_time_ns.tolist(),
        "dtype": str(video.frame_log_time_ns.dtype)}
(out / "video.json").write_text(json.dumps(meta))
"""


def _env_without_gl_choice() -> dict[str, str]:
    # The CLI tests set MUJOCO_GL=disable in this process; the child must choose for itself.
    env = dict(os.environ)
    env.pop("MUJOCO_GL", None)
    return env


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    out = tmp_path_factory.mktemp("video")
    args = [str(out), SCENARIO, str(FPS), str(SIZE[0]), str(SIZE[1])]
    proc = subprocess.run(
        [sys.executable, "-c", _RENDER_SCRIPT, *args],
        capture_output=True,
        text=True,
        env=_env_without_gl_choice(),
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    meta = json.loads((out / "video.json").read_text())
    blob = (out / "annexb.bin").read_bytes()
    units, i = [], 0
    while i < len(blob):
        n = int.from_bytes(blob[i : i + 4], "big")
        units.append(blob[i + 4 : i + 4 + n])
        i += 4 + n
    return out, meta, units


def _decode_mp4(path: Path) -> list[av.VideoFrame]:
    with av.open(str(path)) as container:
        return list(container.decode(video=0))


def _nal_types(unit: bytes) -> list[int]:
    """NAL unit types in an Annex B byte string (the byte after each 00 00 01 start code)."""
    types, i = [], unit.find(b"\x00\x00\x01")
    while i >= 0 and i + 3 < len(unit):
        types.append(unit[i + 3] & 0x1F)
        i = unit.find(b"\x00\x00\x01", i + 3)
    return types


def _decode_annexb(units: list[bytes]) -> list[av.VideoFrame]:
    ctx = av.CodecContext.create("h264", "r")
    frames = []
    for unit in units:
        frames.extend(ctx.decode(av.Packet(unit)))
    frames.extend(ctx.decode(None))
    return frames


# --- the rendered run -----------------------------------------------------------------------------


def test_gl_backend_here_is_egl(rendered):
    _, meta, _ = rendered
    assert meta["backend"] == "egl"


def test_frame_count_size_and_times(rendered):
    out, meta, units = rendered
    assert (meta["width"], meta["height"], meta["fps"]) == (*SIZE, FPS)
    assert meta["frame_log_time_ns"] == [k * 10**9 // FPS for k in range(N_FRAMES)]
    assert meta["dtype"] == "int64"
    assert len(units) == N_FRAMES
    assert meta["render_s"] > 0 and meta["encode_s"] > 0
    # Written under a temporary name and renamed: only the target is left.
    assert sorted(p.name for p in out.iterdir()) == ["annexb.bin", "run.mp4", "video.json"]
    assert Path(meta["path"]) == out / "run.mp4"


def test_mp4_decodes_to_moving_frames(rendered):
    out, _, _ = rendered
    frames = _decode_mp4(out / "run.mp4")
    assert len(frames) == N_FRAMES
    assert all((f.width, f.height) == SIZE for f in frames)
    assert all(PictureType(f.pict_type) != PictureType.B for f in frames)
    assert frames[0].key_frame
    images = [f.to_ndarray(format="rgb24").astype(np.float64) for f in frames]
    assert min(img.std() for img in images) > 10.0  # not blank
    # The overlay is in the top-left corner; the bottom third is the scene only. The vehicle
    # rolls 20 deg and drifts, so the floor under the following camera moves.
    first, last = images[0][-SIZE[1] // 3 :], images[-1][-SIZE[1] // 3 :]
    assert np.abs(first - last).mean() > 5.0


def test_annexb_decodes_with_keyframe_headers(rendered):
    _, _, units = rendered
    first = units[0]
    assert first.startswith((b"\x00\x00\x00\x01", b"\x00\x00\x01"))
    types = _nal_types(first)
    assert 7 in types and 8 in types and 5 in types  # SPS, PPS, IDR slice
    assert types.index(7) < types.index(5) and types.index(8) < types.index(5)
    assert all(5 not in _nal_types(u) for u in units[1:])  # one keyframe per fps frames
    frames = _decode_annexb(units)
    assert len(frames) == N_FRAMES
    assert all((f.width, f.height) == SIZE for f in frames)
    assert frames[0].key_frame
    assert all(PictureType(f.pict_type) != PictureType.B for f in frames)


# --- encoder and Annex B on synthetic frames (no GL) ----------------------------------------------


def test_encoder_keyframe_every_fps_frames_with_sps_pps(tmp_path):
    fps, n = 5, 12
    enc = render._Encoder(tmp_path / "s.mp4", 64, 48, fps)
    rng = np.random.default_rng(0)
    for k in range(n):
        img = rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)
        img[:, : 4 * k] = 255  # every frame differs from the last
        enc.encode(img)
    enc.close()
    assert enc.packets == n
    units = render.annexb_access_units(tmp_path / "s.mp4")
    assert len(units) == n
    for k, unit in enumerate(units):
        types = _nal_types(unit)
        if k % fps == 0:
            assert 7 in types and 8 in types and types.index(7) < types.index(5), k
        else:
            assert 5 not in types and 7 not in types, k
    frames = _decode_annexb(units)
    assert [f.key_frame for f in frames] == [k % fps == 0 for k in range(n)]
    assert all(PictureType(f.pict_type) != PictureType.B for f in frames)


# --- frame schedule -------------------------------------------------------------------------------


def test_frame_times_integer_rule():
    assert len(frame_times_ns(999_000_000, 30)) == 30  # last row just before 1.0 s
    assert len(frame_times_ns(1_000_000_000, 30)) == 31  # a row at 1.0 s gets frame 30
    assert len(frame_times_ns(0, 30)) == 1
    t = frame_times_ns(10**9, 7)
    assert t.dtype == np.int64
    assert t.tolist() == [k * 10**9 // 7 for k in range(8)]


def test_frame_rows_last_row_at_or_before():
    trace = Trace(np.zeros((1000, N_COLUMNS)), 1000)
    times, rows = frame_rows(trace, 30)
    assert len(times) == N_FRAMES
    assert rows.tolist() == [(k * 10**9 // 30) // 10**6 for k in range(N_FRAMES)]
    assert rows[1] == 33  # 33.33 ms: the row at 33 ms


def test_overlay_draws_only_in_its_box():
    frame = np.full((480, 640, 3), 128, dtype=np.uint8)
    overlay = render._Overlay(640, 480)
    overlay.draw(frame, 1.25, np.array([0.1, -0.2, 0.3, 0.1, -0.2, 0.3, 4.9, 4.9, 4.9, 4.9]))
    box = frame[: overlay.box_h, : overlay.box_w]
    assert (box == 255).any()  # white text
    assert (box < 128).any()  # on a shade
    frame[: overlay.box_h, : overlay.box_w] = 128
    assert (frame == 128).all()
    assert overlay.box_w < 640 // 2 and overlay.box_h < 480 // 2


# --- GL backend choice ----------------------------------------------------------------------------


@pytest.fixture
def no_mujoco_gl(monkeypatch):
    # setenv first so that teardown restores whatever was there, set or not.
    monkeypatch.setenv("MUJOCO_GL", "placeholder")
    monkeypatch.delenv("MUJOCO_GL")
    return monkeypatch


def test_select_gl_backend_keeps_a_user_choice_that_renders_and_refuses_one_that_does_not(
    monkeypatch,
):
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    tried = []
    monkeypatch.setattr(render, "_probe_backend", lambda b: tried.append(b))  # None: it works
    assert select_gl_backend() == "osmesa" and tried == ["osmesa"]  # never replaced by EGL
    monkeypatch.setattr(render, "_probe_backend", lambda b: "libOSMesa.so: cannot open")
    refused = r"^video: MUJOCO_GL=osmesa gives no offscreen OpenGL context \(libOSMesa.so: "
    with pytest.raises(render.RenderUnavailable, match=refused + r"cannot open\); unset"):
        select_gl_backend()


def test_select_gl_backend_falls_back_to_osmesa_with_one_notice(no_mujoco_gl):
    reasons = {"egl": "libEGL.so.1: cannot open shared object file", "osmesa": None}
    no_mujoco_gl.setattr(render, "_probe_backend", reasons.__getitem__)
    lines = []
    assert select_gl_backend(notice=lines.append) == "osmesa"
    assert os.environ["MUJOCO_GL"] == "osmesa"
    assert lines == [
        "solo-sim: EGL unavailable (libEGL.so.1: cannot open shared object file); "
        "rendering with OSMesa"
    ]


def test_select_gl_backend_neither_works(no_mujoco_gl):
    no_mujoco_gl.setattr(render, "_probe_backend", lambda b: f"no {b}")
    with pytest.raises(RenderUnavailable) as err:
        select_gl_backend(notice=lambda line: pytest.fail(line))
    assert isinstance(err.value, InputError)
    assert str(err.value) == (
        "video: no offscreen OpenGL: EGL failed (no egl), OSMesa failed (no osmesa); "
        "install Mesa's EGL (libegl1, libgl1-mesa-dri) or OSMesa (libosmesa6)"
    )
    assert "MUJOCO_GL" not in os.environ


# --- size checks (before any GL) ------------------------------------------------------------------


@pytest.fixture(scope="module")
def scene_model():
    import mujoco

    from solo_sim.resources import scene_path

    return mujoco.MjModel.from_xml_path(str(scene_path()))


@pytest.mark.parametrize("size", [(641, 480), (640, 481)])
def test_odd_size_is_input_error(scene_model, tmp_path, size):
    trace = Trace(np.zeros((10, N_COLUMNS)), 1000)
    with pytest.raises(InputError, match=r"^--size: \d+x\d+ must have an even width and height"):
        render.render_run(scene_model, trace, tmp_path / "v.mp4", size=size)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("size", [(1922, 1080), (1920, 1082)])
def test_oversize_is_input_error(scene_model, tmp_path, size):
    trace = Trace(np.zeros((10, N_COLUMNS)), 1000)
    w, h = size
    msg = f"--size: {w}x{h} exceeds the offscreen buffer 1920x1080"
    with pytest.raises(InputError) as err:
        render.render_run(scene_model, trace, tmp_path / "v.mp4", size=size)
    assert str(err.value) == msg
    assert list(tmp_path.iterdir()) == []


# --- import hygiene -------------------------------------------------------------------------------


def test_import_loads_no_gl():
    code = (
        "import sys, solo_sim.render\n"
        "print(' '.join(m for m in sys.modules if m.split('.')[0] in ('OpenGL', 'mujoco')))\n"
    )
    # With MUJOCO_GL=egl an import of mujoco would pull in mujoco.egl and PyOpenGL.
    env = {**_env_without_gl_choice(), "MUJOCO_GL": "egl"}
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == []


def test_no_gl_context_is_render_unavailable(tmp_path):
    code = (
        "import sys, mujoco, numpy as np\n"
        "from solo_sim.render import RenderUnavailable, render_run\n"
        "from solo_sim.resources import scene_path\n"
        "from solo_sim.trace import N_COLUMNS, Trace\n"
        "model = mujoco.MjModel.from_xml_path(str(scene_path()))\n"
        "rows = np.zeros((10, N_COLUMNS)); rows[:, 4] = 1.0\n"
        "try:\n"
        "    render_run(model, Trace(rows, 1000), sys.argv[1], size=(64, 48))\n"
        "except RenderUnavailable as exc:\n"
        "    print(exc)\n"
    )
    env = {**_env_without_gl_choice(), "MUJOCO_GL": "disable"}
    proc = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "v.mp4")],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("video: no offscreen OpenGL context (MUJOCO_GL=disable)")
    assert list(tmp_path.iterdir()) == []  # the temporary MP4 is removed
