"""The JSON physics server: ArduPilot's servo packets in, the solo plant stepped in lockstep,
its state back, the flight logged to MCAP.

Per packet (``protocol.py``): a new ``frame_count`` steps the physics one frame and replies; the
same count again (SITL re-sends when a reply was lost or did not parse, and about every second
when none comes) gets the same reply again without stepping; a smaller count means SITL
restarted, so the flight so far is closed as its own log and the physics starts again from rest
(its timestamp going back to the first frame's tells SITL so). A packet that is not a servo
packet is counted and ignored. Replies go to the packet's sender.

The frame rate in a servo packet is not a restart. In lockstep SITL takes its frame rate from
the replies' timestamps, 1 / their step, and then moves it 1 Hz a frame towards its own
SIM_RATE_HZ (libraries/SITL/SIM_JSON.cpp: ``adjust_frame_time(1.0 / deltat)``, then
``adjust_frame_time(constrain_float(loop_rate_hz, rate_hz - 1, rate_hz + 1))``), so with any
SIM_RATE_HZ but the physics' own every packet reports a rate 1 Hz off it. The physics keeps the
rate it started with (``frame_rate_hz``, else the flight's first packet's) and ArduPilot's clock
follows its timestamps; the rate SITL reported last is in the summary. (Restarting on a rate
change made SITL see time go back, then a step of microseconds, so it reported 62,000 Hz and
the bridge restarted again, hundreds of times.) A restart loop that slips through anyway is
stopped: :data:`RESTART_LOOP` restarts in a row, each within :data:`SHORT_FLIGHT_S` of
simulated time of the last, end the run.

Each flight is one MCAP log with the channels of a ``solo`` plant run (``/tf``, ``/solo/state``,
``/solo/control``, ``/solo/imu``, ``/solo/wind``, ``/scene``; ``/solo/estimate`` is NaN: the
estimate is ArduPilot's own EKF, in its own log) plus ``/sitl/pwm``: every servo packet as it came.
References and the controller's σ and α are NaN (ArduPilot's targets are not on this wire); the
torques are the ones the rotors' thrusts make on the frame.
"""

import dataclasses
import socket
import sys
import threading
import time
from pathlib import Path

import numpy as np

from .. import interrupts
from ..errors import InputError, SoloSimError
from ..logging.encoding import Form, Layout
from ..logging.mcap_log import (
    McapLog,
    Stream,
    scene_stream,
    schema_of,
    software_versions,
    trace_streams,
)
from ..logging.schemas import SITL_FIELDS, SITL_REPEATED, field_numbers, message_class
from ..runner import run_plant_part
from ..scenario import Scenario
from ..trace import N_COLUMNS, Trace
from .physics import REPLY_MAX, SitlPhysics
from .protocol import ServoHeader, parse_servos, servo_packet
from .sticks import RC_RATE_HZ, Sticks

JSON_PORT = 9002  # ArduPilot's default physics port; instance -I N uses 9002 + 10 N
LOG_BLOCK_S = 0.25  # as a run's log: one chunk per 0.25 s of simulation
LIVE_BLOCK_S = 0.02
PROGRESS_S = 5.0  # wall seconds between progress lines
STALL_S = 5.0  # wall seconds without a packet before saying so
# A restart loop: this many restarts in a row, each flight shorter than SHORT_FLIGHT_S of
# simulated time (a real restart follows a flight of its own: ArduPilot's boot alone is longer).
RESTART_LOOP = 5
SHORT_FLIGHT_S = 1.0


class SitlError(SoloSimError):
    """The SITL flight could not go on (the physics diverged, ArduPilot exited early)."""


def json_port(instance: int) -> int:
    return JSON_PORT + 10 * instance


