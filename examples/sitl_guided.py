"""Fly ArduCopter SITL on the MuJoCo Solo: arm in GUIDED, take off to 5 m, hold, land.

In one terminal (an ``arducopter`` SITL binary built from ArduPilot's source, docs/sitl.md):

    solo-sim sitl --arducopter ~/ardupilot/build/sitl/bin/arducopter --speedup 2

and in another, once solo-sim says it serves:

    python examples/sitl_guided.py                     # MAVLink on tcp:127.0.0.1:5760

Then stop solo-sim with Ctrl-C and open ``logs/sitl/sitl_solo_flight1.mcap`` in Foxglove with
the layout ``foxglove/solo-sim-sitl.json``. pymavlink comes with solo-sim.

Each step waits for ArduCopter to confirm it (the EKF's position before GUIDED is asked for,
the mode in the HEARTBEAT, the arming and the take-off in their COMMAND_ACKs), and a step it
refuses ends the script with one line naming what it said (its STATUSTEXT, e.g. a pre-arm
check), exit status 1.
"""

import argparse
import sys
import time

GUIDED, LAND = 4, 9  # ArduCopter's custom_mode numbers
EKF_POS_HORIZ_ABS = 16  # EKF_STATUS_REPORT flag: a horizontal position GUIDED can use
# The messages the script reads, at 10 Hz (MAV_CMD_SET_MESSAGE_INTERVAL, µs).
STREAMS = ("GLOBAL_POSITION_INT", "EKF_STATUS_REPORT", "GPS_RAW_INT", "SYS_STATUS", "SYSTEM_TIME")
INTERVAL_US = 100_000


class Refused(RuntimeError):
    """ArduCopter did not do what was asked, or not in time; the message says what it said."""


class Link:
    """A MAVLink connection that keeps ArduCopter's STATUSTEXT lines while it waits."""

    def __init__(self, url: str, mavutil):
        self.mavutil = mavutil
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

    def mode(self, timeout_s: float = 3.0) -> tuple[int, bool] | None:
        """(custom_mode, armed) from the vehicle's next HEARTBEAT."""
        end = time.monotonic() + timeout_s
        while (left := end - time.monotonic()) > 0:
            hb = self.recv("HEARTBEAT", left)
            if hb is not None and hb.get_srcSystem() == self.m.target_system:
                armed = bool(hb.base_mode & self.mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                return hb.custom_mode, armed
        return None


def _until(deadline: float, what: str, link: Link) -> None:
    if time.monotonic() > deadline:
        raise Refused(f"{what}{link.said()}")


def fly(url: str, altitude_m: float = 5.0, hold_s: float = 10.0, mavutil=None,
        timeout_s: float = 300.0) -> dict:  # fmt: skip
    """Take off to ``altitude_m``, hold ``hold_s`` (wall seconds), land and disarm.

    Returns the highest altitude above home (m), the lowest and highest while holding, and when
    (ArduCopter's clock, s) its EKF had a position and it armed, and its STATUSTEXT lines.
    Raises :class:`Refused` naming what ArduCopter said when a step is refused or does not
    happen within ``timeout_s`` wall seconds."""
    if mavutil is None:
        from pymavlink import mavutil
    mav = mavutil.mavlink
    link = Link(url, mavutil)
    if link.m.wait_heartbeat(timeout=60) is None:
        raise Refused(f"no HEARTBEAT from ArduCopter at {url} in 60 s")
    print(f"connected: system {link.m.target_system}")
    for name in STREAMS:
        msg_id = getattr(mav, f"MAVLINK_MSG_ID_{name}")
        link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, INTERVAL_US, timeout_s=2.0)

    # GUIDED needs a position: wait for the EKF's (and a 3D GPS fix) before asking for it.
    deadline = time.monotonic() + timeout_s
    fix = ekf_ok = False
    while not (fix and ekf_ok):
        _until(deadline, f"no EKF position in {timeout_s:g} s (GPS fix {fix})", link)
        gps = link.recv("GPS_RAW_INT", 1.0)
        fix = fix or (gps is not None and gps.fix_type >= 3)
        ekf = link.recv("EKF_STATUS_REPORT", 1.0)
        ekf_ok = ekf is not None and bool(ekf.flags & EKF_POS_HORIZ_ABS)
    ekf_s = link.boot_s
    print(f"EKF has a position at {ekf_s:.1f} s (ArduCopter's clock)")

    while (state := link.mode()) is None or state[0] != GUIDED:
        _until(deadline, "ArduCopter did not switch to GUIDED", link)
        link.m.set_mode("GUIDED")
    print("in GUIDED")

    # Pre-arm checks can still be clearing (they are repeated): ask again until one is taken.
    while True:
        result = link.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        state = link.mode()
        if result == mav.MAV_RESULT_ACCEPTED and state is not None and state[1]:
            break
        _until(deadline, f"ArduCopter refused to arm (COMMAND_ACK result {result})", link)
        time.sleep(1.0)
    if state[0] != GUIDED:
        raise Refused(f"armed in mode {state[0]}, not GUIDED ({GUIDED}){link.said()}")
    armed_s = link.boot_s
    print(f"armed in GUIDED at {armed_s:.1f} s")

    result = link.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, altitude_m)
    if result != mav.MAV_RESULT_ACCEPTED:
        raise Refused(f"take-off to {altitude_m:g} m refused (result {result}){link.said()}")
    highest = 0.0
    while highest < altitude_m - 0.5:
        _until(deadline, f"did not climb to {altitude_m:g} m (highest {highest:.2f} m)", link)
        pos = link.recv("GLOBAL_POSITION_INT", 5.0)
        if pos is not None:
            highest = max(highest, pos.relative_alt / 1000.0)
    print(f"reached {highest:.2f} m; holding {hold_s:g} s")
    low, high = float("inf"), float("-inf")
    end = time.monotonic() + hold_s
    while time.monotonic() < end:
        pos = link.recv("GLOBAL_POSITION_INT", 5.0)
        if pos is not None:
            h = pos.relative_alt / 1000.0
            low, high, highest = min(low, h), max(high, h), max(highest, h)

    deadline = time.monotonic() + timeout_s
    while (state := link.mode()) is None or state[0] != LAND:
        _until(deadline, "ArduCopter did not switch to LAND", link)
        link.m.set_mode("LAND")
    while state is None or state[1]:
        _until(deadline, "did not land and disarm", link)
        state = link.mode(5.0)
    print("landed and disarmed")
    return {"highest_m": highest, "hold_low_m": low, "hold_high_m": high,
            "ekf_ready_s": ekf_s, "armed_s": armed_s, "said": link.texts}  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--url", default="tcp:127.0.0.1:5760", help="ArduCopter's MAVLink")
    ap.add_argument("--altitude", type=float, default=5.0, help="take-off altitude, m (5)")
    ap.add_argument("--hold", type=float, default=10.0, help="hold time, wall s (10)")
    ap.add_argument("--timeout", type=float, default=300.0, help="per phase, wall s (300)")
    args = ap.parse_args()
    try:
        fly(args.url, args.altitude, args.hold, timeout_s=args.timeout)
    except (Refused, ConnectionError, OSError) as e:
        print(f"sitl_guided: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
