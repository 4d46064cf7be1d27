"""The ``solo`` plant stepped by servo outputs: the physics side of ArduPilot's JSON backend.

One ``step`` per SITL frame: the four motor PWMs (ArduCopter's Quad-X order, which is the solo
plant's rotor order: 1 front-right CCW, 2 rear-left CCW, 3 front-left CW, 4 rear-right CW; on a
``frame = "plus"`` plant its Quad + order, FRAME_TYPE 0: 1 right CCW, 2 left CCW, 3 front CW,
4 back CW) go
through the plant's own motor path (latency, thrust curve with the battery's voltage, lag,
battery drain), the air (wind, rotor drag, flapping), and one MuJoCo step of 1/frame_rate s.
The state handed back is what ArduPilot's JSON backend wants, in its frames: gyro and specific
force in FRD, position and velocity in NED from the start point, the FRD-to-NED quaternion
(``frames.py`` converts; MuJoCo's world is x north, y west, z up). ArduPilot simulates GPS,
barometer and compass itself from that state, so the truth is sent: the plant's IMU noise,
filters and estimator are not in this path unless ``imu_noise`` adds the IMU's white noise and
gyro bias (its noise densities and bias spread, drawn per frame).

The vehicle starts at rest on the floor (its collision hull touching the ground plane, settled
for 1 s before t = 0), motors stopped, at the battery's idle current.
"""

import dataclasses
import math

import mujoco
import numpy as np

from ..frames import mj_to_paper_vec, mj_world_to_paper_body
from ..jit import njit
from ..params import GRAVITY_M_S2
from ..plant.aero import gust_span_m
from ..plant.battery import P_BATTERY, S_I, S_V
from ..plant.config import check_plant_rates
from ..plant.imu import noise_std_per_sample
from ..plant.layout import P_ACTUATE
from ..plant.motors import (
    P_ARM,
    P_C,
    P_EXPO,
    P_FREF,
    P_PLUS,
    P_PWM_MAX,
    P_PWM_MIN,
    P_SMAX,
    P_VMAX,
    RING,
    S_MODE,
    S_OMEGA,
    S_PWM,
    S_RING,
    S_THRUST,
    thrust_from_pwm,
    wrench_of_layout,
)
from ..plant.pipeline import actuate, plant_vectors
from ..plant.wind import sample_wind
from ..scenario import Scenario, SimConfig
from ..sim import mj_step, scenario_vehicle
from ..sim.record import record_true_state
from ..trace import (
    I_BATT,
    I_CMD,
    I_IMU,
    I_OUT,
    I_PWM,
    I_ROTOR,
    I_THRUST,
    I_WIND,
    I_X,
    N_COLUMNS,
)

SETTLE_S = 1.0  # on the floor before t = 0, so contact has settled when SITL starts
PIECE_S = 60.0  # wind (and IMU noise) are drawn this much simulated time at a time
# The state handed to ArduPilot per frame: timestamp, gyro (3), specific force (3), position
# (3), velocity (3), quaternion w x y z (4).
N_STATE = 17


