"""Protobuf schemas of solo-sim's own channels, built at run time (no generated code).

``solo_sim.AttitudeState`` (``/solo/state``) and ``solo_sim.AttitudeControl`` (``/solo/control``)
and, on plants other than the paper's, ``solo_sim.ImuSample`` (``/solo/imu``),
``solo_sim.AttitudeEstimate`` (``/solo/estimate``) and ``solo_sim.Wind`` (``/solo/wind``)
carry a ``google.protobuf.Timestamp`` (simulation time) and plain doubles, so Foxglove plots them
with no set-up and ``mcap_protobuf``'s decoder reads them from the schema stored in the file.
Field numbers are part of the log contract: append, never renumber.
"""

from functools import cache

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory, timestamp_pb2

PACKAGE = "solo_sim"

STATE_FIELDS = (
    "roll", "pitch", "yaw", "roll_ref", "pitch_ref", "yaw_ref", "p", "q", "r",
    "roll_rate", "pitch_rate", "yaw_rate",
)  # fmt: skip
CONTROL_FIELDS = (
    "tau_roll", "tau_pitch", "tau_yaw", "thrust",
    "sigma_roll", "sigma_pitch", "sigma_yaw", "alpha_roll", "alpha_pitch", "alpha_yaw",
    "dist_roll", "dist_pitch", "dist_yaw", "saturated",
)  # fmt: skip
# Repeated (packed) fields after the scalars: 4 rotor values each. rotor_pwm_us is written by
# plants with a firmware mixer only (absent, i.e. empty, on the paper plant).
CONTROL_REPEATED = ("rotor_thrust", "rotor_cmd", "rotor_pwm_us")
# The plant's channels (solo plant): field -> Trace column.
IMU_FIELDS = {f"{k}_{a}": f"{k}_{a}" for k in ("gyro", "accel") for a in "xyz"}
ESTIMATE_FIELDS = {"roll": "est_roll", "pitch": "est_pitch", "yaw": "est_yaw"}
WIND_FIELDS = {"wind_n": "wind_n", "wind_e": "wind_e", "wind_d": "wind_d"}
# /sitl/pwm (solo-sim sitl): each servo packet ArduPilot sent, as it came.
SITL_FIELDS = ("frame_count", "frame_rate_hz")
SITL_REPEATED = ("pwm_us",)


def field_numbers(scalars: tuple[str, ...], repeated: tuple[str, ...] = ()) -> dict[str, int]:
    """Field 1 is the timestamp; then the scalars, then the repeated fields, in order."""
    return {name: i + 2 for i, name in enumerate(scalars + repeated)}


@cache
def _pool() -> descriptor_pool.DescriptorPool:
    pool = descriptor_pool.DescriptorPool()
    ts = descriptor_pb2.FileDescriptorProto()
    timestamp_pb2.Timestamp.DESCRIPTOR.file.CopyToProto(ts)
    pool.Add(ts)
    fdp = descriptor_pb2.FileDescriptorProto(
        name="solo_sim/attitude.proto", package=PACKAGE, syntax="proto3",
        dependency=["google/protobuf/timestamp.proto"],
    )  # fmt: skip
    for msg_name, scalars, repeated in (
        ("AttitudeState", STATE_FIELDS, ()),
        ("AttitudeControl", CONTROL_FIELDS, CONTROL_REPEATED),
        ("ImuSample", tuple(IMU_FIELDS), ()),
        ("AttitudeEstimate", tuple(ESTIMATE_FIELDS), ()),
        ("Wind", tuple(WIND_FIELDS), ()),
        ("SitlServos", SITL_FIELDS, SITL_REPEATED),
    ):
        msg = fdp.message_type.add(name=msg_name)
        f = msg.field.add(
            name="timestamp", number=1, type=descriptor_pb2.FieldDescriptorProto.TYPE_MESSAGE
        )
        f.type_name = ".google.protobuf.Timestamp"
        numbers = field_numbers(scalars, repeated)
        for name in scalars:
            msg.field.add(
                name=name,
                number=numbers[name],
                type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
            )
        for name in repeated:
            msg.field.add(
                name=name,
                number=numbers[name],
                type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
                label=descriptor_pb2.FieldDescriptorProto.LABEL_REPEATED,
            )
    pool.Add(fdp)
    return pool


def message_class(name: str):
    """The protobuf class of ``solo_sim.<name>`` (``AttitudeState``, ``AttitudeControl``,
    ``ImuSample``, ``AttitudeEstimate``, ``Wind`` or ``SitlServos``)."""
    return message_factory.GetMessageClass(_pool().FindMessageTypeByName(f"{PACKAGE}.{name}"))
