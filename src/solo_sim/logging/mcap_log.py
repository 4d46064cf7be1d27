"""Writing a run's Trace to an MCAP file that Foxglove opens with no set-up.

Channels (log time = simulation time in integer ns; one message per control tick on the first
three):

* ``/tf``: ``foxglove.FrameTransform``, ``world`` -> ``base_link``, the MuJoCo z-up pose
  (world x north, y west, z up; body FLU), so Foxglove's 3D panel shows the vehicle upright;
* ``/solo/state``: ``solo_sim.AttitudeState``, the paper's angles and rates (z-down frames, rad);
* ``/solo/control``: ``solo_sim.AttitudeControl``, torques, thrust, rotor thrusts, σ, α;
* ``/solo/imu``, ``/solo/estimate``, ``/solo/wind`` (plants other than the paper's): the gyro and
  accelerometer as the controller received them (FRD), the estimator's attitude, the wind (NED);
* ``/scene``: ``foxglove.SceneUpdate`` at 50 Hz, the vehicle, thrust arrows, reference (scene.py);
* ``/camera/follow``: ``foxglove.CompressedVideo`` (H.264 Annex B), with ``--video`` only.

Messages are encoded in bulk from the Trace: every field is a double at a fixed offset, so a
block of rows becomes bytes with a few numpy operations; only the timestamp (varints) is per row.
The file is written under a temporary name and renamed when complete, so a final ``.mcap`` name
is always a whole file. Scenario, seed and software versions are MCAP metadata (``solo_sim``).
"""

import fcntl
import functools
import os
import platform
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from foxglove_schemas_protobuf.CompressedVideo_pb2 import CompressedVideo
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap_protobuf.schema import build_file_descriptor_set

from ..errors import SoloSimError
from ..trace import Trace
from . import schemas
from .encoding import Form, Layout, string
from .scene import scene_messages
from .writer import BlockWriter, merge


class LogWriteError(SoloSimError):
    """The log could not be written (disk full, folder gone): exit 1, no final file left."""


class LogBusyError(LogWriteError):
    """Another live process is writing the same log: refused before anything is written."""


def _write_failed(path: Path, exc: OSError) -> LogWriteError:
    return LogWriteError(f"{path}: cannot write the log: {exc.strerror or exc}")