@njit(cache=True, nogil=True)
def sitl_step(mp, dp, qpos, qvel, qacc, ctrl, qfrc, pp, ps, pwm, wind, noise, bias, dist,
              origin, row, state, t):  # fmt: skip
    """One frame: ``pwm`` (µs, 4 motors) through the plant, one mj_step; fills ``row`` (the
    Trace's columns this mode has) and ``state`` (what ArduPilot receives)."""
    for k in range(4):
        ps[S_PWM + k] = pwm[k]
    if pp[P_ACTUATE] != 0.0:
        actuate(qpos, qvel, pp, ps, wind, dist, ctrl, qfrc)
    mj_step(mp, dp)
    record_true_state(qpos, qvel, row, t)
    x = row[I_X : I_X + 9]
    # Specific force: the acceleration less gravity ((0, 0, -g) in MuJoCo's world), in FRD.
    w, qx, qy, qz = qpos[3], qpos[4], qpos[5], qpos[6]
    fx, fy, fz = mj_world_to_paper_body(w, qx, qy, qz, qacc[0], qacc[1], qacc[2] + GRAVITY_M_S2)
    imu = row[I_IMU : I_IMU + 6]
    for k in range(3):
        imu[k] = x[3 + k] + bias[k] + noise[k]
    imu[3], imu[4], imu[5] = fx + noise[3], fy + noise[4], fz + noise[5]
    total = 0.0
    for k in range(4):
        row[I_PWM + k] = pwm[k]
        row[I_CMD + k] = thrust_from_pwm(pwm[k], ps[S_V], pp[P_PWM_MIN], pp[P_PWM_MAX], pp[P_EXPO],
                                         pp[P_SMAX], pp[P_VMAX], pp[P_FREF])  # fmt: skip
        row[I_ROTOR + k] = ps[S_THRUST + k]
        total += ps[S_THRUST + k]
    layout = 2.0 if pp[P_PLUS] != 0.0 else 1.0  # LAYOUT_CODES: ArduCopter's + or X
    tr, tp, ty, _ = wrench_of_layout(ps[S_THRUST], ps[S_THRUST + 1], ps[S_THRUST + 2],
                                     ps[S_THRUST + 3], pp[P_ARM], pp[P_C], layout)  # fmt: skip
    row[I_OUT], row[I_OUT + 1], row[I_OUT + 2] = tr, tp, ty
    row[I_THRUST] = total
    row[I_BATT] = ps[S_V] if pp[P_BATTERY] != 0.0 else np.nan
    for k in range(3):
        row[I_WIND + k] = wind[k]
    state[0] = t
    for k in range(6):
        state[1 + k] = imu[k]
    state[7], state[8], state[9] = mj_to_paper_vec(qpos[0] - origin[0], qpos[1] - origin[1],
                                                   qpos[2] - origin[2])  # fmt: skip
    state[10], state[11], state[12] = mj_to_paper_vec(qvel[0], qvel[1], qvel[2])
    # MuJoCo's body-to-world quaternion as FRD-to-NED: (w, x, -y, -z) (frames.mj_to_paper_quat).
    state[13], state[14], state[15], state[16] = w, qx, -qy, -qz


# The reply's text around its 17 numbers (protocol.py): SITL's sscanf-based parser needs these
# compact separators and the leading newline. Numbers are written fixed-point: the timestamp
# with 12 decimals (SITL differences it; exact to 1e-12 s for 100 days), the rest with 9 (far
# below what SITL's floats resolve).
_PIECES = ('\n{"timestamp":', ',"imu":{"gyro":[', ",", ",", '],"accel_body":[', ",", ",",
           ']},"position":[', ",", ",", '],"velocity":[', ",", ",", '],"quaternion":[', ",", ",",
           ",", "]}\n")  # fmt: skip
TEXT = np.frombuffer("".join(_PIECES).encode("ascii"), dtype=np.uint8)
TEXT_BOUNDS = np.cumsum([0] + [len(p) for p in _PIECES]).astype(np.int64)
DECIMALS, TIME_DECIMALS = 9, 12
LIMIT = 1e9  # |value| at or above this (or not finite) is a diverged state: nothing is sent
REPLY_MAX = TEXT.size + N_STATE * (2 + 10 + TIME_DECIMALS)


@njit(cache=True, nogil=True)
def _put_fixed(out, pos, v, decimals):
    if v < 0.0:
        out[pos] = 45  # '-'
        pos += 1
        v = -v
    scale = np.int64(10) ** decimals
    q = np.int64(round(v * scale))
    whole, frac = q // scale, q % scale
    digits, w = 1, whole
    while w >= 10:
        w //= 10
        digits += 1
    for k in range(digits - 1, -1, -1):  # written from the last digit, no temporary
        out[pos + k] = 48 + whole % 10
        whole //= 10
    pos += digits
    out[pos] = 46  # '.'
    for k in range(decimals, 0, -1):
        out[pos + k] = 48 + frac % 10
        frac //= 10
    return pos + decimals + 1


