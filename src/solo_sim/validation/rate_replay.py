"""The rate-loop replay: the log's rate targets drive the firmware's rate controller on a plant.

ArduCopter's RATE records (10 Hz snapshots of the 400 Hz loop) log the rate controller's targets
(RDes, PDes, YDes) and the measured body rates (R, P, Y), FRD: Copter 3.3 in centidegrees per second
(checked on log171.bin: R, P, Y against IMU3's gyro in deg/s have slope 99.7-99.9, correlation
0.92-1.0), Copter 4.x in degrees per second (its FMTU units ``k``; AC_AttitudeControl::Write_Rate
logs ``rate_bf_targets() * RAD_TO_DEG``). Here the targets, interpolated linearly between samples
(``references.BodyRateReference``), drive the ``pid``'s rate loop alone (``rate_mode = 1``:
AC_AttitudeControl::rate_controller_run and rate_bf_to_motor_roll/pitch/yaw of the Solo's firmware),
on ``plant``, in shots of :data:`SHOT_S` seconds, each from the logged attitude at its start. The
simulated body rates the controller saw (``est_p, est_q, est_r``: the IMU's filtered gyro on the
solo plant) are sampled at the log's RATE times and compared with the logged ones: the rate loop's
fidelity without the angle loop's or Loiter's position loop's open-loop drift in between.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..controllers import controller_class
from ..errors import InputError
from ..plant.config import PlantConfig, preset
from ..references import BodyRateReference
from ..runner import run_one_of_many
from ..scenario import ControllerConfig, resolve_rates
from .flightlog import firmware_major, read_attitude, read_records
from .replay import log_scenario

RATE_AXES = ("p", "q", "r")
# RATE columns (target, measured) per body axis, centidegrees per second.
_RATE_COLUMNS = {"p": ("RDes", "R"), "q": ("PDes", "P"), "r": ("YDes", "Y")}
CDEG = 100.0  # centidegrees per degree
# Seconds per shot. The replay has no angle loop, so the simulated attitude drifts from the
# log's as rate errors integrate (on 86-150 s: 20 deg of pitch within seconds, and the paper
# plant past 90 deg after 39 s in one 64 s shot), and a tilted vehicle's thrust and airspeed
# are no longer the log's. Each shot restarts from the logged attitude (its body rates from
# zero: the rate loop catches up within about 0.2 s). 10 s: short against that drift, long
# against the rate loop's settling. Chosen on 86-150 s.
SHOT_S = 10.0


def prediction(plant: str | PlantConfig) -> PlantConfig:
    """The plant's deterministic part: the same plant with its turbulence's random draw off.

    What the rate-loop replay's R² scores. R² asks how much of the real rates' variance the
    simulation explains; a seeded Dryden draw cannot be the day's gusts, so flying one only adds
    its own variance to the error (on 86-150 s, W20 4.9 m/s took the solo plant's roll R² from
    0.44 to 0.29). The conditional mean, the plant without the draw, is the best predictor in
    that sense (a predictor, not a simulator, in Ljung's terms). The turbulence is scored where
    a random draw can be compared with the real vehicle: in spectra (the attitude replay's
    error-spectrum ratios), and the full plant's R² is reported beside this one.
    """
    cfg = preset(plant) if isinstance(plant, str) else plant
    return replace(cfg, wind=replace(cfg.wind, turbulence_w20_m_s=0.0))


@dataclass
class RateReplay:
    """Log RATE times in the window and, per body axis (p, q, r), deg/s: the targets, the real
    rates and the simulated ones (NaN past the end of a run that stopped early)."""

    plant: str
    t_s: np.ndarray
    ref_dps: dict[str, np.ndarray]
    real_dps: dict[str, np.ndarray]
    sim_dps: dict[str, np.ndarray]
    status: str
    reason: str


def read_rates(log_path: Path, window_s: tuple[float, float]) -> tuple[np.ndarray, dict, dict]:
    """The RATE samples with ``start <= t_s <= end``: (t_s, targets, measured), deg/s; fewer
    than two (or no RATE records at all) is an input error."""
    rate = read_records(log_path, ("RATE",))["RATE"]
    if not rate:
        raise InputError(f"{log_path}: no RATE records (the rate-loop replay needs them)")
    keep = (rate["t_s"] >= window_s[0]) & (rate["t_s"] <= window_s[1])
    if np.count_nonzero(keep) < 2:
        raise InputError(
            f"{log_path}: fewer than 2 RATE records in {window_s[0]:g}:{window_s[1]:g} s"
        )
    per_deg = CDEG if firmware_major(log_path) < 4 else 1.0
    ref = {a: rate[c][keep] / per_deg for a, (c, _) in _RATE_COLUMNS.items()}
    real = {a: rate[c][keep] / per_deg for a, (_, c) in _RATE_COLUMNS.items()}
    return rate["t_s"][keep], ref, real


def rate_replay(
    log_path: Path,
    window_s: tuple[float, float],
    plant: str | PlantConfig = "solo",
    seed: int = 0,
    shot_s: float = SHOT_S,
) -> RateReplay:
    """The log's RATE targets in ``window_s`` (log seconds) drive the pid's rate loop on
    ``plant`` (a preset's name or a whole plant, e.g. a deliberately wrong one), in shots of
    ``shot_s`` seconds, each from the logged attitude at its first RATE sample (seed
    ``seed + shot``). The status is the first shot's that did not finish ok, with its log time."""
    t, ref, real = read_rates(log_path, window_s)
    att = read_attitude(log_path)
    shot = np.floor((t - t[0]) / shot_s).astype(int)
    if np.count_nonzero(shot == shot[-1]) < 2:  # a lone last sample joins the shot before it
        shot[shot == shot[-1]] = max(shot[-1] - 1, 0)
    sim = {a: np.full(len(t), np.nan) for a in RATE_AXES}
    status, reason, preset_name = "ok", "", ""
    for i in np.unique(shot):
        idx = np.flatnonzero(shot == i)
        res, preset_name, hz = _shot(log_path, att, t[idx], ref, idx, plant, seed + int(i))
        tr = res.trace
        if status == "ok" and res.status != "ok":
            status, reason = res.status, f"shot from {t[idx[0]]:.1f} s: {res.reason or ''}"
        if not len(tr):
            continue
        t_rel = t[idx] - t[idx[0]]
        k = np.minimum(np.round(t_rel * hz).astype(int), len(tr) - 1)
        reached = t_rel <= tr["t_s"][-1] + 0.5 / hz
        for a in RATE_AXES:
            sim[a][idx[reached]] = np.degrees(tr[f"est_{a}"][k[reached]])
    return RateReplay(preset_name, t, ref, real, sim, status, reason)


def _shot(log_path, att, t, ref, idx, plant, seed):
    """One shot: the targets at ``t`` (log seconds; ``ref`` sampled at ``idx``) from the logged
    attitude at ``t[0]``: the run's result, the plant's preset name and the control rate (Hz)."""
    t_rel = t - t[0]
    attitude = tuple(float(np.interp(t[0], att.t_s, getattr(att, f"{a}_deg")))
                     for a in ("roll", "pitch", "yaw"))  # fmt: skip
    targets = np.radians(np.stack([ref[a][idx] for a in RATE_AXES], axis=1))
    base = log_scenario(log_path, (t[0], t[-1]), BodyRateReference(t_rel, targets), attitude, plant)
    gains = replace(controller_class("pid").default_gains(), rate_mode=1.0)
    scn = replace(base, controller=ControllerConfig("pid", gains), seed=seed,
                  sim=resolve_rates(base.sim, "pid"))  # fmt: skip
    hz = scn.sim.control_rate_hz
    # Past the shot's last sample by a tick, so that sample is flown (the targets hold there).
    scn = replace(scn, duration_s=(math.ceil(t_rel[-1] * hz) + 1) / hz)
    return run_one_of_many(scn, None).result, base.plant.preset, hz
