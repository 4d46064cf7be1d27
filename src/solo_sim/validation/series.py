"""A quantity of the real and a simulated vehicle on the log's sample times, and its CSV."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Series:
    """One quantity on the log's sample times ``t_s`` in a window, per axis: the real vehicle's
    set-points and response, and the simulated vehicle's. ``sim_ref`` is the simulation's own
    set-points where they are not the real ones (a SITL flight makes its own from the sticks);
    None: it flew the real ones. NaN in ``sim``: not reached (a run that stopped early)."""

    t_s: np.ndarray
    ref: dict[str, np.ndarray]
    real: dict[str, np.ndarray]
    sim: dict[str, np.ndarray]
    sim_ref: dict[str, np.ndarray] | None = None

    def sim_reference(self, axis: str) -> np.ndarray:
        return (self.sim_ref or self.ref)[axis]


def series_csv(
    t_s: np.ndarray,
    axes: tuple[str, ...],
    unit: str,
    rows: dict[str, tuple[dict[str, np.ndarray], dict[str, np.ndarray]]],
) -> str:
    """Columns ``t_s, who, <axis>_<unit>..., <axis>_ref_<unit>...``: for each ``who`` (in
    order) its values and its set-points at every time."""
    f = io.StringIO(newline="")
    wr = csv.writer(f)
    wr.writerow(["t_s", "who", *(f"{a}_{unit}" for a in axes), *(f"{a}_ref_{unit}" for a in axes)])
    for who, (values, ref) in rows.items():
        for i, t in enumerate(t_s):
            wr.writerow([f"{t:.3f}", who, *(f"{values[a][i]:.4f}" for a in axes),
                         *(f"{ref[a][i]:.4f}" for a in axes)])  # fmt: skip
    return f.getvalue()


def csv_of(s: Series, axes: tuple[str, ...], unit: str, who: str) -> str:
    """The real rows (``who = real``), then the simulation's as ``who``, each with its own
    set-points."""
    sim_ref = {a: s.sim_reference(a) for a in axes}
    return series_csv(s.t_s, axes, unit, {"real": (s.real, s.ref), who: (s.sim, sim_ref)})
