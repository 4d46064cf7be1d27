"""The fit and held-out windows of any ArduCopter log, found from its own records.

The rule (printed by ``calibrate``; ``--fit`` and ``--holdout`` override it):

1. **Airborne**: from the firmware's land detector saying it is not landed (EV 28 NOT_LANDED, or
   16 TAKEOFF) after arming (EV 10 ARMED or 15 AUTO_ARMED, or an ARM record) to the first of:
   landing (EV 17 LAND_COMPLETE_MAYBE, 18 LAND_COMPLETE), disarming (EV 11, ARM 0), a ground
   strike (an accelerometer magnitude above :data:`STRIKE_M_S2`), or the log's end.
2. **Stretches**: the airborne time cut at every mode change (MODE records; a mode re-selected
   is one stretch), each trimmed after its start by :data:`SETTLE_S` (the first after take-off,
   and every hover: the climb, Loiter's braking) or :data:`EDGE_S` (an excitation mode: the
   switch's transient), and before its end by :data:`EDGE_S` (:data:`STRIKE_EDGE_S` before a
   strike); shorter than :data:`MIN_S` after trimming: dropped.
3. **Split**: each stretch in a mode where the pilot sets the attitude or its rate
   (:data:`EXCITATION_MODES`: ACRO, STABILIZE, ...) is an excitation window: its first two
   thirds fitted, its last third held out (:data:`HOLDOUT_FRACTION`) when it lasts at least
   :data:`EXCITATION_HOLDOUT_MIN_S`, else fitted whole; the longest stretch in a mode that holds
   position or altitude (:data:`HOVER_MODES`) is the hover: its first two thirds fitted, its
   last third held out when it lasts at least :data:`HOLDOUT_MIN_S`, else fitted whole. Other
   stretches (other hovers, LAND, RTL, ...) are used by neither. The excitation's held-out
   thirds are what a rate-loop replay can be scored on (``solo-sim validate``): a hover's rates
   are the gusts' more than the pilot's, and a replay driven by the logged targets cannot
   predict gusts.

EV records of Copter 3.3 carry no time: each takes the time of the CTUN record before it (CTUN is
10 Hz), so its time is at most 0.1 s early.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..validation.flightlog import read_events, read_modes, read_records
from .windows import Window, Windows

GRAVITY_M_S2 = 9.80665
STRIKE_M_S2 = 3.0 * GRAVITY_M_S2  # log171's ground strike: 43-108 m/s²; its flight peaks at 15.7
SETTLE_S = 3.0
EDGE_S = 0.5
STRIKE_EDGE_S = 0.1
MIN_S = 5.0
HOLDOUT_FRACTION = 1.0 / 3.0
HOLDOUT_MIN_S = 30.0
# An excitation stretch long enough to lose a third and still hold a few seconds of the pilot's
# inputs on both sides (assumed: an ACRO doublet or an AUTOTUNE twitch lasts about a second).
EXCITATION_HOLDOUT_MIN_S = 6.0
EXCITATION_MODES = frozenset({"ACRO", "STABILIZE", "AUTOTUNE", "SPORT", "DRIFT", "SYSTEMID"})
HOVER_MODES = frozenset({"LOITER", "POSHOLD", "ALT_HOLD", "BRAKE"})
ARMED, AUTO_ARMED, DISARMED = 10, 15, 11
TAKEOFF, NOT_LANDED = 16, 28
LAND_MAYBE, LANDED = 17, 18


@dataclass(frozen=True)
class Stretch:
    """One flight mode's airborne time, trimmed (log seconds), and why it ends."""

    mode: str
    start_s: float
    end_s: float
    ends: str  # "mode change", "landed", "disarmed", "ground strike", "log end"

    @property
    def length_s(self) -> float:
        return self.end_s - self.start_s


@dataclass(frozen=True)
class Split:
    """The rule's answer for one log."""

    airborne_s: Window
    stretches: tuple[Stretch, ...]
    hover: Window  # the fitted part of the hover stretch
    excitation: tuple[Window, ...]  # the fitted parts of the excitation stretches
    holdout: tuple[Window, ...]  # every held-out part, in time order

    def windows(self) -> Windows:
        return Windows(self.hover, self.excitation, holdout=self.holdout)

    def lines(self) -> list[str]:
        """What ``calibrate`` prints: every stretch and what the rule made of it."""
        lo, hi = self.airborne_s
        out = [f"airborne {lo:.2f}-{hi:.2f} s; windows by the rule (calibration/segments.py):"]
        for s in self.stretches:
            use = _use(self, s)
            out.append(f"  {s.mode:<10} {s.start_s:8.2f}-{s.end_s:8.2f} s ({s.length_s:5.1f} s, "
                       f"ends: {s.ends}): {use}")  # fmt: skip
        return out


def _use(split: Split, s: Stretch) -> str:
    fitted = [w for w in (split.hover, *split.excitation) if w[0] == s.start_s]
    if not fitted:
        return "not used"
    kind = "hover" if fitted[0] == split.hover else "excitation"
    held = [w for w in split.holdout if w[1] == s.end_s and w[0] > s.start_s]
    if not held:
        return f"fit ({kind}; too short to hold a third out)"
    (a, b), (c, d) = fitted[0], held[0]
    return f"fit {a:.2f}-{b:.2f} ({kind}), held out {c:.2f}-{d:.2f}"


