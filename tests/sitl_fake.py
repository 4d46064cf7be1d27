"""A pure-Python stand-in for ArduPilot's side of the JSON physics backend, written from the
protocol (ArduPilot's ``libraries/SITL/SIM_JSON.cpp`` and its ``examples/JSON`` readme), so the
bridge is tested without ArduPilot.

Like SITL it sends servo packets from an ephemeral port, advances ``frame_count`` only after a
reply it could parse, re-sends the same count when a reply is missing (after ``resend_s``) or
does not parse, reads only the last complete newline-delimited record, and parses the way SITL's
``sscanf``-based parser does: a record without its leading newline, or with a space after a
colon, does not parse. ``restart()`` starts the count again at 0, as a restarted SITL does.

Run as a program it is a fake ``arducopter`` binary (see ``main``).
"""

import json
import socket
import struct
import sys
import time

MAGIC_16, MAGIC_32 = 18458, 29569
KEYS = ('"timestamp":', '"gyro":[', '"accel_body":[', '"position":[', '"velocity":[',
        '"quaternion":[')  # fmt: skip


def packet(rate: int, count: int, pwm, channels: int = 16, magic: int | None = None) -> bytes:
    magic = magic if magic is not None else (MAGIC_16 if channels == 16 else MAGIC_32)
    pwm = list(pwm) + [1000] * (channels - len(pwm))
    return struct.pack("<HHI", magic, rate, count) + struct.pack(f"<{channels}H", *pwm)


def parse_reply(buffer: bytes) -> dict | None:
    """SITL's reading of what it received: the last record between two newlines, or None."""
    text = buffer.decode("ascii", errors="replace")
    end = text.rfind("\n")
    if end <= 0:
        return None
    start = text.rfind("\n", 0, end)
    if start < 0:  # no leading newline: SITL drops it
        return None
    record = text[start + 1 : end]
    if any(k not in record for k in KEYS):
        return None
    try:
        return json.loads(record)
    except ValueError:
        return None


class FakeArduPilot:
    def __init__(self, port: int, rate_hz: int = 1200, channels: int = 16,
                 resend_s: float = 1.0, loop_rate_hz: float | None = None) -> None:  # fmt: skip
        """``loop_rate_hz``: SIM_RATE_HZ. As SITL's JSON backend does in lockstep
        (libraries/SITL/SIM_JSON.cpp), the frame rate it sends then follows the replies'
        timestamps, 1 / their step, moved 1 Hz a frame towards it; None keeps ``rate_hz``."""
        self.addr = ("127.0.0.1", port)
        self.rate, self.channels, self.resend_s = rate_hz, channels, resend_s
        self.loop_rate, self.last_stamp = loop_rate_hz, None
        self.last_reply: float | None = None
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.count = 0
        self.resends = 0

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.addr)

    def step(self, pwm, timeout_s: float = 30.0) -> dict:
        """One frame: send, wait for a reply that parses (re-sending the same count every
        ``resend_s`` as SITL does), then advance the count."""
        deadline = time.monotonic() + timeout_s
        self.send_raw(packet(self.rate, self.count, pwm, self.channels))
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"no parseable reply to frame {self.count}")
            self.sock.settimeout(min(self.resend_s, left))
            try:
                data, _ = self.sock.recvfrom(65536)
            except TimeoutError:
                self.resends += 1
                self.send_raw(packet(self.rate, self.count, pwm, self.channels))
                continue
            state = parse_reply(data)
            # The bridge's answer to a re-send that crossed the original reply is that reply
            # again: not this frame's (SITL would take it as a frame without time).
            if state is not None and state["timestamp"] == self.last_reply:
                continue
            if state is not None:
                self.last_reply = state["timestamp"]
                self.count += 1
                self._follow(state["timestamp"])
                return state

    def _follow(self, stamp: float) -> None:
        if self.loop_rate is None:
            return
        rate = float(self.rate)
        if self.last_stamp is not None and 0.0 < stamp - self.last_stamp < 0.1:
            rate = 1.0 / (stamp - self.last_stamp)  # adjust_frame_time(1.0 / deltat)
        rate = min(max(self.loop_rate, rate - 1.0), rate + 1.0)
        self.rate, self.last_stamp = int(rate), stamp  # the packet's uint16 frame_rate

    def resend(self, pwm) -> dict | None:
        """The previous frame's packet again (a lost reply): the physics must answer the same."""
        self.sock.settimeout(5.0)
        self.send_raw(packet(self.rate, self.count - 1, pwm, self.channels))
        data, _ = self.sock.recvfrom(65536)
        return parse_reply(data)

    def restart(self) -> None:
        self.count = 0

    def close(self) -> None:
        self.sock.close()


def main(argv: list[str]) -> int:
    """The fake binary (the bridge's command line, parsed for ``-I``): fly ``$FAKE_FRAMES``
    frames at ``$FAKE_PWM`` µs, then idle, or exit with status 3 after ``$FAKE_EXIT_AFTER_S``."""
    import os

    instance = next((int(a[2:]) for a in argv if a.startswith("-I")), 0)
    frames, pwm = (
        int(os.environ.get("FAKE_FRAMES", "1200")),
        int(os.environ.get("FAKE_PWM", "1000")),
    )
    exit_after = os.environ.get("FAKE_EXIT_AFTER_S")
    print("fake arducopter:", *argv, flush=True)
    from pathlib import Path

    Path("logs").mkdir(exist_ok=True)  # as ArduPilot writes its DataFlash logs where it runs
    Path("logs/00000001.BIN").write_bytes(b"fake dataflash")
    fake = FakeArduPilot(9002 + 10 * instance)
    for _ in range(frames):
        fake.step([pwm] * 4)
    print(f"fake arducopter: {frames} frames flown", flush=True)
    start = time.monotonic()
    while exit_after is None or time.monotonic() - start < float(exit_after):
        time.sleep(0.05)
    return 3


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
