"""Fly ArduCopter SITL on the MuJoCo Solo: arm in GUIDED, take off to 5 m, hold, land.

In one terminal (an ``arducopter`` SITL binary built from ArduPilot's source, docs/sitl.md):

    solo-sim sitl --arducopter ~/ardupilot/build/sitl/bin/arducopter --speedup 2

and in another, once solo-sim says it serves:

    python examples/sitl_guided.py                     # MAVLink on tcp:127.0.0.1:5760

Then stop solo-sim with Ctrl-C and open ``logs/sitl/sitl_solo_flight1.mcap`` in Foxglove with
the layout ``foxglove/solo-sim-sitl.json``. pymavlink comes with solo-sim.

Each step waits for ArduCopter to confirm it (the EKF's position before GUIDED is asked for,
the mode in the HEARTBEAT, the arming and the take-off in their COMMAND_ACKs:
``solo_sim.sitl.mission``), and a step it refuses ends the script with one line naming what it
said (its STATUSTEXT, e.g. a pre-arm check), exit status 1.
"""

import argparse
import sys
import time

from solo_sim.sitl.mission import MODES, Link, Refused


def fly(url: str, altitude_m: float = 5.0, hold_s: float = 10.0, mavutil=None,
        timeout_s: float = 300.0) -> dict:  # fmt: skip
    """Take off to ``altitude_m``, hold ``hold_s`` (wall seconds), land and disarm.

    Returns the highest altitude above home (m), the lowest and highest while holding, and when
    (ArduCopter's clock, s) its EKF had a position and it armed, and its STATUSTEXT lines.
    Raises :class:`Refused` naming what ArduCopter said when a step is refused or does not
    happen within ``timeout_s`` wall seconds."""
    link = Link(url, mavutil, timeout_s)
    link.connect()
    print(f"connected: system {link.m.target_system}")
    # GUIDED needs a position: wait for the EKF's (and a 3D GPS fix) before asking for it.
    ekf_s = link.wait_position()
    print(f"EKF has a position at {ekf_s:.1f} s (ArduCopter's clock)")
    link.set_mode("GUIDED")
    print("in GUIDED")
    armed_s = link.arm()
    state = link.state()
    if state is None or state[0] != MODES["GUIDED"]:
        raise Refused(f"armed in mode {state and state[0]}, not GUIDED{link.said()}")
    print(f"armed in GUIDED at {armed_s:.1f} s")
    highest = link.takeoff(altitude_m)
    print(f"reached {highest:.2f} m; holding {hold_s:g} s")
    low, high = float("inf"), float("-inf")
    end = time.monotonic() + hold_s
    while time.monotonic() < end:
        pos = link.recv("GLOBAL_POSITION_INT", 5.0)
        if pos is not None:
            h = pos.relative_alt / 1000.0
            low, high, highest = min(low, h), max(high, h), max(highest, h)
    link.land()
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
