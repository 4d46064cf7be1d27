"""Pilot sticks for SITL in lockstep with the simulated clock.

ArduPilot's SITL reads RC input from UDP (``libraries/AP_RCProtocol/AP_RCProtocol_UDP.cpp``):
a datagram of 8 or 16 little-endian uint16 pulse widths (µs) on port 5501 + 10 * instance,
sampled by ArduCopter at 50 Hz of its clock. The bridge sends the sticks' channels there, at
:data:`RC_RATE_HZ` of simulated time, just before it answers the frame they belong to, so
ArduCopter reads them at the simulated time they were meant for whatever the wall-clock pace.

A :class:`Sticks` holds the neutral channels (held from the first frame: SITL's own default
throttle is fully down, which in Loiter is a descent) and, once :meth:`Sticks.play` is called, a
recorded sequence of channels 1-4 played from the next datagram on (its time is ``started_s``),
each sample held until the next
(a receiver's value is held between its frames), then neutral again.
"""

from __future__ import annotations

import struct
import threading

import numpy as np

RC_PORT = 5501  # AP_HAL_SITL's RCIN_PORT; instance -I N uses 5501 + 10 N
RC_RATE_HZ = 50  # ArduCopter samples its UDP RC input at 50 Hz (AP_RCProtocol_UDP::update)
# AP_RCProtocol_UDP's defaults for channels 5-8 (what SITL uses when no packet came): kept, so
# that sending sticks changes no switch position.
AUX_US = (1800, 1000, 1000, 1800)


def rc_port(instance: int) -> int:
    return RC_PORT + 10 * instance


class Sticks:
    """Channels 1-4 (roll, pitch, throttle, yaw; µs) to send to SITL at each simulated time.

    ``neutral_us``: the four channels when nothing plays (roll, pitch and yaw at trim, the
    throttle at its mid-stick, where Loiter and AltHold hold altitude). ``t_s`` and ``us``
    (shape (n, 4)): a recording, its times relative to its first sample.
    """

    def __init__(self, neutral_us: tuple[int, int, int, int], t_s=None, us=None) -> None:
        self.neutral = np.asarray(neutral_us, dtype=np.int64)
        self.t_s = np.zeros(0) if t_s is None else np.asarray(t_s, dtype=float)
        self.us = np.zeros((0, 4), dtype=np.int64) if us is None else np.asarray(us, np.int64)
        if self.us.shape != (len(self.t_s), 4):
            raise ValueError(f"sticks: {self.us.shape} channels for {len(self.t_s)} times")
        self.duration_s = float(self.t_s[-1] - self.t_s[0]) if len(self.t_s) else 0.0
        self._asked = threading.Event()
        self.started_s: float | None = None  # physics time the recording started at
        self.finished = threading.Event()  # set once the recording has been played

    def hold(self, four_us: tuple[int, int, int, int]) -> None:
        """Hold these channels whenever nothing plays (callable from another thread: e.g. the
        throttle at its bottom for arming, which ArduCopter 4.x requires, then at mid-stick)."""
        self.neutral = np.asarray(four_us, dtype=np.int64)

    def play(self) -> None:
        """Start the recording at the next datagram (callable from another thread)."""
        self._asked.set()

    def channels(self, t_s: float) -> bytes:
        """The RC datagram for physics time ``t_s`` (s since the flight's first frame)."""
        four = self.neutral
        if self._asked.is_set():
            if self.started_s is None:
                self.started_s = t_s
            since = t_s - self.started_s
            if since <= self.duration_s:
                i = int(np.searchsorted(self.t_s, self.t_s[0] + since, side="right")) - 1
                four = self.us[max(i, 0)]
            elif not self.finished.is_set():
                self.finished.set()
        return struct.pack("<8H", *(int(c) for c in four), *AUX_US)
