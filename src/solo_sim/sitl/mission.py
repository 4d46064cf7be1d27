"""A MAVLink client for ArduCopter SITL that confirms every step it asks for.

Each step waits for ArduCopter to confirm it (the EKF's position before GUIDED is asked for,
the mode in the HEARTBEAT, the arming and the take-off in their COMMAND_ACKs), and a step it
refuses, or that does not happen in time, raises :class:`Refused` naming what ArduCopter said
(its last STATUSTEXT lines, e.g. a pre-arm check). Used by ``examples/sitl_guided.py`` and
``solo-sim sitl-replay``. Timeouts are wall seconds; ``Link.boot_s`` is ArduCopter's own
(simulated) clock, from the ``time_boot_ms`` of what it sends.
"""

from __future__ import annotations

import math
import socket
import time

# ArduCopter's custom_mode numbers.
MODES = {"STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5,
         "RTL": 6, "LAND": 9}  # fmt: skip
EKF_POS_HORIZ_ABS = 16  # EKF_STATUS_REPORT flag: a horizontal position GUIDED can use
# The messages the client reads, at 10 Hz (MAV_CMD_SET_MESSAGE_INTERVAL, µs).
STREAMS = ("GLOBAL_POSITION_INT", "EKF_STATUS_REPORT", "GPS_RAW_INT", "SYS_STATUS",
           "SYSTEM_TIME", "ATTITUDE")  # fmt: skip
INTERVAL_US = 100_000


class Refused(RuntimeError):
    """ArduCopter did not do what was asked, or not in time; the message says what it said."""


