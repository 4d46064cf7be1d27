"""Identify the real Solo's plant numbers from its DataFlash log (``solo-sim calibrate``).

:func:`calibrate` reads ``data/solo-flight/log171.bin``, fits the thrust curve's scale, the
actuation lag and effectiveness, the sensor noise, the rotor drag and wind, and the battery, and
writes ``calibration.toml`` (the numbers) and ``calibration.md`` (each fit explained, with a figure
per fit in ``figures/``), beside the twin's files. ``models/solo/`` is that folder for log171;
:func:`load_calibration` reads a ``calibration.toml`` back.

Identification and validation are kept apart structurally: every fit gets its samples from
:func:`fit_samples`, which returns only the samples of one of :data:`FIT_WINDOWS_S` and never one
inside :data:`VALIDATION_WINDOW_S`; nothing else in this package hands a fit any data. The
validation window is used afterwards, by :func:`validate`, to check the fitted models on data they
have not seen; those checks go to the report, never into an entry.

Every fitting function takes ``records`` in the structure
:func:`solo_sim.validation.flightlog.read_records` returns (``{type: {column: array, "t_s":
array}}``), so synthetic records test them too. Standard errors come from a block bootstrap
over 1 s blocks (stratified by fit window, fixed seed), which respects the strong
correlation of neighbouring 50 Hz samples.

One concept per module: :mod:`.windows` (the fit and validation windows, the one door to the
data), :mod:`.signals` (log signals of a segment), :mod:`.stats` (bootstrap, least squares),
:mod:`.entries` (entries and calibration.toml), the fits :mod:`.thrust`, :mod:`.parameters`,
:mod:`.actuation`, :mod:`.noise`, :mod:`.drag`, :mod:`.battery`, :mod:`.flapping`,
:mod:`.turbulence`, then :mod:`.run` (every fit, the validation, the files), :mod:`.figures`
and :mod:`.report`.
"""

from ..params import ARM_LENGTH_M, GRAVITY_M_S2, INERTIA_KG_M2, MASS_KG, YAW_COEFFICIENT_M
from .actuation import (
    AXES,
    HIGHPASS_SAMPLES,
    LOOP_S,
    R2_TOLERANCE,
    TABLE1_INERTIA,
    TAU_GRID_S,
    fit_actuation,
)
from .battery import fit_battery
from .drag import fit_drag
from .entries import REQUIRED_ENTRIES, Calibration, Entry, load_calibration, to_toml
from .figures import all_figures
from .flapping import fit_flapping
from .noise import BAND_HZ, SMOOTH_SAMPLES, densities, fit_noise, folded_response
from .parameters import param_entries
from .report import calibration_report
from .run import GENERATOR, calibrate, fit_all, validate
from .signals import IMUS, RATE_IMU, RECORD_TYPES
from .signals import _rotation as _rotation  # private; tests/test_calibration.py uses it
from .stats import BLOCK_S, BOOTSTRAP_N, SEED
from .thrust import ARM_HALF_M, ThrustModel, body_torques, fit_thrust
from .turbulence import fit_turbulence
from .windows import (
    ACRO_WINDOW_S,
    CALM_WINDOW_S,
    DISARMED_WINDOW_S,
    FIT_WINDOWS_S,
    LOITER_WINDOW_S,
    VALIDATION_WINDOW_S,
    PathLike,
    Records,
    Window,
    disarmed_samples,
    fit_samples,
    validation_samples,
)

__all__ = [
    "ACRO_WINDOW_S",
    "ARM_HALF_M",
    "ARM_LENGTH_M",
    "AXES",
    "BAND_HZ",
    "BLOCK_S",
    "BOOTSTRAP_N",
    "CALM_WINDOW_S",
    "DISARMED_WINDOW_S",
    "FIT_WINDOWS_S",
    "GENERATOR",
    "GRAVITY_M_S2",
    "HIGHPASS_SAMPLES",
    "IMUS",
    "INERTIA_KG_M2",
    "LOITER_WINDOW_S",
    "LOOP_S",
    "MASS_KG",
    "R2_TOLERANCE",
    "RATE_IMU",
    "RECORD_TYPES",
    "REQUIRED_ENTRIES",
    "SEED",
    "SMOOTH_SAMPLES",
    "TABLE1_INERTIA",
    "TAU_GRID_S",
    "VALIDATION_WINDOW_S",
    "YAW_COEFFICIENT_M",
    "Calibration",
    "Entry",
    "PathLike",
    "Records",
    "ThrustModel",
    "Window",
    "all_figures",
    "body_torques",
    "calibrate",
    "calibration_report",
    "densities",
    "disarmed_samples",
    "fit_actuation",
    "fit_all",
    "fit_battery",
    "fit_drag",
    "fit_flapping",
    "fit_noise",
    "fit_samples",
    "fit_thrust",
    "fit_turbulence",
    "folded_response",
    "load_calibration",
    "param_entries",
    "to_toml",
    "validate",
    "validation_samples",
]
