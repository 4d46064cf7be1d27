"""``/scene``: the vehicle drawn from its MJCF geoms, rotor thrust arrows and the reference.

Each message is a ``foxglove.SceneUpdate`` with three entities:

* ``vehicle`` (frame ``base_link``, frame-locked): one primitive per visual geom of the model
  (boxes as cubes; capsules and cylinders as cylinders), in the geoms' own colours;
* ``thrust`` (frame ``base_link``): one arrow per rotor along the body z axis, 0.01 m per N
  (pointing down for the negative thrust that ``ideal`` actuation allows);
* ``reference`` (frame ``world``): a translucent x/y/z axis triad at the vehicle's position with
  the reference attitude, to compare with ``base_link``.

The vehicle is repeated in every message so that a viewer that seeks anywhere shows it.
Published at 50 Hz of simulation time (every control tick if the control rate is lower).
"""

import math
import weakref
from dataclasses import dataclass

import mujoco
import numpy as np
from foxglove_schemas_protobuf.ArrowPrimitive_pb2 import ArrowPrimitive
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.CylinderPrimitive_pb2 import CylinderPrimitive
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3

from ..frames import paper_euler_to_mj_quat
from ..jit import entry, njit
from ..trace import INDEX, Trace
from .encoding import Form, Layout

SCENE_RATE_HZ = 50
THRUST_M_PER_N = 0.01
AXIS_LENGTH_M = 0.5
_VISUAL_GROUP = 2
_BODY = "base_link"
_WORLD = "world"
# Arrows point along their pose's +x; these turn +x onto +z, -z and +y (w, x, y, z).
_X_TO_Z = (math.sqrt(0.5), 0.0, -math.sqrt(0.5), 0.0)
_X_TO_MINUS_Z = (math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0)
_X_TO_Y = (math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5))
_TURNS = ((1.0, 0.0, 0.0, 0.0), _X_TO_Y, _X_TO_Z)  # the reference triad's x, y and z arrows
_TURNS_ARRAY = np.array(_TURNS)
_ENTITIES = SceneUpdate.DESCRIPTOR.fields_by_name["entities"].number


def _pose(pos, quat_wxyz) -> Pose:
    w, x, y, z = (float(v) for v in quat_wxyz)
    return Pose(position=Vector3(x=float(pos[0]), y=float(pos[1]), z=float(pos[2])),
                orientation=Quaternion(x=x, y=y, z=z, w=w))  # fmt: skip


def _color(rgba) -> Color:
    return Color(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))


def vehicle_primitives(model: mujoco.MjModel) -> tuple[list, list]:
    """(cubes, cylinders) for the visual geoms of the vehicle body, in body coordinates."""
    body = model.body(_BODY).id
    cubes, cylinders = [], []
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != body or model.geom_group[g] != _VISUAL_GROUP:
            continue
        kind, size = model.geom_type[g], model.geom_size[g]
        pose, color = _pose(model.geom_pos[g], model.geom_quat[g]), _color(model.geom_rgba[g])
        if kind == mujoco.mjtGeom.mjGEOM_BOX:
            s = Vector3(x=2 * size[0], y=2 * size[1], z=2 * size[2])
            cubes.append(CubePrimitive(pose=pose, size=s, color=color))
        elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            d = 2 * size[0]
            s = Vector3(x=d, y=d, z=2 * size[1] + d)
            cylinders.append(CylinderPrimitive(pose=pose, size=s, bottom_scale=1, top_scale=1,
                                               color=color))  # fmt: skip
        elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            s = Vector3(x=2 * size[0], y=2 * size[0], z=2 * size[1])
            cylinders.append(CylinderPrimitive(pose=pose, size=s, bottom_scale=1, top_scale=1,
                                               color=color))  # fmt: skip
    return cubes, cylinders