@dataclasses.dataclass
class Stats:
    frames: int = 0
    resent: int = 0
    bad_packets: int = 0
    restarts: int = 0
    wall_s: float = 0.0  # from the first frame (SITL first waits for a MAVLink client)
    busy_s: float = 0.0  # handling packets (parse, step, reply, log), not waiting for them
    simulated_s: float = 0.0
    frame_rate_hz: int = 0

    @property
    def frames_per_s(self) -> float:
        return self.frames / self.wall_s if self.wall_s > 0 else 0.0

    @property
    def capacity_frames_per_s(self) -> float:
        """Frames per second the bridge could serve if ArduPilot never kept it waiting."""
        return self.frames / self.busy_s if self.busy_s > 0 else 0.0

    def line(self) -> str:
        pace = self.frames_per_s / self.frame_rate_hz if self.frame_rate_hz else 0.0
        return (f"{self.simulated_s:.1f} s simulated, {self.frames} frames, "
                f"{self.frames_per_s:.0f} frames/s ({pace:.1f}x SITL's {self.frame_rate_hz} Hz "
                f"frame rate), {self.resent} replies re-sent, {self.bad_packets} bad packets, "
                f"{self.restarts} restarts")  # fmt: skip


@dataclasses.dataclass(frozen=True)
class Served:
    stats: Stats
    logs: list[Path]
    status: str  # "ok" (--duration reached), "stopped" (ArduPilot exited), "interrupted",
    # "diverged", "failed" (a restart loop)
    reason: str


def _pwm_form(channels: int) -> Form:
    numbers = field_numbers(SITL_FIELDS, SITL_REPEATED)
    layout = Layout()
    for name in SITL_FIELDS:
        layout.scalar(numbers[name])
    layout.packed(numbers["pwm_us"], [None] * channels)
    return Form([(layout, 0)])


class _Flight:
    """One flight's physics and log."""

    def __init__(self, scn: Scenario, rate_hz: int, channels: int, path: Path | None,
                 meta: dict[str, str], seed: int, imu_noise: bool, live) -> None:  # fmt: skip
        self.physics = SitlPhysics(scn, rate_hz, seed, imu_noise)
        self.rate_hz, self.channels = rate_hz, channels
        self.block = max(1, round(LOG_BLOCK_S * rate_hz))
        self.rows = np.full((self.block, N_COLUMNS), np.nan)
        self.servos = np.zeros((self.block, 2 + channels))
        self.n = 0  # rows of the block in progress
        self.first = 0  # tick of the block's first row
        self.log = None if path is None else McapLog(path, self.physics.model, meta, True)
        self.form = _pwm_form(channels)
        self.live = live
        self.live_every = max(1, round(LIVE_BLOCK_S * rate_hz))
        self.rc_every = max(1, round(rate_hz / RC_RATE_HZ))
        self.count = -1  # frame_count of the last frame stepped
        self._reply = np.empty(REPLY_MAX, dtype=np.uint8)
        self._reply_view = memoryview(self._reply)
        self.reply = self._reply_view[:0]

    def step(self, packet: np.ndarray) -> memoryview:
        """Step one frame of a checked servo packet (its bytes); the reply to send."""
        n = self.physics.frame_reply(packet, self.rows[self.n], self.servos[self.n], self._reply)
        self.n += 1
        if n < 0:
            t = self.physics.frame / self.rate_hz
            raise SitlError(f"the physics diverged at t = {t:.3f} s (a non-finite or huge "
                            "state); the flight is logged up to there")  # fmt: skip
        self.reply = self._reply_view[:n]
        if self.live is not None and self.n % self.live_every == 0:
            j = self.n - self.live_every
            self.live.publish(Trace(self.rows[j : self.n], self.rate_hz,
                                    first_tick=self.first + j), plant=True)  # fmt: skip
        if self.n == self.block:
            self.flush()
        return self.reply

    def streams(self, block: Trace) -> list[Stream]:
        """A block's messages: the solo plant's channels, /scene and /sitl/pwm."""
        streams = trace_streams(block, plant=True)
        streams.append(scene_stream(self.physics.model, block))
        n = len(block)
        data, bounds = self.form.encode(block.log_time_ns, self.servos[self.n - n : self.n])
        cls = message_class("SitlServos")
        streams.append(Stream("/sitl/pwm", cls.DESCRIPTOR.full_name, schema_of(cls),
                              block.log_time_ns, data, bounds))  # fmt: skip
        return streams

    def flush(self) -> None:
        if self.n == 0:
            return
        if self.log is not None:
            block = Trace(self.rows[: self.n].copy(), self.rate_hz, first_tick=self.first)
            self.log.log(self.streams(block))
        self.first += self.n
        self.n = 0

    def close(self, status: str, reason: str) -> Path | None:
        self.flush()
        if self.log is None:
            return None
        reached = repr(self.physics.frame / self.rate_hz)
        return self.log.finish({"status": status, "reason": reason, "simulated_s": reached})

    def discard(self) -> None:
        if self.log is not None:
            self.log.discard()


