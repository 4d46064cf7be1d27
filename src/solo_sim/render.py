"""Offscreen video of a finished run: the recorded poses replayed, overlaid, H.264-encoded.

The run is never touched: each frame sets the free joint of a fresh ``mujoco.MjData`` from one
Trace row and calls ``mj_forward``, then the scene camera ``track`` (``trackcom``, it follows the
vehicle) renders it offscreen. Frame ``k`` shows the simulation at ``k * 10**9 // fps`` ns, i.e. the
last row at or before that time; frames run while that time is at or before the last row's time.
A 1.0 s run at 1000 Hz thus has rows at 0 .. 0.999 s and gives 30 frames at 30 fps (k = 0 .. 29;
k = 30 would be at 1.0 s, after the last row).

The frames are encoded once with libx264 (yuv420p, no B-frames, a keyframe every ``fps`` frames)
into an MP4. The same frames as Annex B access units (``Video.annexb``, e.g. for Foxglove's
CompressedVideo) come from the finished MP4's own packets through FFmpeg's ``h264_mp4toannexb``
bitstream filter, which also puts the SPS and PPS in front of every keyframe.

OpenGL backend: MuJoCo picks its GL binding (``MUJOCO_GL``) when ``mujoco`` is first imported in a
process. ``select_gl_backend`` must therefore run before anything imports ``mujoco`` (the command
line calls it for ``--video`` before it loads the simulator). This module imports neither MuJoCo
nor a GL binding at import time; only ``render_run`` does.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .errors import InputError
from .trace import INDEX, Trace

if TYPE_CHECKING:
    import mujoco
    from PIL import ImageFont

CAMERA = "track"
# veryfast: at 1280x720 on two cores x264 takes ~11 ms a frame (ultrafast ~7.5 ms, but files 3x
# larger at the same CRF), a small share of rendering (benchmarks/results_render.md).
X264_PRESET = "veryfast"
X264_CRF = 23
_PROBE_TIMEOUT_S = 60
# A context made current is not enough (GLFW without a display gets that far): a rendering
# context on an empty model is what render_run will need.
_PROBE = (
    "import mujoco\nctx = mujoco.GLContext(8, 8)\nctx.make_current()\n"
    "m = mujoco.MjModel.from_xml_string('<mujoco/>')\n"
    "mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_100)\nctx.free()\n"
)
_GL_FIX = "install Mesa's EGL (libegl1, libgl1-mesa-dri) or OSMesa (libosmesa6)"


class RenderUnavailable(InputError):
    """No offscreen OpenGL context could be made; the message names what is missing."""


@dataclass
class Video:
    """A rendered run: the MP4 and the same H.264 frames as Annex B access units."""

    path: Path
    width: int
    height: int
    fps: int
    frame_log_time_ns: np.ndarray  # int64, simulation time of each frame
    annexb: list[bytes]  # one access unit per frame; SPS/PPS before each keyframe
    render_s: float  # replay, scene update, GL render and overlay, summed over frames
    encode_s: float  # conversion to yuv420p, x264, muxing, flushing and the Annex B pass


# --- GL backend ---------------------------------------------------------------------------------


def _probe_backend(backend: str) -> str | None:
    """None when ``backend`` makes a GL context current in a fresh interpreter, else the reason."""
    env = {**os.environ, "MUJOCO_GL": backend}
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _PROBE],
            env=env,
            capture_output=True,
            text=True,
            timeout=_PROBE_TIMEOUT_S,
        )
    except subprocess.TimeoutExpired:
        return f"no context within {_PROBE_TIMEOUT_S} s"
    if proc.returncode == 0:
        return None
    lines = [line.strip() for line in proc.stderr.splitlines() if line.strip()]
    # The last line of a traceback is the exception itself, which says what is missing.
    reason = lines[-1] if lines else f"exit status {proc.returncode}"
    return reason if len(reason) <= 200 else reason[:197] + "..."


def select_gl_backend(notice: Callable[[str], object] = print) -> str:
    """Choose ``MUJOCO_GL`` for offscreen rendering and set it in ``os.environ``.

    Call this before ``mujoco`` is first imported in the process: MuJoCo reads ``MUJOCO_GL`` at
    import, so a later change has no effect. A value the user set is kept, and tried first in a
    short subprocess (a missing OSMesa, a misspelt value or GLFW without a display then fails
    here, before anything is simulated or written). Otherwise EGL, then OSMesa, is tried;
    falling back to OSMesa is reported with one line through ``notice``.

    Returns
    -------
    str
        The backend in use (``"egl"``, ``"osmesa"`` or the user's value).

    Raises
    ------
    RenderUnavailable
        When neither EGL nor OSMesa gives a context.
    """
    chosen = os.environ.get("MUJOCO_GL", "").strip()
    if chosen:
        if (reason := _probe_backend(chosen)) is not None:
            raise RenderUnavailable(
                f"video: MUJOCO_GL={chosen} gives no offscreen OpenGL context ({reason}); "
                f"unset MUJOCO_GL to let solo-sim choose, or {_GL_FIX}"
            )
        return chosen
    egl_reason = _probe_backend("egl")
    if egl_reason is None:
        os.environ["MUJOCO_GL"] = "egl"
        return "egl"
    osmesa_reason = _probe_backend("osmesa")
    if osmesa_reason is None:
        os.environ["MUJOCO_GL"] = "osmesa"
        notice(f"solo-sim: EGL unavailable ({egl_reason}); rendering with OSMesa")
        return "osmesa"
    raise RenderUnavailable(
        f"video: no offscreen OpenGL: EGL failed ({egl_reason}), OSMesa failed ({osmesa_reason});"
        f" {_GL_FIX}"
    )


# --- checks and frame schedule --------------------------------------------------------------------


def _check_size(model: mujoco.MjModel, size: tuple[int, int]) -> tuple[int, int]:
    width, height = (int(v) for v in size)
    if width < 2 or height < 2 or width % 2 or height % 2:
        # yuv420p halves both chroma dimensions, so x264 needs even ones.
        raise InputError(f"--size: {width}x{height} must have an even width and height, >= 2")
    off_w, off_h = model.vis.global_.offwidth, model.vis.global_.offheight
    if width > off_w or height > off_h:
        raise InputError(f"--size: {width}x{height} exceeds the offscreen buffer {off_w}x{off_h}")
    return width, height


def frame_times_ns(last_ns: int, fps: int) -> np.ndarray:
    """Frame times ``k * 10**9 // fps`` for k = 0, 1, ... while they are <= ``last_ns`` (int64)."""
    # floor(k e9 / fps) <= L  <=>  k e9 / fps < L + 1  <=>  k <= ((L + 1) fps - 1) // e9
    k_last = ((int(last_ns) + 1) * fps - 1) // 1_000_000_000
    k = np.arange(k_last + 1, dtype=np.int64)
    return k * 1_000_000_000 // fps


def frame_rows(trace: Trace, fps: int) -> tuple[np.ndarray, np.ndarray]:
    """Each frame's time (ns) and the index of the last trace row at or before it."""
    row_ns = trace.log_time_ns
    times = frame_times_ns(int(row_ns[-1]), fps)
    rows = np.searchsorted(row_ns, times, side="right") - 1
    return times, rows


# --- overlay ------------------------------------------------------------------------------------

_OVERLAY_COLUMNS = (
    "roll", "pitch", "yaw", "roll_ref", "pitch_ref", "yaw_ref",
    "rotor_thrust1", "rotor_thrust2", "rotor_thrust3", "rotor_thrust4",
)  # fmt: skip
_TEMPLATE = (
    "t = {t:.3f} s",
    "      att(°)  ref(°)",
    "roll  {0:7.1f} {3:7.1f}",
    "pitch {1:7.1f} {4:7.1f}",
    "yaw   {2:7.1f} {5:7.1f}",
    "rotor thrust (N)",
    "1 {6:7.2f}  2 {7:7.2f}",
    "3 {8:7.2f}  4 {9:7.2f}",
)
# Lines at the widest their formats give, for the size of the shade.
_WIDEST = tuple(line.format(*[-999.99] * 10, t=-999.999) for line in _TEMPLATE)


def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    from PIL import ImageFont

    # A monospaced face keeps the numbers from jittering; Pillow's own font is the fallback.
    try:
        return ImageFont.truetype("DejaVuSansMono.ttf", size)
    except OSError:
        return ImageFont.load_default(size)


class _Overlay:
    """Simulation time, attitude vs reference (deg) and rotor thrusts (N), top left, on a shade."""

    def __init__(self, width: int, height: int) -> None:
        from PIL import ImageDraw

        self._draw_module = ImageDraw
        size = max(12, height // 36)  # 13 px at 480 lines, 20 px at 720
        self.font = _font(size)
        self.step = round(size * 1.25)
        self.margin = max(4, size // 2)
        text_w = max(self.font.getbbox(s)[2] for s in _WIDEST)
        self.box_w = min(width, int(text_w) + 2 * self.margin)
        self.box_h = min(height, self.step * len(_TEMPLATE) + 2 * self.margin)

    def draw(self, frame: np.ndarray, t_s: float, values: np.ndarray) -> None:
        """Draw onto ``frame`` (H, W, 3 uint8) in place; only the box is copied through Pillow."""
        from PIL import Image

        region = frame[: self.box_h, : self.box_w]
        region //= 3  # a dark shade under the text, the scene still faintly visible
        img = Image.fromarray(region)
        draw = self._draw_module.Draw(img)
        shown = np.concatenate([np.degrees(values[:6]), values[6:]])
        for i, line in enumerate(_TEMPLATE):
            text = line.format(*shown, t=t_s)
            xy = (self.margin, self.margin + i * self.step)
            draw.text(xy, text, font=self.font, fill=(255, 255, 255))
        region[...] = np.asarray(img)


# --- encoding -----------------------------------------------------------------------------------


class _Encoder:
    """libx264 into an MP4 container: yuv420p, no B-frames, a keyframe every ``fps`` frames."""

    def __init__(self, path: Path, width: int, height: int, fps: int) -> None:
        import av

        self._av = av
        self.container = av.open(str(path), "w", format="mp4")
        params = f"keyint={fps}:min-keyint={fps}:scenecut=0:bframes=0"
        options = {"preset": X264_PRESET, "crf": str(X264_CRF), "x264-params": params}
        self.stream = self.container.add_stream("libx264", rate=fps, options=options)
        self.stream.width, self.stream.height, self.stream.pix_fmt = width, height, "yuv420p"
        ctx = self.stream.codec_context
        ctx.max_b_frames = 0
        ctx.gop_size = fps
        self.frames = 0
        self.packets = 0

    def encode(self, rgb: np.ndarray) -> None:
        frame = self._av.VideoFrame.from_ndarray(rgb, format="rgb24")
        frame.pts = self.frames
        self.frames += 1
        self._mux(self.stream.encode(frame))

    def close(self) -> None:
        """Flush the encoder (x264 holds frames for lookahead) and finish the file."""
        self._mux(self.stream.encode(None))
        self.container.close()

    def abort(self) -> None:
        try:
            self.container.close()
        except Exception:
            pass  # the temporary file is removed anyway; the original error is the one to see

    def _mux(self, packets: list) -> None:
        self.packets += len(packets)
        self.container.mux(packets)


def annexb_access_units(mp4_path: Path) -> list[bytes]:
    """The MP4's H.264 samples as Annex B access units, SPS/PPS in front of each keyframe."""
    import av
    from av.bitstream import BitStreamFilterContext

    units: list[bytes] = []
    with av.open(str(mp4_path)) as container:
        stream = container.streams.video[0]
        # The filter reads the stream's avcC (the SPS/PPS and NAL length size) from the stream.
        bsf = BitStreamFilterContext("h264_mp4toannexb", stream)
        for packet in container.demux(stream):
            if packet.size:  # demux ends with an empty packet that only means "end"
                units.extend(bytes(p) for p in bsf.filter(packet))
        units.extend(bytes(p) for p in bsf.filter(None))
    return units


# --- rendering ----------------------------------------------------------------------------------


def _renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    import mujoco

    try:
        return mujoco.Renderer(model, height, width)
    except Exception as exc:  # the binding raises several kinds; all mean "no GL context"
        backend = os.environ.get("MUJOCO_GL", "") or "unset"
        raise RenderUnavailable(
            f"video: no offscreen OpenGL context (MUJOCO_GL={backend}): {exc}; {_GL_FIX}"
        ) from exc


class _Replay:
    """The recorded poses on a fresh ``MjData``, rendered from the ``track`` camera."""

    def __init__(self, model: mujoco.MjModel, trace: Trace, width: int, height: int) -> None:
        import mujoco

        self._mj = mujoco
        self.model = model
        self.data = mujoco.MjData(model)  # fresh: the run's own MjData is never touched
        self.pos = trace.data[:, INDEX["x_m"] : INDEX["x_m"] + 3]
        self.quat = trace.data[:, INDEX["qw"] : INDEX["qw"] + 4]
        self.buf = np.empty((height, width, 3), dtype=np.uint8)
        self.renderer = _renderer(model, width, height)

    def render(self, row: int) -> np.ndarray:
        """The frame of trace row ``row``, in a buffer that the next call overwrites."""
        self.data.qpos[0:3] = self.pos[row]
        self.data.qpos[3:7] = self.quat[row]
        self._mj.mj_forward(self.model, self.data)  # the trackcom camera needs the subtree CoM
        self.renderer.update_scene(self.data, camera=CAMERA)
        return self.renderer.render(out=self.buf)

    def close(self) -> None:
        self.renderer.close()


def _check_inputs(model: mujoco.MjModel, trace: Trace, fps: int) -> None:
    import mujoco

    if isinstance(fps, bool) or not isinstance(fps, int | np.integer) or fps < 1:
        raise InputError(f"--fps: must be a positive whole number, got {fps!r}")
    if len(trace) == 0:
        raise InputError("video: the run recorded no rows to render")
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA) < 0:
        raise InputError(f"models/scene.xml: the '{CAMERA}' camera is missing")


def render_run(
    model: mujoco.MjModel,
    trace: Trace,
    mp4_path: str | os.PathLike[str],
    fps: int = 30,
    size: tuple[int, int] = (1280, 720),
    overlay: bool = True,
) -> Video:
    """Render ``trace`` replayed on ``model`` to an H.264 MP4 at ``mp4_path``.

    Parameters
    ----------
    model
        The run's compiled scene (``RunResult.vehicle.model``), with the ``track`` camera.
    trace
        The run's Trace; only the pose (and, for the overlay, attitude and thrust) columns are read.
    mp4_path
        Target file. It is written under a temporary name beside it and renamed when complete.
    fps
        Frames per second of simulation time.
    size
        (width, height) in pixels: even, and within the model's offscreen buffer.
    overlay
        Draw time, attitude vs reference and rotor thrusts in the top-left corner.

    Raises
    ------
    InputError
        Odd or oversize ``size``, a bad ``fps``, an empty trace or a missing camera.
    RenderUnavailable
        No offscreen OpenGL context.
    """
    width, height = _check_size(model, size)
    _check_inputs(model, trace, fps)
    fps = int(fps)
    target = Path(mp4_path)
    if not target.parent.is_dir():
        raise InputError(f"video: the folder {target.parent} does not exist")
    times, rows = frame_rows(trace, fps)
    values = trace.data[:, [INDEX[c] for c in _OVERLAY_COLUMNS]]
    painter = _Overlay(width, height) if overlay else None

    tmp = target.with_name(f".{target.name}.{os.getpid()}.part")
    encoder = _Encoder(tmp, width, height, fps)
    replay: _Replay | None = None
    render_s = encode_s = 0.0
    try:
        replay = _Replay(model, trace, width, height)
        for k, row in enumerate(rows):
            t0 = time.perf_counter()
            frame = replay.render(row)
            if painter is not None:
                painter.draw(frame, times[k] / 1e9, values[row])
            t1 = time.perf_counter()
            encoder.encode(frame)
            encode_s += time.perf_counter() - t1
            render_s += t1 - t0
        t0 = time.perf_counter()
        encoder.close()
        annexb = annexb_access_units(tmp)
        encode_s += time.perf_counter() - t0
        _check_counts(len(rows), encoder.packets, len(annexb))
        os.replace(tmp, target)
    except BaseException:
        encoder.abort()
        tmp.unlink(missing_ok=True)
        raise
    finally:
        if replay is not None:
            replay.close()
    return Video(target, width, height, fps, times, annexb, render_s, encode_s)


def _check_counts(frames: int, packets: int, units: int) -> None:
    if not frames == packets == units:
        raise RuntimeError(
            f"video: {frames} frames gave {packets} H.264 packets and {units} access units"
        )
