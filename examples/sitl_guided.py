"""Fly ArduCopter SITL on the MuJoCo Solo: arm in GUIDED, take off to 5 m, hold, land.

In one terminal (an ``arducopter`` SITL binary built from ArduPilot's source, docs/sitl.md):

    solo-sim sitl --arducopter ~/ardupilot/build/sitl/bin/arducopter --speedup 2

and in another, once solo-sim says it serves:

    python examples/sitl_guided.py                     # MAVLink on tcp:127.0.0.1:5760

Then stop solo-sim with Ctrl-C and open ``logs/sitl/sitl_solo_flight1.mcap`` in Foxglove with
the layout ``foxglove/solo-sim-sitl.json``. pymavlink comes with solo-sim.
"""

import argparse
import sys
import time


def _wait(m, kind: str, timeout_s: float):
    msg = m.recv_match(type=kind, blocking=True, timeout=timeout_s)
    if msg is None:
        raise TimeoutError(f"no {kind} from ArduCopter in {timeout_s:g} s")
    return msg


def fly(url: str, altitude_m: float = 5.0, hold_s: float = 10.0, mavutil=None) -> float:
    """Take off to ``altitude_m``, hold ``hold_s`` (wall seconds), land; returns the highest
    altitude above home reached (m)."""
    if mavutil is None:
        from pymavlink import mavutil
    m = mavutil.mavlink_connection(url)
    m.wait_heartbeat(timeout=60)
    print(f"connected: system {m.target_system}")
    m.mav.request_data_stream_send(m.target_system, m.target_component,
                                   mavutil.mavlink.MAV_DATA_STREAM_ALL, 10, 1)  # fmt: skip
    m.set_mode("GUIDED")
    # ArduCopter refuses to arm until its EKF has converged on the simulated GPS (tens of
    # seconds of simulated time after boot): try again until it accepts.
    deadline = time.monotonic() + 180
    while not m.motors_armed():
        if time.monotonic() > deadline:
            raise TimeoutError("ArduCopter did not arm in 180 s (see its pre-arm messages)")
        m.arducopter_arm()
        m.recv_match(type="HEARTBEAT", blocking=True, timeout=2)
    print("armed")
    m.mav.command_long_send(m.target_system, m.target_component,
                            mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0,
                            altitude_m)  # fmt: skip
    highest = 0.0
    while highest < 0.95 * altitude_m:
        pos = _wait(m, "GLOBAL_POSITION_INT", 30)
        highest = max(highest, pos.relative_alt / 1000.0)
    print(f"reached {highest:.2f} m; holding {hold_s:g} s")
    end = time.monotonic() + hold_s
    while time.monotonic() < end:
        pos = _wait(m, "GLOBAL_POSITION_INT", 30)
        highest = max(highest, pos.relative_alt / 1000.0)
    m.set_mode("LAND")
    while m.motors_armed():
        m.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
    print("landed and disarmed")
    return highest


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--url", default="tcp:127.0.0.1:5760", help="ArduCopter's MAVLink")
    ap.add_argument("--altitude", type=float, default=5.0, help="take-off altitude, m (5)")
    ap.add_argument("--hold", type=float, default=10.0, help="hold time, wall s (10)")
    args = ap.parse_args()
    fly(args.url, args.altitude, args.hold)
    return 0


if __name__ == "__main__":
    sys.exit(main())
