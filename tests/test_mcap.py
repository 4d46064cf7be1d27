"""The MCAP log: write-read round trip with CRCs, Foxglove schemas, metadata, determinism."""

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from solo_sim.logging.mcap_log import trace_streams, write_mcap
from solo_sim.logging.schemas import CONTROL_FIELDS, STATE_FIELDS
from solo_sim.scenario import with_overrides
from solo_sim.sim import run


@pytest.fixture(scope="module")
def logged(tmp_path_factory, paper_scenarios):
    res = run(with_overrides(paper_scenarios["disturbance"], duration_s=0.6))
    path = tmp_path_factory.mktemp("log") / "run.mcap"
    write_mcap(path, trace_streams(res.trace), {"scenario_name": "disturbance", "seed": "0"})
    return res.trace, path


def _decoded(path):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        return [
            (ch.topic, sch.name, msg.log_time, pm)
            for sch, ch, msg, pm in reader.iter_decoded_messages()
        ]


def test_every_channel_has_one_message_per_tick_in_time_order(logged):
    trace, path = logged
    msgs = _decoded(path)
    assert len(msgs) == 3 * len(trace)
    schemas = {(t, s) for t, s, _, _ in msgs}
    assert schemas == {
        ("/tf", "foxglove.FrameTransform"),
        ("/solo/state", "solo_sim.AttitudeState"),
        ("/solo/control", "solo_sim.AttitudeControl"),
    }
    times = [lt for _, _, lt, _ in msgs]
    assert times == sorted(times)
    assert sorted({lt for lt in times}) == [k * 1_000_000 for k in range(len(trace))]


def test_values_round_trip_exactly(logged):
    trace, path = logged
    by_topic = {}
    for topic, _, lt, pm in _decoded(path):
        by_topic.setdefault(topic, []).append((lt, pm))
    k = 345
    lt, state = by_topic["/solo/state"][k]
    assert state.timestamp.seconds * 10**9 + state.timestamp.nanos == lt == k * 1_000_000
    for f in STATE_FIELDS:
        assert getattr(state, f) == trace[f][k]
    _, ctl = by_topic["/solo/control"][k]
    for f in CONTROL_FIELDS:
        assert getattr(ctl, f) == trace[f][k]
    assert list(ctl.rotor_thrust) == [trace[f"rotor_thrust{i}"][k] for i in range(1, 5)]
    assert list(ctl.rotor_cmd) == [trace[f"rotor_cmd{i}"][k] for i in range(1, 5)]
    assert ctl.dist_roll == 0.5
    _, tf = by_topic["/tf"][k]
    assert (tf.parent_frame_id, tf.child_frame_id) == ("world", "base_link")
    assert [tf.translation.x, tf.translation.y, tf.translation.z] == [
        trace["x_m"][k],
        trace["y_m"][k],
        trace["z_m"][k],
    ]
    assert [tf.rotation.w, tf.rotation.x, tf.rotation.y, tf.rotation.z] == [
        trace["qw"][k],
        trace["qx"][k],
        trace["qy"][k],
        trace["qz"][k],
    ]


def test_metadata_and_summary(logged):
    _, path = logged
    with open(path, "rb") as f:
        reader = make_reader(f)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        summary = reader.get_summary()
    assert meta["solo_sim"] == {"scenario_name": "disturbance", "seed": "0"}
    assert summary.statistics.message_count > 0
    assert len(summary.chunk_indexes) >= 1


def test_no_temporary_file_is_left(logged):
    _, path = logged
    assert sorted(p.name for p in path.parent.iterdir()) == ["run.mcap"]


def test_same_run_gives_byte_identical_logs(tmp_path, paper_scenarios):
    scn = with_overrides(paper_scenarios["nominal"], duration_s=0.3)
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    write_mcap(a, trace_streams(run(scn).trace), {"x": "1"})
    write_mcap(b, trace_streams(run(scn).trace), {"x": "1"})
    assert a.read_bytes() == b.read_bytes()
    assert np.frombuffer(a.read_bytes()[:8], np.uint8).tolist() == list(b"\x89MCAP0\r\n")


