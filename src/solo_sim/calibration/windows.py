"""The fit and validation windows, and the one door from the records to a fit."""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

PathLike = str | os.PathLike[str]
Records = Mapping[str, Mapping[str, np.ndarray]]
Window = tuple[float, float]

# Log seconds (TimeMS / 1000). Loiter, airborne; then ACRO up to just before the ground strike
# at 239.09 s. The Loiter part between them is kept for validation.
FIT_WINDOWS_S: tuple[Window, ...] = ((86.0, 150.0), (217.2, 239.0))
VALIDATION_WINDOW_S: Window = (150.0, 217.2)
LOITER_WINDOW_S, ACRO_WINDOW_S = FIT_WINDOWS_S
# A calm hover inside the Loiter fit window (roll and pitch within about 1 deg, checked from ATT).
CALM_WINDOW_S: Window = (133.0, 137.0)
# On the ground and disarmed, up to the ARMED event at 72.6 s: neither a fit window nor the
# validation window, but ground data for what flight cannot show (the avionics' own draw).
DISARMED_WINDOW_S: Window = (0.0, 72.6)


@dataclass(frozen=True)
class Windows:
    """The log-time windows (s) of one calibration: the hover (Loiter) fit window, the
    excitation (ACRO) fit windows, and the windows of one log that some fits need (None: that
    log has none, and the fits that need it do not run). Held out, read by no fit: log171's
    validation window, and a 4.x log's ``holdout`` windows (calibration/segments.py)."""

    loiter: Window
    acro: tuple[Window, ...]
    validation: Window | None = None
    calm: Window | None = None
    disarmed: Window | None = None
    holdout: tuple[Window, ...] = ()

    @property
    def fit(self) -> tuple[Window, ...]:
        return (self.loiter, *self.acro)


LOG171_WINDOWS = Windows(LOITER_WINDOW_S, (ACRO_WINDOW_S,), VALIDATION_WINDOW_S, CALM_WINDOW_S,
                         DISARMED_WINDOW_S)  # fmt: skip


def fit_samples(
    records: Records, window: Window, windows: Windows = LOG171_WINDOWS
) -> dict[str, dict[str, np.ndarray]]:
    """The samples of every timed record type inside one fit window, and nothing else.

    ``window`` must be one of ``windows.fit`` (log171's: :data:`FIT_WINDOWS_S`); a sample inside
    the (closed) validation window or a held-out window is dropped even if the window overlaps
    it. Every fit in this package takes its data from here, so no held-out sample can reach a
    fit.
    """
    if window not in windows.fit:
        raise ValueError(f"{window} is not a fit window ({windows.fit})")
    held = (*(() if windows.validation is None else (windows.validation,)), *windows.holdout)
    return _select(records, window, exclude=held)


def disarmed_samples(records: Records) -> dict[str, dict[str, np.ndarray]]:
    """The samples inside :data:`DISARMED_WINDOW_S` (the ground before arming), for the numbers
    that only the motors' absence shows; no flight sample can reach them."""
    return _select(records, DISARMED_WINDOW_S, exclude=())


def validation_samples(
    records: Records, window: Window = VALIDATION_WINDOW_S
) -> dict[str, dict[str, np.ndarray]]:
    """The samples inside ``window`` (log171's :data:`VALIDATION_WINDOW_S`, or a 4.x log's
    held-out window): for validation only (:func:`validate`, ``solo-sim validate``), never a
    fit."""
    return _select(records, window, exclude=())


def _select(records: Records, window: Window, exclude: tuple[Window, ...]) -> dict[str, dict]:
    lo, hi = window
    out: dict[str, dict[str, np.ndarray]] = {}
    for rtype, cols in records.items():
        if "t_s" not in cols:
            continue
        t = np.asarray(cols["t_s"], dtype=float)
        keep = (t >= lo) & (t <= hi)
        for a, b in exclude:
            keep &= ~((t >= a) & (t <= b))
        out[rtype] = {c: np.asarray(v, dtype=float)[keep] for c, v in cols.items()}
    return out


def _segments(
    records: Records, ws: tuple[Window, ...] | None = None, windows: Windows = LOG171_WINDOWS
) -> list[dict]:
    return [fit_samples(records, w, windows) for w in (windows.fit if ws is None else ws)]
