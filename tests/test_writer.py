"""solo-sim's block MCAP writer: standard files that the mcap reader and `check` accept whole."""

import io

import numpy as np
from google.protobuf.timestamp_pb2 import Timestamp
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap_protobuf.schema import build_file_descriptor_set

from solo_sim.logging.check import check
from solo_sim.logging.writer import BlockWriter, merge

SCHEMA = build_file_descriptor_set(Timestamp).SerializeToString()


def _ts(seconds: int) -> bytes:
    return Timestamp(seconds=seconds).SerializeToString()


def _block(w, topics, times, payloads):
    name = Timestamp.DESCRIPTOR.full_name
    ids = np.array([w.channel(t, name, SCHEMA, "protobuf") for t in topics])
    data = np.frombuffer(b"".join(payloads), dtype=np.uint8)
    ends = np.cumsum([len(p) for p in payloads])
    w.write_block(ids, np.array(times), data, ends - [len(p) for p in payloads], ends)


def test_blocks_become_chunks_that_readers_index_and_check_accepts(tmp_path):
    path = tmp_path / "x.mcap"
    with open(path, "wb") as f:
        w = BlockWriter(f, "test")
        w.write_metadata("m", {"k": "v", "a": "b"})
        _block(w, ["/a", "/b", "/a"], [0, 0, 5], [_ts(1), _ts(300), _ts(2)])
        _block(w, ["/b", "/c"], [7, 9], [_ts(4), b""])
        w.close()
    reader = make_reader(io.BytesIO(path.read_bytes()))
    summary = reader.get_summary()
    assert summary.statistics.message_count == 5
    assert summary.statistics.channel_message_counts == {1: 2, 2: 2, 3: 1}
    assert (summary.statistics.message_start_time, summary.statistics.message_end_time) == (0, 9)
    assert len(summary.chunk_indexes) == 2
    assert [c.topic for c in summary.channels.values()] == ["/a", "/b", "/c"]  # first-use order
    got = [(ch.topic, m.log_time, m.sequence, m.data) for _, ch, m in reader.iter_messages()]
    assert got == [("/a", 0, 0, _ts(1)), ("/b", 0, 0, _ts(300)), ("/a", 5, 1, _ts(2)),
                   ("/b", 7, 1, _ts(4)), ("/c", 9, 0, b"")]  # fmt: skip
    assert [dict(md.metadata) for md in reader.iter_metadata()] == [{"k": "v", "a": "b"}]
    assert check(path).ok  # the strict check: CRCs, indexes against the data, nothing after


def test_a_file_cut_between_blocks_holds_every_whole_chunk(tmp_path):
    from solo_sim.logging.recover import recover

    path = tmp_path / "x.mcap.tmp"
    f = open(path, "wb")  # left open: a killed writer never closes it
    w = BlockWriter(f, "test")
    for k in range(3):
        _block(w, ["/a"] * 4, [10 * k + i for i in range(4)], [_ts(k + i) for i in range(4)])
    f.flush()
    assert not check(path).ok  # no summary: a killed run's file
    out, kept = recover(path, tmp_path / "r.mcap")
    assert kept == 12 and check(out).ok
    f.close()


@settings(max_examples=200, deadline=None)
@given(st.lists(st.lists(st.tuples(st.integers(0, 20), st.integers(0, 5)), max_size=30),
                min_size=1, max_size=8))  # fmt: skip
def test_merge_orders_by_time_then_stream_and_points_at_each_payload(streams):
    # Each stream: (log time, payload size) per message, times sorted. The reference is the
    # stable sort by (time, stream) that the merge replaced.
    streams = [sorted(s) for s in streams]
    times = [np.array([t for t, _ in s], np.int64) for s in streams]
    bounds = [np.cumsum([0] + [n for _, n in s]) for s in streams]
    sizes = [int(b[-1]) for b in bounds]
    ids = np.arange(10, 10 + len(streams))
    channel, log_time, starts, ends = merge(ids, times, bounds, sizes)
    base = np.cumsum([0, *sizes])
    ref = sorted((t, s, k) for s, ts in enumerate(times) for k, t in enumerate(ts.tolist()))
    assert log_time.tolist() == [t for t, _, _ in ref]
    assert channel.tolist() == [int(ids[s]) for _, s, _ in ref]
    assert starts.tolist() == [int(base[s] + bounds[s][k]) for _, s, k in ref]
    assert ends.tolist() == [int(base[s] + bounds[s][k + 1]) for _, s, k in ref]