def _warm_up(scn: Scenario) -> None:
    """Load the compiled frame and log encoders before ArduPilot starts: a first reply that
    takes SITL's re-send time (1 s) gets answered twice, and SITL then reads every later state
    one frame late (it takes the stale duplicate for the next frame's state)."""
    flight = _Flight(scn, 1200, 16, None, {}, 0, False, None)
    # Writable, as the socket buffer is: numba compiles read-only arrays separately.
    packet = np.frombuffer(servo_packet(1200, 0, [1000] * 4), dtype=np.uint8).copy()
    flight.step(packet)
    flight.streams(Trace(flight.rows[:1].copy(), 1200))


def serve(
    scn: Scenario,
    out_dir: Path | None,
    *,
    port: int = JSON_PORT,
    duration_s: float | None = None,
    seed: int = 0,
    frame_rate_hz: int | None = None,
    imu_noise: bool = False,
    live=None,
    meta: dict[str, str] | None = None,
    started=None,
    alive=None,
    sticks: Sticks | None = None,
    rc_port: int | None = None,
    stop: threading.Event | None = None,
    stream=sys.stderr,
) -> Served:
    """Serve ArduPilot's JSON backend on 127.0.0.1:``port`` until ``duration_s`` simulated
    seconds (of the current flight), a stop request (Ctrl-C, SIGTERM), the physics diverging, or
    ``alive()`` returning a reason to stop (the child exited), or ``stop`` being set (a client
    that has finished: status "ok"). ``started()`` is called once the port is bound (to launch
    ArduPilot). With ``sticks``, their RC datagram goes to 127.0.0.1:``rc_port`` (SITL's UDP RC
    input) at :data:`~.sticks.RC_RATE_HZ` of simulated time, before the reply of the frame it
    belongs to (``sticks.py``). Every flight's log is closed before this returns."""
    _warm_up(scn)  # before binding: packets sent meanwhile go nowhere, and SITL re-sends
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(("127.0.0.1", port))
    except OSError as exc:
        sock.close()
        raise InputError(f"--instance: cannot serve the JSON backend on 127.0.0.1:{port}: "
                         f"{exc.strerror or exc}") from None  # fmt: skip
    sock.settimeout(0.2)
    rc_sock = None if sticks is None else socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rc_addr = ("127.0.0.1", rc_port or 0)
    if started is not None:
        try:
            started()
        except BaseException:
            sock.close()
            raise
    meta = {**(meta or {}), **{f"version_{k}": v for k, v in software_versions().items()}}
    stats = Stats()
    logs: list[Path] = []
    flight: _Flight | None = None
    flying = None  # when the first frame came: SITL waits for a MAVLink client before it sends
    last_packet = last_progress = time.monotonic()
    stalled = False
    in_a_row = 0  # restarts in a row after flights shorter than SHORT_FLIGHT_S
    status, reason = "ok", ""

    def new_flight(pkt: ServoHeader) -> _Flight:
        n = len(logs) + 1  # the previous flight's log is closed first
        # sitl_solo_flight1.mcap; a vehicle file's name in place of the preset's (as run's logs)
        name = f"sitl{run_plant_part(scn)}_flight{n}.mcap"
        path = None if out_dir is None else out_dir / name
        return _Flight(scn, frame_rate_hz or pkt.frame_rate_hz, pkt.channels, path,
                       {**meta, "flight": str(n)}, seed, imu_noise, live)  # fmt: skip

    buf = np.empty(4096, dtype=np.uint8)
    view = memoryview(buf)
    try:
        # One deferred section around the loop: a stop is raised only at check(), between
        # packets (within the socket's 0.2 s timeout), never inside a step or a log write.
        with interrupts.deferred():
            while True:
                interrupts.check()
                now = time.monotonic()
                if now - last_progress >= PROGRESS_S and flight is not None:
                    stats.wall_s = now - flying
                    print(f"sitl: {stats.line()}", file=stream, flush=True)
                    last_progress = now
                try:
                    size, addr = sock.recvfrom_into(view)
                except TimeoutError:
                    if stop is not None and stop.is_set():
                        reason = "the client finished"
                        break
                    why = alive() if alive is not None else None
                    if why:
                        status, reason = "stopped", why
                        break
                    if not stalled and time.monotonic() - last_packet > STALL_S:
                        print(f"sitl: waiting for ArduPilot: no servo packet on 127.0.0.1:{port} "
                              f"for {STALL_S:g} s", file=stream, flush=True)  # fmt: skip
                        stalled = True
                    continue
                got = time.perf_counter()
                last_packet, stalled = time.monotonic(), False
                pkt = parse_servos(view[:size])
                if isinstance(pkt, str):
                    if stats.bad_packets == 0:
                        print(f"sitl: ignoring a packet from {addr[0]}:{addr[1]} that is not a "
                              f"servo packet ({pkt})", file=stream, flush=True)  # fmt: skip
                    stats.bad_packets += 1
                    continue
                if flight is not None and pkt.frame_count == flight.count:
                    sock.sendto(flight.reply, addr)
                    stats.resent += 1
                    continue
                if (
                    flight is None
                    or pkt.frame_count < flight.count
                    or (pkt.channels != flight.channels)
                ):
                    if flight is not None:
                        stats.restarts += 1
                        short = flight.physics.frame < SHORT_FLIGHT_S * flight.rate_hz
                        in_a_row = in_a_row + 1 if short else 0
                        done = flight.close("restarted", "SITL restarted (its frame count fell)")
                        logs += [done] if done else []
                        if in_a_row >= RESTART_LOOP:
                            status = "failed"
                            reason = (
                                f"SITL restarted {in_a_row} times in a row, each within "
                                f"{SHORT_FLIGHT_S:g} s of simulated time: a restart loop"
                            )
                            flight = None
                            break
                    flight = new_flight(pkt)
                    flying = flying or time.monotonic()
                    got = time.perf_counter()  # building a flight is not per-frame work
                stats.frame_rate_hz = pkt.frame_rate_hz
                reply = flight.step(buf[:size])
                if rc_sock is not None and flight.physics.frame % flight.rc_every == 0:
                    rc_sock.sendto(sticks.channels(flight.physics.frame / flight.rate_hz), rc_addr)
                sock.sendto(reply, addr)
                flight.count = pkt.frame_count
                stats.frames += 1
                stats.busy_s += time.perf_counter() - got
                stats.simulated_s = flight.physics.frame / flight.rate_hz
                if duration_s is not None and (
                    stats.simulated_s >= duration_s - 0.5 / flight.rate_hz
                ):
                    reason = f"--duration {duration_s:g} s reached"
                    break
                if stop is not None and stop.is_set():
                    reason = "the client finished"
                    break
    except KeyboardInterrupt:
        status, reason = "interrupted", interrupts.signal_name()
    except SitlError as exc:
        status, reason = "diverged", str(exc)
    finally:
        stats.wall_s = 0.0 if flying is None else time.monotonic() - flying
        sock.close()
        if rc_sock is not None:
            rc_sock.close()
        if flight is not None:
            with interrupts.deferred():
                try:
                    done = flight.close(status, reason)
                except BaseException:
                    flight.discard()
                    raise
                logs += [done] if done else []
    return Served(stats, logs, status, reason)
