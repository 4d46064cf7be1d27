"""Building the MuJoCo model of the Solo and perturbing it with ``mujoco.MjSpec``.

The vehicle file holds Table 1's body. A scenario may add a payload and the paper's inertia
uncertainty ΔI. Both are folded into the one rigid body's explicit inertial (mass, centre of mass,
full inertia about it), computed here, checked for physical validity *before* MuJoCo sees it, and
written into the spec, which is then compiled. The payload also gets a massless visual box.

Payload placement (not in the paper, assumed): a solid box of 0.10 x 0.10 x 0.05 m slung 0.20 m
below the vehicle's centre of mass on the thrust axis (FRD offset (0, 0, 0.20) m). On the thrust
axis it adds no thrust moment arm; it adds inertia through its own box inertia and the
parallel-axis terms. Table 1 + ΔI alone is not a body (eigenvalue -2.95e-4 kg m²); with the
payload 0.10 m or 0.15 m below, the total still breaks the triangle inequality (by 9.2e-3 and
2.3e-3 kg m²); 0.20 m is the first 5 cm step that gives a physical body (eigenvalues 0.0131,
0.0351, 0.0440 kg m², triangle margin 4.2e-3 kg m²). The vehicle the controller flies then has
1.5-1.9 times Table 1's moments, while the controller still assumes Table 1.
"""

from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from . import params
from .errors import InputError, UnphysicalVehicleError
from .resources import scene_path

# The same constant as frames.T: the paper's FRD body axes as solo-sim's FLU body axes.
_T = np.diag([1.0, -1.0, -1.0])
_BODY = "base_link"
_ROTORS = ("rotor1", "rotor2", "rotor3", "rotor4")
_ACTUATORS = ("thrust1", "thrust2", "thrust3", "thrust4")
ACTUATIONS = ("ideal", "rotor")


@dataclass(frozen=True)
class _Layout:
    """Where a frame's rotors are: per motor the (x, y) direction in FLU, times the rotor offset
    per axis (the arm over ``divisor``), and the sign of its reaction torque about FLU's z-up (a
    CCW rotor, seen from above, yaws the body clockwise: -c); the motors the visual arms join."""

    divisor: float
    signs: tuple[tuple[float, float, float], ...]
    arm_x: tuple[int, int]
    arm_y: tuple[int, int]


_LAYOUTS = {
    # The model file's, the paper's Eqs. 3-5: rotor 1 aft, 2 left, 3 front, 4 right.
    "plus": _Layout(1.0, ((-1.0, 0.0, 1.0), (0.0, 1.0, -1.0), (1.0, 0.0, 1.0), (0.0, -1.0, -1.0)),
                    (0, 2), (3, 1)),
    # ArduCopter's Quad X (FRAME = 1, FRAME_TYPE 1): motor 1 front-right, 2 rear-left,
    # 3 front-left, 4 rear-right (FRD y is right, FLU y is left); motors 1 and 2 CCW.
    "x": _Layout(float(np.sqrt(2.0)),
                 ((1.0, -1.0, -1.0), (-1.0, 1.0, -1.0), (1.0, 1.0, 1.0), (-1.0, -1.0, 1.0)),
                 (3, 2), (1, 0)),
    # ArduCopter's Quad + (FRAME = 0, FRAME_TYPE 0; AP_MotorsMatrix::setup_quad_matrix, PLUS):
    # motor 1 right CCW, 2 left CCW, 3 front CW, 4 back CW.
    "arducopter_plus": _Layout(
        1.0, ((0.0, -1.0, -1.0), (0.0, 1.0, -1.0), (1.0, 0.0, 1.0), (-1.0, 0.0, 1.0)),
        (3, 2), (0, 1)),
}  # fmt: skip
ROTOR_LAYOUTS = tuple(_LAYOUTS)


@dataclass(frozen=True)
class VehicleConfig:
    """What a scenario changes on the vehicle. Vectors and ΔI are in the paper's FRD body frame."""

    payload_mass_kg: float = 0.0
    payload_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.20)
    payload_size_m: tuple[float, float, float] = (0.10, 0.10, 0.05)
    inertia_delta_kg_m2: tuple[tuple[float, float, float], ...] = ((0.0,) * 3,) * 3
    rotor_max_thrust_n: float | None = None  # None: the model file's value
    mass_kg: float | None = None  # the vehicle's own mass without payload; None: Table 1's
    arm_length_m: float | None = None  # centre of mass to each rotor's axis; None: Table 1's