@njit(cache=True, nogil=True)
def write_reply(state, text, bounds, out):
    """The reply for ``state`` into ``out``; returns its length, or -1 (nothing written) if a
    value is not finite or not below ``LIMIT`` (the timestamp: 1e6 s, 12 decimals in int64)."""
    for k in range(state.size):
        if not (math.isfinite(state[k]) and abs(state[k]) < (1e6 if k == 0 else LIMIT)):
            return -1
    pos = 0
    for k in range(state.size + 1):
        for b in range(bounds[k], bounds[k + 1]):
            out[pos] = text[b]
            pos += 1
        if k < state.size:
            pos = _put_fixed(out, pos, state[k], TIME_DECIMALS if k == 0 else DECIMALS)
    return pos


@njit(cache=True, nogil=True)
def sitl_frame(mp, dp, qpos, qvel, qacc, ctrl, qfrc, pp, ps, packet, pwm, wind, noise, bias,
               dist, origin, row, servos, state, text, bounds, reply, t):  # fmt: skip
    """A whole frame for the bridge: the servo packet's PWMs (after its 8-byte header) into
    ``pwm`` and ``servos`` (frame count, frame rate, every channel), ``sitl_step``, the reply
    written into ``reply``; returns the reply's length or -1 (a diverged state)."""
    servos[0] = packet[4] | (packet[5] << 8) | (packet[6] << 16) | (np.int64(packet[7]) << 24)
    servos[1] = packet[2] | (packet[3] << 8)
    for k in range(servos.size - 2):
        servos[2 + k] = packet[8 + 2 * k] | (packet[9 + 2 * k] << 8)
    for k in range(4):
        pwm[k] = servos[2 + k]
    sitl_step(mp, dp, qpos, qvel, qacc, ctrl, qfrc, pp, ps, pwm, wind, noise, bias, dist, origin,
              row, state, t)  # fmt: skip
    return write_reply(state, text, bounds, reply)