def scene_ticks(trace: Trace) -> np.ndarray:
    """Row indices of the trace that get a /scene message."""
    step = max(1, trace.control_rate_hz // SCENE_RATE_HZ)
    # Counted from the run's first tick, so blocks of any size give one steady 50 Hz series.
    first = -trace.first_tick % step
    return np.arange(first, len(trace), step)


@dataclass(frozen=True)
class _Parts:
    """What every message of one model shares, made once per model: each entity's layout."""

    form: Form  # the vehicle (no slots), thrust and reference entities
    thrust_slots: int  # per rotor: shaft length, then orientation x, y, z, w
    reference_slots: int  # per axis arrow: position x, y, z, then orientation x, y, z, w


_PARTS: "weakref.WeakKeyDictionary[mujoco.MjModel, _Parts]" = weakref.WeakKeyDictionary()


def _orientation_slots(pose: Pose) -> list:
    q = pose.orientation
    return [(q, "x"), (q, "y"), (q, "z"), (q, "w")]


def _parts(model: mujoco.MjModel) -> _Parts:
    if model in _PARTS:
        return _PARTS[model]
    cubes, cylinders = vehicle_primitives(model)
    # Each entity is serialized once by protobuf, its changing doubles marked (Layout.of_message);
    # a message is then its entities' bytes with the values and timestamps written in.
    vehicle = Layout.of_message(SceneEntity(frame_id=_BODY, id="vehicle", frame_locked=True,
                                            cubes=cubes, cylinders=cylinders), [])  # fmt: skip
    rotors = [model.site(f"rotor{i}").pos.copy() for i in range(1, 5)]
    orange = Color(r=1.0, g=0.55, b=0.0, a=1.0)
    thrust = SceneEntity(frame_id=_BODY, id="thrust", frame_locked=True, arrows=[
        ArrowPrimitive(pose=_pose(pos, _X_TO_Z), shaft_diameter=0.01, head_length=0.03,
                       head_diameter=0.025, color=orange) for pos in rotors
    ])  # fmt: skip
    thrust_slots = []
    for arrow in thrust.arrows:
        thrust_slots += [(arrow, "shaft_length"), *_orientation_slots(arrow.pose)]
    reference = SceneEntity(frame_id=_WORLD, id="reference", arrows=[
        ArrowPrimitive(pose=_pose((0.0, 0.0, 0.0), turn), shaft_length=AXIS_LENGTH_M,
                       shaft_diameter=0.02, head_length=0.05, head_diameter=0.03,
                       color=Color(r=rgb[0], g=rgb[1], b=rgb[2], a=0.5))
        for turn, rgb in zip(_TURNS, ((1, 0, 0), (0, 1, 0), (0, 0, 1)), strict=True)
    ])  # fmt: skip
    reference_slots = []
    for arrow in reference.arrows:
        p = arrow.pose.position
        reference_slots += [(p, "x"), (p, "y"), (p, "z"), *_orientation_slots(arrow.pose)]
    form = Form([(vehicle, _ENTITIES), (Layout.of_message(thrust, thrust_slots), _ENTITIES),
                 (Layout.of_message(reference, reference_slots), _ENTITIES)])  # fmt: skip
    parts = _PARTS[model] = _Parts(form, len(thrust_slots), len(reference_slots))
    return parts


_COLUMNS = np.array([INDEX[c] for c in (
    "rotor_thrust1", "rotor_thrust2", "rotor_thrust3", "rotor_thrust4",
    "roll_ref", "pitch_ref", "yaw_ref", "x_m", "y_m", "z_m",
)])  # fmt: skip


@njit(cache=True, nogil=True)
def _scene_values(picked, turns, values, split):
    """Per row of ``picked`` (rotor thrusts, reference roll, pitch, yaw, position): the thrust
    entity's values (length and orientation per rotor) in ``values[:, :split]`` and the
    reference triad's (position and orientation per arrow) in ``values[:, split:]``;
    quaternions go into the slots as (x, y, z, w)."""
    s = math.sqrt(0.5)
    for k in range(picked.shape[0]):
        thrust, reference = values[k, :split], values[k, split:]
        for i in range(4):
            f = picked[k, i]
            thrust[5 * i] = abs(f) * THRUST_M_PER_N
            # +x onto +z (pointing up the body z axis) or -z for a negative thrust.
            thrust[5 * i + 1] = 0.0
            thrust[5 * i + 2] = -s if f >= 0.0 else s
            thrust[5 * i + 3] = 0.0
            thrust[5 * i + 4] = s
        aw, ax, ay, az = paper_euler_to_mj_quat(picked[k, 4], picked[k, 5], picked[k, 6])
        for a in range(3):
            bw, bx, by, bz = turns[a, 0], turns[a, 1], turns[a, 2], turns[a, 3]
            o = 7 * a
            reference[o] = picked[k, 7]
            reference[o + 1] = picked[k, 8]
            reference[o + 2] = picked[k, 9]
            reference[o + 3] = aw * bx + ax * bw + ay * bz - az * by
            reference[o + 4] = aw * by - ax * bz + ay * bw + az * bx
            reference[o + 5] = aw * bz + ax * by - ay * bx + az * bw
            reference[o + 6] = aw * bw - ax * bx - ay * by - az * bz


_SCENE_VALUES = entry(_scene_values)  # what Python calls: saved machine code when there is some


def scene_messages(
    model: mujoco.MjModel, trace: Trace
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(log times in ns, data, bounds): the serialized SceneUpdate messages of the run, message
    ``k`` in ``data[bounds[k]:bounds[k + 1]]``."""
    parts = _parts(model)
    rows = scene_ticks(trace)
    times = trace.log_time_ns[rows]
    picked = np.ascontiguousarray(trace.data[rows][:, _COLUMNS])
    values = np.empty((rows.size, parts.thrust_slots + parts.reference_slots))
    _SCENE_VALUES(picked, _TURNS_ARRAY, values, parts.thrust_slots)
    data, bounds = parts.form.encode(times, values)
    return times, data, bounds