def airborne(log_path: Path) -> tuple[float, float, str]:
    """(take-off, end, why it ends) in log seconds; an input error when the log never flew."""
    events = read_events(log_path)
    recs = read_records(log_path, ("ARM", "IMU"))
    arm = recs["ARM"]
    armed_at = [t for t, i in events if i in (ARMED, AUTO_ARMED)]
    if arm:
        armed_at += [float(t) for t, s in zip(arm["t_s"], arm["ArmState"], strict=True) if s]
    if not armed_at:
        raise InputError(f"{log_path}: never armed (no ARMED event or ARM record)")
    t_arm = min(armed_at)
    up = [t for t, i in events if i in (NOT_LANDED, TAKEOFF) and t >= t_arm]
    if not up:
        raise InputError(f"{log_path}: no airborne data (its land detector never reported a "
                         "take-off: no NOT_LANDED or TAKEOFF event after arming)")  # fmt: skip
    t_up = up[0]
    ends: list[tuple[float, str]] = []
    for t, i in events:
        if t > t_up and i in (LAND_MAYBE, LANDED):
            ends.append((t, "landed"))
        elif t > t_up and i == DISARMED:
            ends.append((t, "disarmed"))
    if arm:
        ends += [(float(t), "disarmed") for t, s in zip(arm["t_s"], arm["ArmState"], strict=True)
                 if t > t_up and not s]  # fmt: skip
    imu = recs["IMU"]
    if not imu:
        raise InputError(f"{log_path}: no IMU records")
    acc = np.sqrt(imu["AccX"] ** 2 + imu["AccY"] ** 2 + imu["AccZ"] ** 2)
    hit = np.flatnonzero((imu["t_s"] > t_up) & (acc > STRIKE_M_S2))
    if len(hit):
        ends.append((float(imu["t_s"][hit[0]]), "ground strike"))
    end = min(ends, default=(float(imu["t_s"][-1]), "log end"))
    return t_up, end[0], end[1]


def stretches(log_path: Path) -> tuple[Window, tuple[Stretch, ...]]:
    """The airborne span and its trimmed mode stretches (step 2 of the rule)."""
    t_up, t_end, why = airborne(log_path)
    modes = read_modes(log_path)
    before = [m for t, m in modes if t <= t_up]
    cuts: list[tuple[float, str]] = [(t_up, before[-1] if before else "UNKNOWN")]
    for t, m in modes:
        if t_up < t < t_end and m != cuts[-1][1]:
            cuts.append((t, m))
    out = []
    for k, (t, m) in enumerate(cuts):
        last = k + 1 == len(cuts)
        end = t_end if last else cuts[k + 1][0]
        ends = why if last else "mode change"
        # A hover settles (a take-off's climb, Loiter's braking); a pilot's mode is the pilot's
        # from the switch on, less its transient.
        lo = t + (EDGE_S if m in EXCITATION_MODES and k > 0 else SETTLE_S)
        hi = end - (STRIKE_EDGE_S if ends == "ground strike" else EDGE_S)
        if hi - lo >= MIN_S:
            out.append(Stretch(m, round(lo, 3), round(hi, 3), ends))
    return (t_up, t_end), tuple(out)


def split(log_path: Path) -> Split:
    """The rule applied to a log (module docstring); an input error when it gives no hover or
    no excitation window, naming what the log has."""
    span, found = stretches(log_path)
    excitation = [s for s in found if s.mode in EXCITATION_MODES]
    hovers = [s for s in found if s.mode in HOVER_MODES]
    have = ", ".join(f"{s.mode} {s.length_s:.0f} s" for s in found) or "none"
    if not hovers or not excitation:
        kind, names = ("hover", HOVER_MODES) if not hovers else ("excitation", EXCITATION_MODES)
        raise InputError(f"{log_path}: the rule finds no {kind} stretch ({', '.join(sorted(names))}"
                         f") of {MIN_S:g} s or more (airborne stretches: {have}); name the "
                         "windows with --fit")  # fmt: skip
    h = max(hovers, key=lambda s: s.length_s)
    hover, held = _thirds(h, HOLDOUT_MIN_S)
    parts = [_thirds(s, EXCITATION_HOLDOUT_MIN_S) for s in found if s.mode in EXCITATION_MODES]
    holdout = tuple(sorted(w for _, w in [(hover, held), *parts] if w is not None))
    return Split(span, found, hover, tuple(fit for fit, _ in parts), holdout)


def _thirds(s: Stretch, min_s: float) -> tuple[Window, Window | None]:
    """A stretch's fitted part and its held-out last third (None: shorter than ``min_s``)."""
    if s.length_s < min_s:
        return (s.start_s, s.end_s), None
    cut = round(s.end_s - HOLDOUT_FRACTION * s.length_s, 3)
    return (s.start_s, cut), (cut, s.end_s)


def parse_windows(text: str, option: str) -> tuple[Window, ...]:
    """``START:END[,START:END...]`` (log seconds); one line naming ``option`` on bad input."""
    out = []
    for part in text.split(","):
        try:
            lo, hi = (float(x) for x in part.split(":"))
        except ValueError:
            raise InputError(f"{option}: {part!r} is not START:END (log seconds)") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
            raise InputError(f"{option}: {part!r}: need 0 <= START < END")
        out.append((lo, hi))
    return tuple(out)