def _claim(tmp: Path, final: Path) -> int:
    """Open ``tmp`` and hold an exclusive lock on it for as long as this process writes it.

    A second writer of the same log (a second run into the same folder, a sweep resumed while an
    old worker still runs) is refused here, before it writes a byte, instead of both writing one
    inode. The lock goes with the process, so a killed run's ``.tmp`` never blocks the next run.
    """
    while True:
        fd = os.open(tmp, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise LogBusyError(
                f"{final}: another solo-sim process is writing this log now; wait for it to "
                "finish or choose another --out"
            ) from None
        try:
            if os.fstat(fd).st_ino == os.stat(tmp).st_ino:
                return fd
        except FileNotFoundError:
            pass
        os.close(fd)  # the previous writer renamed it away between our open and our lock


WORLD_FRAME, BODY_FRAME, VIDEO_FRAME = "world", "base_link", "camera_follow"
# Every topic a solo-sim log can hold (/camera/follow only with --video, /sitl/pwm in
# solo-sim sitl's logs).
TOPICS = ("/tf", "/solo/state", "/solo/control", "/solo/imu", "/solo/estimate", "/solo/wind",
          "/scene", "/camera/follow", "/sitl/pwm")  # fmt: skip


def _vector(field: int, columns: tuple[str, ...]) -> Layout:
    inner = Layout()
    for i, c in enumerate(columns):
        inner.scalar(i + 1, c)
    return Layout().nested(field, inner)


def tf_layout() -> Layout:
    frames = Layout().const(string(2, WORLD_FRAME) + string(3, BODY_FRAME))
    return frames.append(_vector(4, ("x_m", "y_m", "z_m"))).append(
        _vector(5, ("qx", "qy", "qz", "qw"))
    )


def _flat_layout(
    scalars: tuple[str, ...] | dict[str, str],
    repeated: dict[str, list[str]],
    all_repeated: tuple[str, ...] = (),
) -> Layout:
    """Scalars (field names, or field -> column), then the packed fields written; field numbers
    count every repeated field of the schema (``all_repeated``), written or not."""
    columns = scalars if isinstance(scalars, dict) else {s: s for s in scalars}
    numbers = schemas.field_numbers(tuple(columns), all_repeated or tuple(repeated))
    out = Layout()
    for name, column in columns.items():
        out.scalar(numbers[name], column)
    for name, cols in repeated.items():
        out.packed(numbers[name], cols)
    return out


def state_layout() -> Layout:
    return _flat_layout(schemas.STATE_FIELDS, {})


def control_layout(pwm: bool = False) -> Layout:
    rotors = {
        "rotor_thrust": [f"rotor_thrust{i}" for i in range(1, 5)],
        "rotor_cmd": [f"rotor_cmd{i}" for i in range(1, 5)],
    }
    if pwm:
        rotors["rotor_pwm_us"] = [f"rotor_pwm{i}" for i in range(1, 5)]
    return _flat_layout(schemas.CONTROL_FIELDS, rotors, schemas.CONTROL_REPEATED)


@functools.cache  # importlib.metadata reads the installed packages' metadata: 1 ms a call
def _software_versions() -> dict[str, str]:
    from importlib.metadata import version

    import mcap
    import mujoco

    from .. import __version__

    return {
        "solo_sim": __version__,
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "numba": version("numba"),
        "mcap": getattr(mcap, "__version__", "unknown"),
        "python": platform.python_version(),
    }


def software_versions() -> dict[str, str]:
    return dict(_software_versions())


@dataclass(frozen=True)
class Stream:
    """One channel's messages, in time order: message ``k`` is ``data[bounds[k]:bounds[k+1]]``."""

    topic: str
    schema_name: str
    schema: bytes  # a serialized FileDescriptorSet
    log_time_ns: np.ndarray  # (n,) int64
    data: np.ndarray  # uint8, every message's bytes one after another
    bounds: np.ndarray  # (n + 1,) int64

    @property
    def payloads(self) -> list[bytes]:
        raw, b = self.data.tobytes(), self.bounds.tolist()
        return [raw[b[k] : b[k + 1]] for k in range(len(b) - 1)]

    @classmethod
    def of(cls, topic: str, schema_name: str, schema: bytes, log_time_ns, payloads: list[bytes]):
        """A Stream from separately serialized messages."""
        bounds = np.zeros(len(payloads) + 1, dtype=np.int64)
        bounds[1:] = np.cumsum([len(p) for p in payloads])
        data = np.frombuffer(b"".join(payloads), dtype=np.uint8)
        return cls(topic, schema_name, schema, np.asarray(log_time_ns, dtype=np.int64), data,
                   bounds)  # fmt: skip


@functools.cache
def schema_of(cls) -> bytes:
    """The MCAP schema of protobuf message class ``cls``: its serialized FileDescriptorSet."""
    return build_file_descriptor_set(cls).SerializeToString()


@functools.cache
def _channels(plant: bool) -> tuple[tuple[str, str, bytes, Layout, Form], ...]:
    """(topic, schema name, schema, layout, form) of each per-tick channel."""
    channels = [
        ("/tf", FrameTransform, tf_layout()),
        ("/solo/state", schemas.message_class("AttitudeState"), state_layout()),
        ("/solo/control", schemas.message_class("AttitudeControl"), control_layout(plant)),
    ]
    if plant:
        channels += [
            ("/solo/imu", schemas.message_class("ImuSample"), _flat_layout(schemas.IMU_FIELDS, {})),
            ("/solo/estimate", schemas.message_class("AttitudeEstimate"),
             _flat_layout(schemas.ESTIMATE_FIELDS, {})),
            ("/solo/wind", schemas.message_class("Wind"), _flat_layout(schemas.WIND_FIELDS, {})),
        ]  # fmt: skip
    return tuple((topic, cls.DESCRIPTOR.full_name, schema_of(cls), layout, Form([(layout, 0)]))
                 for topic, cls, layout in channels)  # fmt: skip


def trace_streams(trace: Trace, plant: bool = False) -> list[Stream]:
    """``/tf``, ``/solo/state`` and ``/solo/control``, and with ``plant`` the plant's channels
    (``/solo/imu``, ``/solo/estimate``, ``/solo/wind``): one message per row, encoded in bulk."""
    t_ns = np.ascontiguousarray(trace.log_time_ns, dtype=np.int64)
    out = []
    for topic, name, schema, layout, form in _channels(plant):
        data, bounds = form.encode(t_ns, layout.values(trace.data))
        out.append(Stream(topic, name, schema, t_ns, data, bounds))
    return out


def scene_stream(model, trace: Trace) -> Stream:
    """``/scene``: foxglove.SceneUpdate (see scene.py)."""
    times, data, bounds = scene_messages(model, trace)
    return Stream("/scene", SceneUpdate.DESCRIPTOR.full_name, schema_of(SceneUpdate),
                  np.asarray(times, dtype=np.int64), data, bounds)  # fmt: skip


def video_stream(frame_log_time_ns, annexb_frames: list[bytes]) -> Stream:
    """``/camera/follow``: foxglove.CompressedVideo, one H.264 Annex B frame per message."""
    payloads = []
    for t_ns, data in zip(frame_log_time_ns, annexb_frames, strict=True):
        sec, nsec = divmod(int(t_ns), 1_000_000_000)
        msg = CompressedVideo(frame_id=VIDEO_FRAME, data=data, format="h264")
        msg.timestamp.seconds, msg.timestamp.nanos = sec, nsec
        payloads.append(msg.SerializeToString())
    name, schema = CompressedVideo.DESCRIPTOR.full_name, schema_of(CompressedVideo)
    return Stream.of("/camera/follow", name, schema, frame_log_time_ns, payloads)


class McapLog:
    """A log written as the run goes: each block is encoded in bulk and written as one chunk.

    The file is written under ``<name>.tmp``, locked for as long as this process writes it (a
    second writer of the same name is refused: ``LogBusyError``), and renamed by ``finish`` (or
    ``close`` then ``commit``) once it is complete (summary, indexes, CRCs), so a final name is
    always a whole file of one run. Between blocks the data on disk is complete chunks: a run
    killed at any moment loses at most the block being written and the one being simulated
    (0.5 s of simulation), and ``solo-sim recover`` turns what is left into a valid indexed
    file. ``interrupt`` closes the file properly under ``<stem>.partial.mcap`` instead (Ctrl-C,
    SIGTERM).

    The writer is ``writer.BlockWriter``: zstd chunks (one per block), chunk, data and summary
    CRCs, message and chunk indexes. Channel ids follow the order channels are first logged to,
    so the same run gives the same bytes.

    Blocks are encoded and written on the log's own thread while the caller simulates the next
    one: encoding, zstd and the writes release the GIL, so on a machine with a free core a
    logged run takes little more wall time than an unlogged one (``results_logging.md``; the
    CPU time is the same either way). At most one block is handed over and not yet on disk:
    each ``log`` or ``log_block`` first waits for the previous one and raises its
    ``LogWriteError`` (a full disk) there, the file discarded; ``close``, ``interrupt`` and
    ``discard`` wait for it too.
    """

    def __init__(
        self,
        path: Path,
        model=None,
        metadata: dict[str, str] | None = None,
        plant_channels: bool = False,
    ) -> None:
        from .. import __version__

        self.path = Path(path)
        self.tmp = self.path.with_name(self.path.name + ".tmp")
        self._model = model
        self._plant = plant_channels
        self._thread: ThreadPoolExecutor | None = None
        self._pending: Future | None = None
        try:
            self._lock = _claim(self.tmp, self.path)
        except OSError as exc:
            raise _write_failed(self.path, exc) from None
        try:
            os.ftruncate(self._lock, 0)  # a killed run's file of the same name
            # Unbuffered: a write fails (full disk) in the call that makes it, and a block is
            # on disk when its write ends.
            self._file = open(self._lock, "r+b", buffering=0, closefd=False)
            self._writer = BlockWriter(self._file, f"solo-sim {__version__}")
            if metadata:
                self._writer.write_metadata("solo_sim", metadata)
        except OSError as exc:
            self._release(remove=True)
            raise _write_failed(self.path, exc) from None

    def log(self, streams: list[Stream]) -> None:
        """Log ``streams`` merged in log-time order (ties keep the order of ``streams``), as one
        chunk. Written on the log's thread: the arrays must not change until the next call."""
        self._hand_over(self._write_streams, streams)

    def log_block(self, block: Trace) -> None:
        """The block's ``/tf``, ``/solo/state``, ``/solo/control`` and ``/scene`` messages (and
        the plant's channels if the log was opened with ``plant_channels``). Encoded on the
        log's thread: the block's rows must not change until the next call (a run's finished
        rows never do)."""
        self._hand_over(self._write_block, block)

    def _hand_over(self, fn, arg) -> None:
        self._wait()
        if self._thread is None:
            self._thread = ThreadPoolExecutor(1, thread_name_prefix="solo-sim-log")
        self._pending = self._thread.submit(fn, arg)

    def _wait(self) -> None:
        """Wait for the block handed over last; its error is raised here, the file discarded. A
        stop while waiting keeps both: ``interrupt`` waits again and closes the file whole."""
        if self._pending is None:
            return
        try:
            self._pending.result()
        except Exception:  # the write's own (a full disk); the log's thread never gets a signal
            self._pending = None
            self.discard()
            raise
        self._pending = None

    def _write_block(self, block: Trace) -> None:
        streams = trace_streams(block, self._plant)
        if self._model is not None:
            streams.append(scene_stream(self._model, block))
        self._write_streams(streams)

    def _write_streams(self, streams: list[Stream]) -> None:
        try:
            ids = np.array([self._writer.channel(st.topic, st.schema_name, st.schema, "protobuf")
                            for st in streams], dtype=np.int64)  # fmt: skip
            channel, log_time, starts, ends = merge(
                ids, [st.log_time_ns for st in streams], [st.bounds for st in streams],
                [st.data.size for st in streams],
            )  # fmt: skip
            data = np.concatenate([st.data for st in streams])
            self._writer.write_block(channel, log_time, data, starts, ends)
        except OSError as exc:
            raise _write_failed(self.path, exc) from None

    def _close(self, result: dict[str, str] | None) -> None:
        self._wait()
        try:
            if result is not None:
                self._writer.write_metadata("solo_sim_result", result)
            self._writer.close()
        except OSError as exc:
            self.discard()
            raise _write_failed(self.path, exc) from None

    def close(self, result: dict[str, str] | None = None) -> None:
        """Complete the file (summary, indexes) under its temporary name; ``commit`` names it."""
        self._close(result)

    def commit(self) -> Path:
        """Rename the completed file to its final name and let the next writer in."""
        os.replace(self.tmp, self.path)
        self._release(remove=False)
        return self.path

    def finish(self, result: dict[str, str] | None = None) -> Path:
        self.close(result)
        return self.commit()

    def interrupt(self, result: dict[str, str]) -> Path:
        """Close the file properly as ``<stem>.partial.mcap`` (a stop request)."""
        partial = self.path.with_name(self.path.stem + ".partial.mcap")
        self._close(result)
        os.replace(self.tmp, partial)
        self._release(remove=False)
        return partial

    def discard(self) -> None:
        self._release(remove=True)

    def _release(self, remove: bool) -> None:
        if self._lock < 0:
            return
        if self._thread is not None:  # its last write ends before the file is closed
            self._thread.shutdown(wait=True)
            self._thread = self._pending = None
        if remove:  # while still holding the lock: never another writer's file
            self.tmp.unlink(missing_ok=True)
        os.close(self._lock)
        self._lock = -1


def write_mcap(path: Path, streams: list[Stream], metadata: dict[str, str]) -> Path:
    """Write ``streams`` to ``path`` in one go (see McapLog)."""
    log = McapLog(path, metadata=metadata)
    log.log(streams)
    return log.finish()