@dataclasses.dataclass
class SitlPhysics:
    """The plant and MuJoCo state of one SITL flight at ``frame_rate_hz`` frames per second."""

    scn: Scenario
    frame_rate_hz: int
    seed: int = 0
    imu_noise: bool = False

    def __post_init__(self) -> None:
        rate = self.frame_rate_hz
        # The plant's latency to whole frames: ArduPilot steps the physics 1/frame_rate at a time.
        plant = self.scn.plant
        plant = dataclasses.replace(plant, latency_s=round(plant.latency_s * rate) / rate)
        check_plant_rates(plant, rate, f"SITL frame rate {rate} Hz")
        self.scn = dataclasses.replace(self.scn, plant=plant, sim=SimConfig(rate, rate, "rotor"))
        self.vehicle = scenario_vehicle(self.scn)
        self.model = self.vehicle.model
        self.data = mujoco.MjData(self.model)
        self.rng = np.random.default_rng(self.seed)
        v = self.vehicle
        self.pp, self.ps, _, _ = plant_vectors(plant, v.arm_length_m, v.yaw_coefficient_m,
                                               v.mass_kg, rate, rate, 0, self.rng)  # fmt: skip
        # Motors stopped on the ground, the battery at its idle current.
        self.ps[S_THRUST : S_THRUST + 4] = 0.0
        self.ps[S_MODE : S_MODE + 4] = 0.0
        self.ps[S_OMEGA : S_OMEGA + 4] = 0.0
        self.ps[S_PWM : S_PWM + 4] = plant.motors.pwm_min_us
        self.ps[S_RING : S_RING + 4 * RING] = plant.motors.pwm_min_us
        if plant.battery is not None:
            b = plant.battery
            self.ps[S_I] = b.current_idle_a
            self.ps[S_V] = (
                b.open_circuit_v
                - b.discharge_v_per_mah * b.used_mah
                - (b.internal_resistance_ohm * b.current_idle_a)
            )
        self.bias = np.zeros(3)
        if self.imu_noise:
            self.bias[:] = self.rng.standard_normal(3) * plant.gyro_bias_std_rad_s
        self._ground()
        self.origin = self.data.qpos[:3].copy()  # home: NED positions are from here
        d = self.data
        # MjData's attributes make a new array object per access (about 1 µs each): taken once.
        self._head = (self.model._address, d._address, d.qpos, d.qvel, d.qacc, d.ctrl,
                      d.qfrc_applied, self.pp, self.ps)  # fmt: skip
        self.frame = 0  # frames stepped
        self._piece_start = -1
        self.row = np.full(N_COLUMNS, np.nan)
        self.state = np.zeros(N_STATE)
        self._dist = np.zeros(3)
        self._pwm = np.zeros(4)

    def _ground(self) -> None:
        """Rest the vehicle on the floor: its lowest collision geom at the floor, then settled."""
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
        mujoco.mj_forward(m, d)
        floor = m.geom("floor").id
        body = m.body("base_link").id
        gap = min(
            mujoco.mj_geomDistance(m, d, g, floor, 10.0, None)
            for g in range(m.ngeom)
            if m.geom_bodyid[g] == body and (m.geom_contype[g] or m.geom_conaffinity[g])
        )
        d.qpos[2] -= gap
        d.ctrl[:] = 0.0
        mujoco.mj_forward(m, d)
        for _ in range(round(SETTLE_S * self.frame_rate_hz)):
            mujoco.mj_step(m, d)
        d.time = 0.0
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)

    def _draw(self) -> None:
        """The next piece of wind and IMU noise (one generator, drawn in order, per piece)."""
        n = round(PIECE_S * self.frame_rate_hz)
        dt = 1.0 / self.frame_rate_hz
        span = gust_span_m(self.scn.plant.frame, self.vehicle.arm_length_m)
        self._wind = sample_wind(self.scn.plant.wind, dt, n, self.rng, span)
        self._noise = np.zeros((n, 6))
        if self.imu_noise:
            p = self.scn.plant
            sg = noise_std_per_sample(p.gyro_noise_density_rad_s_rthz, self.frame_rate_hz)
            sa = noise_std_per_sample(p.accel_noise_density_m_s2_rthz, self.frame_rate_hz)
            self._noise = self.rng.standard_normal((n, 6)) * np.array([sg, sg, sg, sa, sa, sa])
        self._piece_start = self.frame

    def _next(self) -> tuple[int, float]:
        """(row of this piece's wind and noise, the time the frame ends at)."""
        if self._piece_start < 0 or self.frame - self._piece_start >= len(self._wind):
            self._draw()
        return self.frame - self._piece_start, (self.frame + 1) / self.frame_rate_hz

    def step(self, pwm_us) -> np.ndarray:
        """Step one frame with the four motor PWMs (µs); returns the state ArduPilot receives
        (``N_STATE`` values, a buffer reused by the next step)."""
        j, t = self._next()
        self._pwm[:] = pwm_us[:4]
        sitl_step(*self._head, self._pwm, self._wind[j], self._noise[j], self.bias, self._dist,
                  self.origin, self.row, self.state, t)  # fmt: skip
        self.frame += 1
        return self.state

    def frame_reply(self, packet: np.ndarray, row: np.ndarray, servos: np.ndarray,
                    reply: np.ndarray) -> int:  # fmt: skip
        """The bridge's frame: ``packet`` (a servo packet's bytes, uint8, already checked) steps
        the physics; ``row`` and ``servos`` get the log's values, ``reply`` the JSON reply.
        Returns the reply's length, or -1 if the state diverged (the frame is still stepped)."""
        j, t = self._next()
        n = sitl_frame(*self._head, packet, self._pwm, self._wind[j], self._noise[j], self.bias,
                       self._dist, self.origin, row, servos, self.state, TEXT, TEXT_BOUNDS,
                       reply, t)  # fmt: skip
        self.frame += 1
        return n