def test_scene_draws_the_vehicle_thrust_and_reference(paper_scenarios):
    import math

    import mujoco
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    from solo_sim.logging.mcap_log import scene_stream
    from solo_sim.logging.scene import THRUST_M_PER_N, scene_ticks

    res = run(with_overrides(paper_scenarios["nominal"], duration_s=0.6))
    scene = scene_stream(res.vehicle.model, res.trace)
    times, payloads = scene.log_time_ns, scene.payloads
    rows = scene_ticks(res.trace)
    assert len(payloads) == 30 and times[1] - times[0] == 20_000_000  # 50 Hz
    update = SceneUpdate.FromString(payloads[-1])
    ents = {e.id: e for e in update.entities}
    assert set(ents) == {"vehicle", "thrust", "reference"}
    m = res.vehicle.model
    visual = [g for g in range(m.ngeom) if m.geom_group[g] == 2]
    assert len(ents["vehicle"].cubes) + len(ents["vehicle"].cylinders) == len(visual)
    k = rows[-1]
    for i, arrow in enumerate(ents["thrust"].arrows):
        f = res.trace[f"rotor_thrust{i + 1}"][k]
        assert arrow.shaft_length == pytest.approx(abs(f) * THRUST_M_PER_N)
    # The reference triad's x arrow is the reference attitude (roll -10 deg at 0.5 s).
    x_axis = ents["reference"].arrows[0].pose.orientation
    q = np.array([x_axis.w, x_axis.x, x_axis.y, x_axis.z])
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, q)
    left_up = mat.reshape(3, 3)[2, 1]
    assert left_up == pytest.approx(-math.sin(math.radians(10.0)), abs=1e-9)
    assert ents["reference"].frame_id == "world" and ents["vehicle"].frame_id == "base_link"


def test_cli_logs_carry_the_scene(tmp_path, monkeypatch):
    from solo_sim.cli import main

    monkeypatch.setenv("MUJOCO_GL", "disable")  # what main() sets; restored after the test
    assert main(["run", "scenarios/nominal.toml", "--duration", "0.2", "--out", str(tmp_path)]) == 0
    msgs = _decoded(next(tmp_path.glob("*.mcap")))
    topics = {t for t, _, _, _ in msgs}
    assert topics == {"/tf", "/solo/state", "/solo/control", "/scene"}


def test_a_block_is_written_on_the_logs_thread_and_on_disk_before_the_next_is_handed_over(
    tmp_path, paper_scenarios
):
    # The promise behind "a kill loses at most 0.5 s": when block k is handed over, every block
    # before it is on disk; and the writer thread ends with the log.
    import threading

    from solo_sim.logging.check import check
    from solo_sim.runner import run_scenario

    scn = with_overrides(paper_scenarios["nominal"], duration_s=1.5)
    tmp = tmp_path / "nominal_atsmc_seed0.mcap.tmp"
    seen = []

    def each(block):  # called once the log has taken the block
        rep = check(tmp)
        on_disk = -1.0 if rep.last_ns is None else rep.last_ns / 1e9
        writers = [t for t in threading.enumerate() if t.name.startswith("solo-sim-log")]
        seen.append((float(block["t_s"][0]), on_disk, len(writers)))

    out = run_scenario(scn, tmp_path, on_block=each)
    assert len(seen) == 6
    for start, on_disk, writers in seen[1:]:
        # the last tick of the block before (1 ms before this one) at least, this block at most
        assert start - 1.001e-3 <= on_disk < start + 0.25
        assert writers == 1
    assert not [t for t in threading.enumerate() if t.name.startswith("solo-sim-log")]
    assert check(out.log_path).ok
