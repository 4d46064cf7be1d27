"""A flight log from the simulator: a plant flies a log's rate targets, sampled as the log samples.

The firmware's rate loop alone (the ``pid`` with ``rate_mode = 1``, the log's gains) flies the
body-rate targets of the log's RATE records (RDes/PDes/YDes, cd/s) on a given plant, and the run
is read back the way ArduCopter 3.3's DataFlash logging reads the vehicle: snapshots of the
current values at the log's own record times (no averaging), in the log's units and
quantisation. The result has :func:`flightlog.read_records`'s structure, so every fit and check
that reads a log reads it unchanged. What a record type holds:

* ``IMU``, ``IMU2``, ``IMU3``: ``GyrX/Y/Z`` (rad/s), ``AccX/Y/Z`` (m/s²), the filtered sensor
  the controller reads (all three the same: the plant has one IMU);
* ``RCOU``: ``Ch1``-``Ch4``, the four motor PWMs in whole µs;
* ``RATE``: the targets as given, ``R/P/Y`` the filtered gyro and ``ROut/POut/YOut`` the rate
  controller's output in servo units (±4500 full scale, the mixer's unit);
* ``CURR``: ``Volt`` in whole centivolts (the battery's terminal voltage) and, with a battery
  model, ``Curr`` in whole centiamps (its current, from the rotors' thrust as the plant draws
  it).

Every record has ``TimeMS`` and ``t_s`` (log seconds); the run starts at the first RATE time.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..controllers import controller_class
from ..controllers.pid import CDS_PER_RAD_S, PIDGains
from ..plant.config import Battery, PlantConfig
from ..plant.motors import torque_per_servo
from ..references import BodyRateReference
from ..scenario import ControllerConfig, Scenario, SimConfig, ThrustConfig, resolve_rates
from ..sim import run
from ..trace import Trace

Records = dict[str, dict[str, np.ndarray]]
IMU_TYPES = ("IMU", "IMU2", "IMU3")


def rate_loop_log(
    plant: PlantConfig,
    rate_t_s: np.ndarray,
    rate_targets_cds: np.ndarray,
    times_s: dict[str, np.ndarray],
    gains: PIDGains | None = None,
    seed: int = 0,
) -> Records:
    """``plant`` flying the rate targets (k, 3) at ``rate_t_s`` (log seconds, increasing).

    ``times_s`` maps the record types to write (``IMU``, ``IMU2``, ``IMU3``, ``RCOU``, ``CURR``;
    RATE is written at ``rate_t_s``) to their log times; samples past the run's end are left out
    (the simulator stops a run at |roll| or |pitch| > 90 deg: ACRO's flip ends it 0.07 s
    early). ``gains``: the pid's (default: the bundled log's), run with ``rate_mode = 1``.
    """
    t0 = float(rate_t_s[0])
    g = gains if gains is not None else controller_class("pid").default_gains()
    ref = BodyRateReference(np.asarray(rate_t_s, float) - t0, rate_targets_cds / CDS_PER_RAD_S)
    scn = Scenario(
        name="synthetic-rate-loop",
        source="synthetic",
        text="# the rate loop on a log's RATE targets\n",
        reference=ref,
        plant=plant,
        seed=seed,
        thrust=ThrustConfig(altitude_hold=True),
        controller=ControllerConfig("pid", replace(g, rate_mode=1.0)),
    )
    scn = replace(scn, sim=resolve_rates(SimConfig(), "pid"))
    rate_hz = scn.sim.control_rate_hz
    scn = replace(scn, duration_s=math.floor((rate_t_s[-1] - t0) * rate_hz) / rate_hz)
    result = run(scn)
    tr = result.trace
    v = result.vehicle
    m = plant.motors
    k_rp, k_yaw = torque_per_servo(v.arm_length_m, v.yaw_coefficient_m, m.pwm_min_us,
                                   m.pwm_max_us, m.ref_thrust_n)  # fmt: skip
    out: Records = {}
    for rtype, t in times_s.items():
        out[rtype] = _columns(rtype, tr, np.asarray(t, float), t0, (k_rp, k_rp, k_yaw),
                              plant.battery)  # fmt: skip
    rate = _columns("RATE", tr, np.asarray(rate_t_s, float), t0, (k_rp, k_rp, k_yaw))
    n = len(rate["t_s"])
    for c, tgt in zip(("RDes", "PDes", "YDes"), np.asarray(rate_targets_cds).T, strict=True):
        rate[c] = np.asarray(tgt, float)[:n]
    out["RATE"] = rate
    return out


def _snapshot(tr: Trace, t: np.ndarray, t0: float) -> np.ndarray:
    """Row index of the last control tick at or before each log time (a DataFlash snapshot)."""
    return np.floor((t - t0) * tr.control_rate_hz + 1e-9).astype(int)


def _columns(
    rtype: str, tr: Trace, t: np.ndarray, t0: float, servo_n_m, battery: Battery | None = None
) -> dict[str, np.ndarray]:
    t = t[(t >= t0)]
    k = _snapshot(tr, t, t0)
    keep = k < len(tr)
    t, k = t[keep], k[keep]
    cols: dict[str, np.ndarray] = {"TimeMS": np.round(t * 1000.0), "t_s": t}
    gyro = [tr[f"gyro_{a}"][k] for a in "xyz"]
    if rtype in IMU_TYPES:
        for a, x in zip("XYZ", gyro, strict=True):
            cols[f"Gyr{a}"] = x
        for a in "xyz":
            cols[f"Acc{a.upper()}"] = tr[f"accel_{a}"][k]
    elif rtype == "RCOU":
        for i in range(4):
            cols[f"Ch{i + 1}"] = np.round(tr[f"rotor_pwm{i + 1}"][k])
    elif rtype == "CURR":
        cols["Volt"] = np.round(tr["battery_v"][k] * 100.0)
        if battery is not None:  # the battery model's current at the rotors' applied thrusts
            t32 = sum(np.maximum(tr[f"rotor_thrust{i + 1}"][k], 0.0) ** 1.5 for i in range(4))
            amps = battery.current_idle_a + battery.current_coefficient_a_per_n1p5 * t32
            cols["Curr"] = np.round(amps * 100.0)
    elif rtype == "RATE":
        for c, x in zip(("R", "P", "Y"), gyro, strict=True):
            cols[c] = x * CDS_PER_RAD_S
        for c, name, s in zip(("ROut", "POut", "YOut"), ("roll", "pitch", "yaw"), servo_n_m,
                              strict=True):  # fmt: skip
            cols[c] = tr[f"tau_{name}"][k] / s
    else:
        raise ValueError(f"no synthetic {rtype} records (known: IMU*, RCOU, CURR, RATE)")
    return cols
