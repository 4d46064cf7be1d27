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
from google.protobuf.timestamp_pb2 import Timestamp

from ..frames import paper_euler_to_mj_quat
from ..trace import INDEX, Trace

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


def _quat_mul(a, b) -> tuple[float, float, float, float]:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def _pose(pos, quat_wxyz) -> Pose:
    w, x, y, z = (float(v) for v in quat_wxyz)
    return Pose(position=Vector3(x=float(pos[0]), y=float(pos[1]), z=float(pos[2])),
                orientation=Quaternion(x=x, y=y, z=z, w=w))  # fmt: skip


def _color(rgba) -> Color:
    return Color(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))


def _length_delimited(field: int, payload: bytes) -> bytes:
    """One protobuf field of wire type 2 (a nested message): key, varint length, payload."""
    head = bytearray([field << 3 | 2])
    n = len(payload)
    while n >= 0x80:
        head.append(n & 0x7F | 0x80)
        n >>= 7
    head.append(n)
    return bytes(head) + payload


def _stamp(t_ns: int) -> Timestamp:
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return Timestamp(seconds=sec, nanos=nsec)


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
    """What every message of one model shares, made once per model."""

    vehicle: bytes  # the serialized vehicle entity
    update: SceneUpdate  # thrust and reference entities, changed in place per message
    turns: tuple


_PARTS: "weakref.WeakKeyDictionary[mujoco.MjModel, _Parts]" = weakref.WeakKeyDictionary()


def _parts(model: mujoco.MjModel) -> _Parts:
    if model in _PARTS:
        return _PARTS[model]
    cubes, cylinders = vehicle_primitives(model)
    # The vehicle entity is the same in every message but for its timestamp: serialize it once.
    # Protobuf fields may come in any order, so the timestamp field is prepended per message.
    vehicle = SceneEntity(frame_id=_BODY, id="vehicle", frame_locked=True, cubes=cubes,
                          cylinders=cylinders).SerializeToString()  # fmt: skip
    rotors = [model.site(f"rotor{i}").pos.copy() for i in range(1, 5)]
    # One message is built and then changed in place per row: building the ~20 sub-messages
    # anew cost about 250 µs a message. The bytes are the same either way.
    orange = Color(r=1.0, g=0.55, b=0.0, a=1.0)
    thrust = SceneEntity(frame_id=_BODY, id="thrust", frame_locked=True, arrows=[
        ArrowPrimitive(pose=_pose(pos, _X_TO_Z), shaft_diameter=0.01, head_length=0.03,
                       head_diameter=0.025, color=orange) for pos in rotors
    ])  # fmt: skip
    turns = ((1.0, 0.0, 0.0, 0.0), _X_TO_Y, _X_TO_Z)
    reference = SceneEntity(frame_id=_WORLD, id="reference", arrows=[
        ArrowPrimitive(pose=_pose((0.0, 0.0, 0.0), turn), shaft_length=AXIS_LENGTH_M,
                       shaft_diameter=0.02, head_length=0.05, head_diameter=0.03,
                       color=Color(r=rgb[0], g=rgb[1], b=rgb[2], a=0.5))
        for turn, rgb in zip(turns, ((1, 0, 0), (0, 1, 0), (0, 0, 1)), strict=True)
    ])  # fmt: skip
    parts = _PARTS[model] = _Parts(vehicle, SceneUpdate(entities=[thrust, reference]), turns)
    return parts


def scene_messages(model: mujoco.MjModel, trace: Trace) -> tuple[np.ndarray, list[bytes]]:
    """(log times in ns, serialized SceneUpdate messages) for the run."""
    parts = _parts(model)
    vehicle, update, turns = parts.vehicle, parts.update, parts.turns
    thrust, reference = update.entities
    rows = scene_ticks(trace)
    times = trace.log_time_ns[rows]
    data = trace.data[rows]
    thrusts = data[:, [INDEX[f"rotor_thrust{i}"] for i in range(1, 5)]].tolist()
    refs = data[:, [INDEX["roll_ref"], INDEX["pitch_ref"], INDEX["yaw_ref"]]].tolist()
    centres = data[:, [INDEX["x_m"], INDEX["y_m"], INDEX["z_m"]]].tolist()
    out = []
    for t_ns, forces, ref, centre in zip(times.tolist(), thrusts, refs, centres, strict=True):
        stamp = _stamp(t_ns)
        thrust.timestamp.CopyFrom(stamp)
        reference.timestamp.CopyFrom(stamp)
        for arrow, f in zip(thrust.arrows, forces, strict=True):
            arrow.shaft_length = abs(f) * THRUST_M_PER_N
            _orient(arrow.pose.orientation, _X_TO_Z if f >= 0.0 else _X_TO_MINUS_Z)
        q_ref = paper_euler_to_mj_quat(*ref)
        for arrow, turn in zip(reference.arrows, turns, strict=True):
            p = arrow.pose.position
            p.x, p.y, p.z = centre
            _orient(arrow.pose.orientation, _quat_mul(q_ref, turn))
        stamp_field = _length_delimited(1, stamp.SerializeToString())
        out.append(_length_delimited(2, stamp_field + vehicle) + update.SerializeToString())
    return times, out


def _orient(q: Quaternion, wxyz) -> None:
    q.w, q.x, q.y, q.z = wxyz