def wait_listening(port: int, timeout_s: float) -> None:
    """Wait until something accepts TCP connections on 127.0.0.1:``port`` (ArduCopter opens its
    MAVLink port a moment after it starts; pymavlink would print each refusal)."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1.0).close()
            return
        except OSError:
            if time.monotonic() > deadline:
                why = f"nothing listens on TCP 127.0.0.1:{port} after {timeout_s:g} s"
                raise Refused(why) from None
            time.sleep(0.1)


class Link:
    """A MAVLink connection that keeps ArduCopter's STATUSTEXT lines while it waits."""

    def __init__(self, url: str, mavutil=None, timeout_s: float = 300.0) -> None:
        if mavutil is None:
            from pymavlink import mavutil
        self.mavutil = mavutil
        self.mav = mavutil.mavlink
        self.url = url
        self.timeout_s = timeout_s
        self.m = mavutil.mavlink_connection(url)
        self.texts: list[str] = []
        self.boot_s = 0.0  # ArduCopter's clock (simulated time since boot), from time_boot_ms

    def recv(self, kind: str, timeout_s: float):
        """The next ``kind`` message, or None after ``timeout_s`` (wall) seconds."""
        end = time.monotonic() + timeout_s
        while (left := end - time.monotonic()) > 0:
            msg = self.m.recv_match(type=[kind, "STATUSTEXT", "SYSTEM_TIME"], blocking=True,
                                    timeout=left)  # fmt: skip
            if msg is None:
                return None
            self.boot_s = max(self.boot_s, getattr(msg, "time_boot_ms", 0) / 1000.0)
            if msg.get_type() == "STATUSTEXT":
                self.texts.append(msg.text)
            if msg.get_type() == kind:
                return msg
        return None

    def said(self) -> str:
        last = list(dict.fromkeys(t for t in reversed(self.texts) if t))[:3][::-1]
        return f"; ArduCopter said: {' | '.join(last)}" if last else "; ArduCopter said nothing"

    def until(self, deadline: float, what: str) -> None:
        """Raise :class:`Refused` (``what`` and what ArduCopter said) once past ``deadline``."""
        if time.monotonic() > deadline:
            raise Refused(f"{what}{self.said()}")

    def command(self, cmd: int, *params: float, timeout_s: float = 5.0) -> int | None:
        """Send COMMAND_LONG ``cmd``; the result of its COMMAND_ACK (None: no ack in time)."""
        m = self.m
        m.mav.command_long_send(m.target_system, m.target_component, cmd, 0,
                                *(list(params) + [0.0] * 7)[:7])  # fmt: skip
        end = time.monotonic() + timeout_s
        while (left := end - time.monotonic()) > 0:
            ack = self.recv("COMMAND_ACK", left)
            if ack is not None and ack.command == cmd:
                return ack.result
        return None

    def state(self, timeout_s: float = 3.0) -> tuple[int, bool] | None:
        """(custom_mode, armed) from the vehicle's next HEARTBEAT."""
        end = time.monotonic() + timeout_s
        while (left := end - time.monotonic()) > 0:
            hb = self.recv("HEARTBEAT", left)
            if hb is not None and hb.get_srcSystem() == self.m.target_system:
                armed = bool(hb.base_mode & self.mav.MAV_MODE_FLAG_SAFETY_ARMED)
                return hb.custom_mode, armed
        return None

    # The steps, in the order a flight uses them.

    def connect(self) -> None:
        """Wait for ArduCopter's HEARTBEAT and ask for :data:`STREAMS`."""
        if self.m.wait_heartbeat(timeout=60) is None:
            raise Refused(f"no HEARTBEAT from ArduCopter at {self.url} in 60 s")
        for name in STREAMS:
            msg_id = getattr(self.mav, f"MAVLINK_MSG_ID_{name}")
            self.command(self.mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, INTERVAL_US, timeout_s=2.0)

    def wait_position(self) -> float:
        """Wait for a 3D GPS fix and the EKF's horizontal position (GUIDED and LOITER need it);
        ArduCopter's clock then (s)."""
        deadline = time.monotonic() + self.timeout_s
        fix = ekf_ok = False
        while not (fix and ekf_ok):
            self.until(deadline, f"no EKF position in {self.timeout_s:g} s (GPS fix {fix})")
            gps = self.recv("GPS_RAW_INT", 1.0)
            fix = fix or (gps is not None and gps.fix_type >= 3)
            ekf = self.recv("EKF_STATUS_REPORT", 1.0)
            ekf_ok = ekf is not None and bool(ekf.flags & EKF_POS_HORIZ_ABS)
        return self.boot_s

    def set_mode(self, name: str) -> None:
        """Ask for mode ``name`` until the HEARTBEAT shows it."""
        deadline = time.monotonic() + self.timeout_s
        while (state := self.state()) is None or state[0] != MODES[name]:
            self.until(deadline, f"ArduCopter did not switch to {name}")
            self.m.set_mode(name)

    def arm(self) -> float:
        """Arm (in the current mode); ArduCopter's clock when it did (s). Pre-arm checks can
        still be clearing (they are repeated): it asks again until one is taken."""
        deadline = time.monotonic() + self.timeout_s
        while True:
            result = self.command(self.mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            state = self.state()
            if result == self.mav.MAV_RESULT_ACCEPTED and state is not None and state[1]:
                return self.boot_s
            self.until(deadline, f"ArduCopter refused to arm (COMMAND_ACK result {result})")
            time.sleep(1.0)

    def takeoff(self, altitude_m: float) -> float:
        """GUIDED take-off to ``altitude_m`` above home; the highest altitude seen once within
        0.5 m of it (m)."""
        result = self.command(self.mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, altitude_m)
        if result != self.mav.MAV_RESULT_ACCEPTED:
            raise Refused(f"take-off to {altitude_m:g} m refused (result {result}){self.said()}")
        deadline = time.monotonic() + self.timeout_s
        highest = 0.0
        while highest < altitude_m - 0.5:
            self.until(deadline, f"did not climb to {altitude_m:g} m (highest {highest:.2f} m)")
            pos = self.recv("GLOBAL_POSITION_INT", 5.0)
            if pos is not None:
                highest = max(highest, pos.relative_alt / 1000.0)
        return highest

    def turn_to(self, heading_deg: float, tolerance_deg: float = 2.0) -> None:
        """GUIDED: turn to ``heading_deg`` (clockwise from north, degrees at this edge) and wait
        until the ATTITUDE's yaw is within ``tolerance_deg`` of it."""
        heading = heading_deg % 360.0
        result = self.command(self.mav.MAV_CMD_CONDITION_YAW, heading, 30.0, 0, 0)
        if result != self.mav.MAV_RESULT_ACCEPTED:
            raise Refused(f"turn to {heading:.1f} deg refused (result {result}){self.said()}")
        deadline = time.monotonic() + self.timeout_s
        while True:
            self.until(deadline, f"did not turn to {heading:.1f} deg")
            att = self.recv("ATTITUDE", 5.0)
            if att is not None:
                off = (math.degrees(att.yaw) - heading + 180.0) % 360.0 - 180.0
                if abs(off) <= tolerance_deg:
                    return

    def wait_sim(self, seconds: float) -> None:
        """Wait ``seconds`` of ArduCopter's clock."""
        end = self.boot_s + seconds
        deadline = time.monotonic() + self.timeout_s
        while self.boot_s < end:
            self.until(deadline, f"ArduCopter's clock did not advance {seconds:g} s")
            self.recv("SYSTEM_TIME", 1.0)

    def land(self) -> None:
        """LAND, then wait until it has disarmed on the ground."""
        self.set_mode("LAND")
        deadline = time.monotonic() + self.timeout_s
        state = None
        while state is None or state[1]:
            self.until(deadline, "did not land and disarm")
            state = self.state(5.0)

    def close(self) -> None:
        self.m.close()