@dataclass(frozen=True)
class Vehicle:
    """A compiled model and the numbers the loop needs from it."""

    model: mujoco.MjModel
    mass_kg: float
    inertia_frd_kg_m2: np.ndarray  # 3x3 about the centre of mass, FRD axes
    arm_length_m: float
    yaw_coefficient_m: float  # c in Eq. 5
    rotor_max_thrust_n: float
    actuation: str


def box_inertia(mass_kg: float, size_m) -> np.ndarray:
    """Inertia of a solid box about its centre (size = full edge lengths)."""
    a, b, c = size_m
    return mass_kg / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])


def _parallel_axis(mass_kg: float, r: np.ndarray) -> np.ndarray:
    return mass_kg * (float(r @ r) * np.eye(3) - np.outer(r, r))


def composite_inertial(cfg: VehicleConfig) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass (kg), centre of mass (FRD, m, from the vehicle's CoM) and inertia about it (FRD)."""
    m0 = params.MASS_KG if cfg.mass_kg is None else cfg.mass_kg
    mp = cfg.payload_mass_kg
    inertia = np.diag(params.INERTIA_KG_M2)
    mass = m0 + mp
    rp = np.asarray(cfg.payload_offset_m, dtype=float)
    com = mp * rp / mass
    inertia = (
        inertia
        + _parallel_axis(m0, -com)
        + box_inertia(mp, cfg.payload_size_m)
        + _parallel_axis(mp, rp - com)
        + np.asarray(cfg.inertia_delta_kg_m2, dtype=float)
    )
    return mass, com, inertia


def check_physical(mass_kg: float, inertia: np.ndarray, where: str) -> None:
    """Refuse a body that no real object could be, with a message naming ``where``."""
    if not mass_kg > 0.0:
        raise UnphysicalVehicleError(f"{where}: total mass must be > 0 kg, got {mass_kg:g} kg")
    eig = np.linalg.eigvalsh(inertia)
    shown = ", ".join(f"{e:.4g}" for e in eig)
    if not np.all(eig > 0.0):
        raise UnphysicalVehicleError(
            f"{where}: the vehicle's inertia is not positive definite (eigenvalues {shown} kg m^2)"
        )
    a, b, c = eig
    if a + b < c * (1.0 - 1e-12):
        raise UnphysicalVehicleError(
            f"{where}: the vehicle's principal moments break the triangle inequality "
            f"(eigenvalues {shown} kg m^2; the two smaller must sum to at least the largest)"
        )


def build_vehicle(
    cfg: VehicleConfig,
    actuation: str,
    timestep_s: float,
    where: str = "vehicle",
    frame: str = "plus",
) -> Vehicle:
    """Compile the scene with the vehicle perturbed as ``cfg`` says.

    ``actuation`` is ``"ideal"`` (rotor thrust unlimited, negative included, so any torque the
    controller asks for is delivered: the paper's assumption) or ``"rotor"`` (each rotor clamped to
    [0, F_max]). ``frame`` is the rotor layout (``ROTOR_LAYOUTS``, ``PlantConfig.rotor_layout``):
    ``"plus"`` (the paper's Eqs. 3-5, the model file as written), ``"x"`` (the real Solo: rotors
    moved to 45 deg, same arm length, Quad-X order and spin directions) or ``"arducopter_plus"``
    (ArduCopter's Quad + order); see ``_LAYOUTS``. ``where`` prefixes error messages (the
    scenario file).
    Compiling takes tens of milliseconds, so models are cached: a sweep compiles each distinct
    vehicle once per process. The model is never written to by a run, so sharing it is safe.
    """
    _check(cfg, actuation, where, frame)
    return _compiled(cfg, actuation, timestep_s, frame)


def vehicle_spec(
    cfg: VehicleConfig,
    actuation: str,
    timestep_s: float,
    where: str = "vehicle",
    frame: str = "plus",
) -> mujoco.MjSpec:
    """The spec ``build_vehicle`` compiles, checked the same way and not cached: a new one per
    call, for a caller that writes it out (``spec.to_xml()``) or edits it further."""
    _check(cfg, actuation, where, frame)
    return _spec(cfg, actuation, timestep_s, frame)


def _check(cfg: VehicleConfig, actuation: str, where: str, frame: str) -> None:
    if actuation not in ACTUATIONS:
        raise InputError(f"{where}: sim.actuation: must be one of {ACTUATIONS}, got {actuation!r}")
    if frame not in _LAYOUTS:
        raise InputError(f"{where}: plant.frame: unknown rotor layout {frame!r}")
    if cfg not in _PHYSICAL:  # the check is a third of a batch vehicle's set-up: once per config
        mass, _, inertia_frd = composite_inertial(cfg)
        check_physical(mass, inertia_frd, f"{where}: vehicle.inertia_delta / vehicle.payload_*")
        if len(_PHYSICAL) > 4096:
            _PHYSICAL.clear()
        _PHYSICAL.add(cfg)


_PHYSICAL: set = set()  # configurations that passed check_physical


def _place_rotors(spec: mujoco.MjSpec, layout: str, arm_m: float | None) -> None:
    """Rotor sites, discs, reaction-torque signs and visual arms as ``layout`` has them, at
    ``arm_m`` from the centre (None: the model file's arm)."""
    l_m = float(np.hypot(*spec.site(_ROTORS[0]).pos[:2])) if arm_m is None else arm_m
    lay = _LAYOUTS[layout]
    a = l_m / lay.divisor if lay.divisor != 1.0 else l_m
    pos = [[sx * a, sy * a, 0.0] for sx, sy, _ in lay.signs]
    for k, (_, _, yaw) in enumerate(lay.signs):
        spec.site(_ROTORS[k]).pos = pos[k]
        disc = spec.geom(f"rotor{k + 1}_disc")
        disc.pos = [pos[k][0], pos[k][1], disc.pos[2]]
        gear = list(spec.actuator(_ACTUATORS[k]).gear)
        gear[5] = yaw * abs(gear[5])
        spec.actuator(_ACTUATORS[k]).gear = gear
    spec.geom("arm_x").fromto = [*pos[lay.arm_x[0]], *pos[lay.arm_x[1]]]
    spec.geom("arm_y").fromto = [*pos[lay.arm_y[0]], *pos[lay.arm_y[1]]]


def _spec(cfg: VehicleConfig, actuation: str, timestep_s: float, frame: str) -> mujoco.MjSpec:
    """The scene's spec with the vehicle as ``cfg`` says (inputs already checked)."""
    mass, com_frd, inertia_frd = composite_inertial(cfg)
    spec = mujoco.MjSpec.from_file(str(scene_path()))
    spec.option.timestep = timestep_s
    if frame != "plus" or cfg.arm_length_m is not None:
        _place_rotors(spec, frame, cfg.arm_length_m)
    body = spec.body(_BODY)
    perturbed = cfg.payload_mass_kg > 0.0 or np.any(np.asarray(cfg.inertia_delta_kg_m2))
    if cfg.mass_kg is not None or perturbed:
        inertia_flu = _T @ inertia_frd @ _T
        body.mass = mass
        body.ipos = _T @ com_frd
        body.inertia = [0.0, 0.0, 0.0]
        body.fullinertia = [
            inertia_flu[0, 0], inertia_flu[1, 1], inertia_flu[2, 2],
            inertia_flu[0, 1], inertia_flu[0, 2], inertia_flu[1, 2],
        ]  # fmt: skip
    if cfg.payload_mass_kg > 0.0:
        geom = body.add_geom()
        geom.name = "payload"
        geom.type = mujoco.mjtGeom.mjGEOM_BOX
        geom.size = 0.5 * np.asarray(cfg.payload_size_m)
        geom.pos = _T @ np.asarray(cfg.payload_offset_m)
        geom.contype = geom.conaffinity = 0
        geom.group = 2
        geom.rgba = [0.8, 0.7, 0.2, 1.0]
    for name in _ACTUATORS:
        act = spec.actuator(name)
        if cfg.rotor_max_thrust_n is not None:
            act.ctrlrange = [0.0, cfg.rotor_max_thrust_n]
        if actuation == "ideal":
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    return spec


@lru_cache(maxsize=32)
def _compiled(cfg: VehicleConfig, actuation: str, timestep_s: float, frame: str) -> Vehicle:
    _, _, inertia_frd = composite_inertial(cfg)
    spec = _spec(cfg, actuation, timestep_s, frame)
    model = spec.compile()

    arms = [float(np.hypot(*model.site(s).pos[:2])) for s in _ROTORS]
    yaw = [abs(float(model.actuator(a).gear[5])) for a in _ACTUATORS]
    return Vehicle(
        model=model,
        mass_kg=float(model.body(_BODY).mass[0]),
        inertia_frd_kg_m2=inertia_frd,
        arm_length_m=arms[0],
        yaw_coefficient_m=yaw[0],
        rotor_max_thrust_n=float(model.actuator(_ACTUATORS[0]).ctrlrange[1]),
        actuation=actuation,
    )
