"""logging/encoding.py: fixed layouts written in bulk decode to the messages they stand for."""

import numpy as np
import pytest
from foxglove_schemas_protobuf.ArrowPrimitive_pb2 import ArrowPrimitive
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from solo_sim.logging.encoding import Form, Layout

# Times that take every Timestamp form: zero (no fields), nanoseconds only, seconds only, both,
# and seconds and nanoseconds needing their longest varints.
TIMES_NS = np.array([0, 1, 999_999_999, 1_000_000_000, 5_250_000_000, 2**40 + 123_456_789])


def _arrow_layout() -> tuple[Layout, ArrowPrimitive]:
    entity = SceneEntity(frame_id="base_link", id="a", arrows=[ArrowPrimitive(shaft_diameter=0.5)])
    arrow = entity.arrows[0]
    q = arrow.pose.orientation
    layout = Layout.of_message(entity, [(arrow, "shaft_length"), (q, "x"), (q, "w")])
    return layout, entity


def test_a_form_writes_what_protobuf_parses_back_at_every_timestamp_size():
    layout, _ = _arrow_layout()
    rng = np.random.default_rng(3)
    values = rng.normal(size=(TIMES_NS.size, 3))
    values[1] = 0.0  # an explicit zero is still a double at its offset
    form = Form([(layout, 0)])
    data, bounds = form.encode(TIMES_NS, values)
    assert bounds[0] == 0 and bounds[-1] == data.size
    for k, t in enumerate(TIMES_NS.tolist()):
        msg = SceneEntity.FromString(data[bounds[k] : bounds[k + 1]].tobytes())
        assert msg.timestamp.seconds * 1_000_000_000 + msg.timestamp.nanos == t
        arrow = msg.arrows[0]
        assert (arrow.shaft_length, arrow.pose.orientation.x, arrow.pose.orientation.w) == tuple(
            values[k]
        )
        assert arrow.shaft_diameter == 0.5 and msg.frame_id == "base_link" and msg.id == "a"


def test_wrapped_parts_are_nested_fields_each_with_its_own_timestamp():
    layout, _ = _arrow_layout()
    field = SceneUpdate.DESCRIPTOR.fields_by_name["entities"].number
    form = Form([(layout, field), (layout, field)])
    values = np.arange(TIMES_NS.size * 6, dtype=float).reshape(-1, 6) + 0.5
    data, bounds = form.encode(TIMES_NS, values)
    for k, t in enumerate(TIMES_NS.tolist()):
        update = SceneUpdate.FromString(data[bounds[k] : bounds[k + 1]].tobytes())
        assert len(update.entities) == 2
        for e, entity in enumerate(update.entities):
            assert entity.timestamp.ToNanoseconds() == t
            assert entity.arrows[0].shaft_length == values[k, 3 * e]
            assert entity.arrows[0].pose.orientation.w == values[k, 3 * e + 2]


def test_a_slot_must_be_one_double_of_the_message():
    entity = SceneEntity(id="a", arrows=[ArrowPrimitive()])
    other = ArrowPrimitive()  # not part of the message: its marker never reaches the bytes
    with pytest.raises(ValueError, match=r"slot 1 \(shaft_length\) is not one double"):
        Layout.of_message(entity, [(entity.arrows[0], "shaft_length"), (other, "shaft_length")])


def test_a_wrapping_field_needs_a_one_byte_key():
    layout, _ = _arrow_layout()
    with pytest.raises(ValueError, match="below 16"):
        Form([(layout, 16)])
