"""The compiled tick and loop around one controller's kernel: a template.

``loops.loop_for`` instantiates this file once per controller class, with the ``_CONTROLLER``
import below naming that class: as a copy on disk (in solo-sim's cache folder, see ``loops``)
that numba caches, so a second process loads numba's cache (or the loop's saved machine code,
``loops.loop_entry``) instead of compiling for seconds; or, for a class no copy could import
(one defined in a user's file loaded by path), in memory with ``CACHE`` set to False. This file
itself is never imported by solo-sim (it is read as text); it stays valid Python so the linter
and the reader see real code.

Per control tick, ``tick`` reads the MuJoCo state, converts it to the paper's frames, runs the
controller's kernel, computes the thrust, mixes to rotor thrusts (clamped in ``rotor`` mode),
writes the actuator controls and the disturbance torque, and records the row; ``loop`` runs ticks
and steps MuJoCo's C ``mj_step`` ``decim`` times per tick (zero-order hold).
"""

import math

import numpy as np

from solo_sim import params
from solo_sim.controllers.atsmc import ATSMC as _CONTROLLER  # the line a copy replaces
from solo_sim.frames import mj_to_paper_vec
from solo_sim.jit import njit
from solo_sim.mixer import clamp, thrusts_from_wrench
from solo_sim.plant.battery import P_BATTERY, S_V
from solo_sim.plant.layout import P_ACTUATE
from solo_sim.plant.motors import (
    P_EXPO,
    P_FIRMWARE,
    P_FREF,
    P_PWM_MAX,
    P_PWM_MIN,
    P_SMAX,
    P_VMAX,
    S_THRUST,
    allocate_firmware,
    thrust_from_pwm,
)
from solo_sim.plant.pipeline import actuate, sense_estimate
from solo_sim.sim.closed_loop import (
    _VP_ALT,
    _VP_C,
    _VP_FMAX,
    _VP_G,
    _VP_KD,
    _VP_KP,
    _VP_L,
    _VP_LIMITED,
    _VP_MASS,
    _VP_ZREF,
    STATUS_ENVELOPE,
    STATUS_MUJOCO,
    STATUS_NONFINITE,
    STATUS_OK,
)
from solo_sim.sim.loops import mj_step
from solo_sim.sim.record import record_true_state
from solo_sim.trace import (
    I_BATT,
    I_CMD,
    I_DIST,
    I_EST,
    I_IMU,
    I_OUT,
    I_PWM,
    I_REF,
    I_ROTOR,
    I_SAT,
    I_THRUST,
    I_WIND,
    I_X,
)

CACHE = True  # the line an in-memory instance replaces
kernel = _CONTROLLER.kernel


@njit(cache=CACHE)
def tick(qpos, qvel, qacc, ref, dist, cparams, cstate, vp, pp, ps, noise, wind, ctrl, qfrc,
         row, t):  # fmt: skip
    record_true_state(qpos, qvel, row, t)
    x = row[I_X : I_X + 9]
    for k in range(9):
        row[I_REF + k] = ref[k]
    # Sense and estimate: what the controller sees (the truth on the paper plant).
    xc = row[I_EST : I_EST + 9]
    sense_estimate(qpos, qvel, qacc, pp, ps, noise, x, xc, row[I_IMU : I_IMU + 6])
    # out[9] is the thrust column: NaN unless the controller allocates itself.
    kernel(xc, row[I_REF : I_REF + 9], cparams, cstate, row[I_OUT : I_THRUST + 1])
    thrust = row[I_THRUST]
    if not math.isfinite(thrust):
        accel = vp[_VP_G]
        if vp[_VP_ALT] != 0.0:
            accel += vp[_VP_KP] * (vp[_VP_ZREF] - qpos[2]) - vp[_VP_KD] * qvel[2]
        tilt = max(math.cos(xc[0]) * math.cos(xc[1]), params.MIN_TILT_COSINE)
        thrust = vp[_VP_MASS] * accel / tilt
        row[I_THRUST] = thrust
    for k in range(3):
        row[I_DIST + k] = dist[k]
        row[I_WIND + k] = wind[k]
    if pp[P_FIRMWARE] != 0.0:
        pwm = row[I_PWM : I_PWM + 4]
        row[I_SAT] = allocate_firmware(row[I_OUT], row[I_OUT + 1], row[I_OUT + 2], thrust,
                                       pp, ps, pwm)  # fmt: skip
        for k in range(4):
            row[I_CMD + k] = thrust_from_pwm(
                pwm[k],
                ps[S_V],
                pp[P_PWM_MIN],
                pp[P_PWM_MAX],
                pp[P_EXPO],
                pp[P_SMAX],
                pp[P_VMAX],
                pp[P_FREF],
            )
            row[I_ROTOR + k] = ps[S_THRUST + k]
        row[I_BATT] = ps[S_V] if pp[P_BATTERY] != 0.0 else np.nan
    else:
        f = thrusts_from_wrench(
            row[I_OUT], row[I_OUT + 1], row[I_OUT + 2], thrust, vp[_VP_L], vp[_VP_C]
        )
        saturated = 0.0
        for k in range(4):
            row[I_CMD + k] = f[k]
            fk = f[k]
            if vp[_VP_LIMITED] != 0.0:
                fk = clamp(fk, 0.0, vp[_VP_FMAX])
                if fk != f[k]:
                    saturated = 1.0
            row[I_ROTOR + k] = fk
            ctrl[k] = fk
        row[I_SAT] = saturated
        # The disturbance is a body torque: the free joint's rotational generalized forces
        # are in the body frame (FLU), so FRD -> FLU is the only conversion.
        qfrc[3], qfrc[4], qfrc[5] = mj_to_paper_vec(dist[0], dist[1], dist[2])

    for k in range(I_EST):
        # σ and α are NaN by contract for controllers that have none. The plant's columns
        # after I_EST feed the columns checked here (or are NaN by contract, PWM and
        # battery on plants without them).
        if not math.isfinite(row[k]) and not I_OUT + 3 <= k < I_OUT + 9:
            return STATUS_NONFINITE
    if abs(x[0]) > params.ROLL_PITCH_LIMIT_RAD or abs(x[1]) > params.ROLL_PITCH_LIMIT_RAD:
        return STATUS_ENVELOPE
    return STATUS_OK


@njit(cache=CACHE, nogil=True)
def loop(mp, dp, qpos, qvel, qacc, ctrl, qfrc, refs, dist, cp, cs, vp, pp, ps, noise, wind,
         rows, t, j0, j1, decim, flag):  # fmt: skip
    """Ticks j0..j1-1; returns (ticks done, status). ``flag[0]`` is set by the warning
    handler during mj_step, so a MuJoCo warning stops the loop at the step it happened.
    ``noise`` and ``wind`` have one row per tick, or a single row when the stage is off."""
    for j in range(j0, j1):
        nj = noise[min(j, noise.shape[0] - 1)]
        wj = wind[min(j, wind.shape[0] - 1)]
        code = tick(qpos, qvel, qacc, refs[j], dist[j], cp, cs, vp, pp, ps, nj, wj, ctrl,
                    qfrc, rows[j], t[j])  # fmt: skip
        if code != STATUS_OK:
            return j + 1, code
        for _ in range(decim):
            if pp[P_ACTUATE] != 0.0:
                actuate(qpos, qvel, pp, ps, wj, dist[j], ctrl, qfrc)
            mj_step(mp, dp)
        if flag[0] != 0.0:
            return j + 1, STATUS_MUJOCO
    return j1, STATUS_OK
