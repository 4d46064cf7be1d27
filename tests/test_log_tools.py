"""``solo-sim check`` and ``solo-sim recover`` on real logs, really cut, damaged, doubled, big, and
written to a really full or read-only filesystem. Each test backs a row of docs/reliability.md."""

import io
import os
import shlex
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from solo_sim.errors import SoloSimError
from solo_sim.logging.check import check
from solo_sim.logging.reading import MAGIC
from solo_sim.logging.recover import recover

from .conftest import REPO

NOMINAL = REPO / "scenarios" / "nominal.toml"
EXE = os.path.join(os.path.dirname(sys.executable), "solo-sim")
CHUNK, MESSAGE_INDEX, FOOTER = 0x06, 0x07, 0x02


def _run_log(out: Path, duration_s: float) -> Path:
    from solo_sim.runner import run_scenario
    from solo_sim.scenario import load_scenario, with_overrides

    scn = with_overrides(load_scenario(NOMINAL), duration_s=duration_s)
    return run_scenario(scn, out).log_path


@pytest.fixture(scope="module")
def long_log(tmp_path_factory) -> Path:
    """A real run's log: 3 s, 12 chunks of 0.25 s, 9150 messages."""
    return _run_log(tmp_path_factory.mktemp("long"), 3.0)


@pytest.fixture(scope="module")
def short_log(tmp_path_factory) -> Path:
    """A real run's log of 0.5 s: two chunks, cheap to recover a few hundred times."""
    return _run_log(tmp_path_factory.mktemp("short"), 0.5)


def records(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, body length) of each record of a whole log, the footer last."""
    out, pos = [], len(MAGIC)
    while True:
        opcode, length = struct.unpack_from("<BQ", data, pos)
        out.append((pos, opcode, length))
        pos += 9 + length
        if opcode == FOOTER:
            return out


def chunk_messages(data: bytes) -> list[tuple[int, int, int, int]]:
    """(offset, record length, message count, start time) of each chunk, from the summary."""
    reader = make_reader(io.BytesIO(data))
    summary = reader.get_summary()
    times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=False)]
    return [(ci.chunk_start_offset, ci.chunk_length,
             sum(ci.message_start_time <= t <= ci.message_end_time for t in times),
             ci.message_start_time) for ci in summary.chunk_indexes]  # fmt: skip


def solo(*args, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([EXE, *map(str, args)], capture_output=True, text=True, timeout=120,
                          **kwargs)  # fmt: skip


def one_line_error(r: subprocess.CompletedProcess, code: int, text: str) -> None:
    assert r.returncode == code, r.stderr
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("solo-sim: error: ") and text in lines[0], lines


# Fault 1: both held the whole file in memory (1.19 GB of RSS for a 129 MB log).

BIG_SCRIPT = """
import resource, sys
from solo_sim.logging.check import check
from solo_sim.logging.recover import recover
import google.protobuf, mcap.writer, mcap_protobuf.decoder, zstandard  # in the baseline
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
rep = check(sys.argv[1])
rec = recover(sys.argv[1], sys.argv[2])
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(rep.ok, sum(rep.messages.values()), rec.kept, base * 1024, peak * 1024)
"""


def test_check_and_recover_stream_a_big_log_in_bounded_memory(tmp_path):
    from foxglove_schemas_protobuf.CompressedVideo_pb2 import CompressedVideo
    from mcap_protobuf.schema import build_file_descriptor_set

    big = tmp_path / "big.mcap"
    n = 1300  # 100 kB of random bytes each: 130 MB that zstd cannot shrink
    with open(big, "wb") as f:
        w = Writer(f)
        w.start()
        schema = build_file_descriptor_set(CompressedVideo).SerializeToString()
        sid = w.register_schema(CompressedVideo.DESCRIPTOR.full_name, "protobuf", schema)
        cid = w.register_channel("/camera/follow", "protobuf", sid)
        for i in range(n):
            msg = CompressedVideo(frame_id="camera_follow", format="h264", data=os.urandom(100_000))
            w.add_message(cid, i * 33_000_000, msg.SerializeToString(), i * 33_000_000)
        w.finish()
    size = big.stat().st_size
    assert size > 120 * 2**20
    r = subprocess.run([sys.executable, "-c", BIG_SCRIPT, str(big), str(tmp_path / "out.mcap")],
                       capture_output=True, text=True, timeout=120)  # fmt: skip
    assert r.returncode == 0, r.stderr
    ok, counted, kept, base, peak = r.stdout.split()
    assert ok == "True" and int(counted) == int(kept) == n
    # At most a few 1 MiB chunks are alive at once (the record read, its decompressed copy, its
    # messages, the writer's chunk and its compressed copy): about 10 MiB over what the imports
    # take. 48 MiB leaves room for the allocator and is still under half of the file; holding
    # the file took twice its size (and measured +4 MiB for check, +8 MiB for recover).
    assert int(peak) - int(base) < 48 * 2**20 < size / 2, (peak, base, size)
    assert check(tmp_path / "out.mcap").ok


# Fault 2: two runs writing one file left two whole MCAPs end to end, which check called valid.


def test_check_calls_foreign_bytes_after_the_end_invalid(long_log, tmp_path):
    data = long_log.read_bytes()
    doubled = tmp_path / "doubled.mcap"
    doubled.write_bytes(data + data)
    rep = check(doubled)
    assert rep.problems == [f"{len(data)} bytes of foreign data after the end magic at byte "
                            f"{len(data) - 8} (two runs writing one file?)"]  # fmt: skip
    assert sum(rep.messages.values()) == 9150  # the first log's, each read and decoded
    r = solo("check", doubled)
    assert r.returncode == 1 and r.stdout.startswith(f"{doubled}: INVALID (/scene 150, ")
    r = solo("recover", doubled)
    out = tmp_path / "doubled.recovered.mcap"
    assert r.returncode == 0, r.stderr
    assert r.stdout == (f"recovered 9150 messages into {out} (valid); ignored {len(data)} bytes "
                        "after the log's end magic\n")  # fmt: skip
    trailing = tmp_path / "trailing.mcap"
    trailing.write_bytes(data + b"\0")
    assert check(trailing).problems[0].startswith("1 byte of foreign data after the end magic")


def _patched(data: bytes, offset: int, fmt: str, *values) -> bytes:
    out = bytearray(data)
    struct.pack_into(fmt, out, offset, *values)
    return bytes(out)


def test_check_cross_checks_the_summary_against_the_data(long_log, tmp_path):
    data = long_log.read_bytes()
    recs = records(data)
    footer = recs[-1][0]
    no_crc = _patched(data, footer + 9 + 16, "<I", 0)  # so that each change below is found by
    assert check(_write(tmp_path / "a.mcap", no_crc)).ok  # its own check, not the summary CRC
    stats = next(o for o, op, _ in recs if op == 0x0B)
    f = _write(tmp_path / "stats.mcap", _patched(no_crc, stats + 9, "<Q", 9149))
    assert "9150 messages read, statistics say 9149" in check(f).problems
    index = next(o for o, op, _ in recs if op == 0x08)  # chunk_start_offset after two times
    f = _write(tmp_path / "index.mcap", _patched(no_crc, index + 9 + 16, "<Q", 12345))
    assert "a chunk index points at byte 12345, where no chunk is" in check(f).problems
    data_end = next(o for o, op, _ in recs if op == 0x0F)
    f = _write(tmp_path / "data_end.mcap", _patched(data, data_end + 9, "<I", 1))
    assert check(f).problems[0].startswith("data section CRC mismatch: ")
    f = _write(tmp_path / "summary.mcap", _patched(data, stats + 9, "<Q", 9149))
    assert check(f).problems[0] == "summary CRC mismatch"
    index_entry = next(o for o, op, _ in recs if op == MESSAGE_INDEX) + 9 + 6
    f = _write(tmp_path / "mi.mcap", _patched(data, index_entry, "<Q", 7))
    assert "the message index of /tf disagrees with its chunk" in check(f).problems[0]


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def test_check_finds_messages_out_of_order_or_undecodable(tmp_path):
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
    from mcap_protobuf.schema import build_file_descriptor_set

    f = tmp_path / "bad.mcap"
    with open(f, "wb") as out:
        w = Writer(out)
        w.start()
        schema = build_file_descriptor_set(FrameTransform).SerializeToString()
        sid = w.register_schema(FrameTransform.DESCRIPTOR.full_name, "protobuf", schema)
        cid = w.register_channel("/tf", "protobuf", sid)
        ok = FrameTransform(parent_frame_id="world").SerializeToString()
        for t in (0, 2, 1, 3, 0):
            w.add_message(cid, t, ok, t)
        w.add_message(cid, 4, b"\xff\xff\xff", 4)
        w.finish()
    order, decode = check(f).problems
    assert order == "/tf: log time goes back at 1 ns (and 1 more time)"
    assert decode.startswith("/tf: cannot decode the message at 4 ns: DecodeError: ")


# Fault 3: a killed run's .mcap.tmp was "INVALID (no messages)" though it held 1.76 M messages.


def test_check_counts_every_message_before_the_cut_of_a_killed_run(long_log, tmp_path):
    data = long_log.read_bytes()
    chunks = chunk_messages(data)
    offset, length, _, _ = chunks[8]
    tmp = _write(tmp_path / "nominal_atsmc_seed0.mcap.tmp", data[: offset + length // 2])
    kept = sum(n for *_, n, _ in chunks[:8])
    rep = check(tmp)
    assert sum(rep.messages.values()) == kept and rep.first_ns == 0
    assert rep.last_ns == chunks[8][3] - 1_000_000  # the last tick of the chunk before the cut
    assert rep.problems == [f"truncated at byte {offset}: a Chunk record of {length - 9} bytes, "
                            f"{length // 2 - 9} left in the file (a killed run? try solo-sim "
                            "recover)"]  # fmt: skip
    r = solo("check", tmp)
    assert r.returncode == 1
    counts = "/scene 100, /solo/control 2000, /solo/state 2000, /tf 2000"
    assert r.stdout.splitlines()[0] == f"{tmp}: INVALID ({counts}, 0.000 to 1.999 s)"
    assert r.stdout.splitlines()[1].startswith("  truncated at byte ")


# Fault 4: recover crashed (struct.error, OverflowError) on logs cut inside a MessageIndex or a
# chunk header, and on a chunk whose header its writer had not patched yet.


def _cut_offsets(data: bytes) -> list[int]:
    """Offsets inside every record of the log: its header, its first fields (each of a chunk's
    times, sizes, CRC and lengths; an index's channel and length), its middle and its last byte;
    and inside the end magic."""
    out = set()
    for offset, opcode, length in records(data):
        firsts = (1, 5, 9, 17, 25, 29, 33, 37, 41, 49) if opcode == CHUNK else (1, 5, 9, 11, 15)
        for k in (*firsts, 9 + length // 2, 9 + length - 1):
            if k < 9 + length:
                out.add(offset + k)
    out.update(range(len(data) - 8, len(data)))
    return sorted(out)


def test_recover_and_check_survive_cuts_at_every_kind_of_offset(short_log, tmp_path):
    data = short_log.read_bytes()
    chunks = chunk_messages(data)
    cuts = _cut_offsets(data)
    assert len(cuts) >= 200
    kinds = {op for o, op, n in records(data) for c in cuts if o < c < o + 9 + n}
    assert {CHUNK, MESSAGE_INDEX, 0x08, 0x0B, 0x0E, FOOTER} <= kinds  # and the summary's
    tmp, out = tmp_path / "cut.mcap.tmp", tmp_path / "out.mcap"
    for cut in cuts:
        tmp.write_bytes(data[:cut])
        problems = check(tmp).problems
        assert problems and problems[0].startswith("truncated"), (cut, problems)
        rec = recover(tmp, out, force=True)
        assert rec.kept == sum(n for o, length, n, _ in chunks if o + length <= cut), cut
        assert check(out).ok, cut
    r = solo("recover", tmp, "--out", out, "--force")  # the last cut: inside the end magic
    assert r.returncode == 0 and r.stderr == "" and r.stdout.count("\n") == 1


def test_recover_finishes_a_log_whose_last_chunk_header_was_never_patched(long_log, tmp_path):
    data = long_log.read_bytes()
    chunks = chunk_messages(data)
    offset, length, _, _ = chunks[-1]
    snapshot = bytearray(data[: offset + length])  # the writer between its two writes
    name_len = struct.unpack_from("<I", snapshot, offset + 9 + 28)[0]
    # The record length, the uncompressed size and CRC, the records' length: (offset, bytes).
    fields = ((1, 8), (9 + 16, 8), (9 + 24, 4), (9 + 32 + name_len, 8))
    kept = sum(n for *_, n, _ in chunks[:-1])
    unfinished = (f"truncated at byte {offset}: a Chunk record its writer never finished "
                  "(a killed run? try solo-sim recover)")  # fmt: skip
    for fill in (b"\xff", b"\0"):  # as the Rust writer leaves them (all ones), and zeroed
        for at, size in fields:
            snapshot[offset + at : offset + at + size] = fill * size
        tmp = _write(tmp_path / "run.mcap.tmp", bytes(snapshot))
        assert check(tmp).problems == [unfinished]
        r = solo("recover", tmp, "--force")
        out = tmp_path / "run.recovered.mcap"
        assert r.returncode == 0, r.stderr
        assert r.stdout == (f"recovered {kept} messages into {out} (valid); dropped the "
                            f"unfinished end ({length} bytes from byte {offset})\n")  # fmt: skip
    # Lengths patched, CRC and size not yet: a whole record whose chunk does not decode.
    struct.pack_into("<Q", snapshot, offset + 1, length - 9)
    struct.pack_into("<Q", snapshot, offset + 9 + 32 + name_len, length - 9 - 40 - name_len)
    tmp = _write(tmp_path / "run.mcap.tmp", bytes(snapshot))
    rec = recover(tmp, tmp_path / "half.mcap")
    assert rec.kept == kept and rec.cut == (offset, length) and check(rec.path).ok


# Fault 5: one flipped byte in a chunk: recover stopped there, kept a quarter, said "valid".


def test_recover_skips_a_damaged_chunk_and_says_what_it_lost(long_log, tmp_path):
    data = long_log.read_bytes()
    chunks = chunk_messages(data)
    offset, length, lost, start = chunks[6]
    total = sum(c[2] for c in chunks)
    flipped = bytearray(data)
    flipped[offset + length // 2] ^= 0x01  # inside its compressed records
    f = _write(tmp_path / "flipped.mcap", bytes(flipped))
    r = solo("recover", f)
    assert r.returncode == 0, r.stderr
    span = f"t = {start / 1e9:.2f} to {(start + 249_000_000) / 1e9:.2f} s"
    assert r.stdout == (f"recovered {total - lost} of {total} messages into "
                        f"{tmp_path / 'flipped.recovered.mcap'} (valid); skipped 1 damaged chunk "
                        f"({span}, {lost} messages)\n")  # fmt: skip
    assert span == "t = 1.50 to 1.75 s"
    # A damaged length: the record stream is lost at that chunk, and found again at the next.
    for byte in (3, 5):
        bad = bytearray(data)
        bad[offset + byte] ^= 0x10
        rec = recover(_write(tmp_path / "length.mcap", bytes(bad)), tmp_path / "l.mcap", force=True)
        assert rec.kept == total - lost and check(rec.path).ok
        assert rec.notes() == [f"skipped 1 unreadable stretch ({chunks[7][0] - offset} bytes from "
                               f"byte {offset}, {span})"]  # fmt: skip
    # The first chunk holds every schema and channel: the summary's copies stand in for them.
    first = bytearray(data)
    first[chunks[0][0] + chunks[0][1] // 2] ^= 0x01
    rec = recover(_write(tmp_path / "first.mcap", bytes(first)), tmp_path / "f.mcap")
    assert rec.kept == total - chunks[0][2] and check(rec.path).ok


# Fault 6: recover --out to a missing folder, a folder or a read-only filesystem gave a
# traceback; it overwrote any file without asking, its own input included.


def test_recover_out_is_checked_before_anything_is_written(short_log, tmp_path):
    log = tmp_path / "in" / "x.mcap"
    log.parent.mkdir()
    log.write_bytes(short_log.read_bytes())
    one_line_error(solo("recover", log, "--out", tmp_path / "no" / "y.mcap"), 2,
                   f"{tmp_path / 'no' / 'y.mcap'}: cannot write there: no such folder "
                   f"{tmp_path / 'no'}")  # fmt: skip
    folder = tmp_path / "folder"
    folder.mkdir()
    assert solo("recover", log, "--out", folder).returncode == 0
    assert check(folder / "x.recovered.mcap").ok
    exists = f"{folder / 'x.recovered.mcap'}: already exists (--force to overwrite it)"
    one_line_error(solo("recover", log, "--out", folder), 2, exists)
    before = (folder / "x.recovered.mcap").stat().st_mtime_ns
    assert solo("recover", log, "--out", folder, "--force").returncode == 0
    assert (folder / "x.recovered.mcap").stat().st_mtime_ns != before
    os.link(log, tmp_path / "same.mcap")
    for other in (log, tmp_path / "in" / "." / "x.mcap", tmp_path / "same.mcap"):
        r = solo("recover", log, "--out", other, "--force")
        one_line_error(r, 2, "is the log being recovered; give another --out")
    assert check(log).ok and sorted(os.listdir(log.parent)) == ["x.mcap"]
    assert sorted(os.listdir(folder)) == ["x.recovered.mcap"]  # no temporary file left


def _in_tmpfs(options: str, mount: Path, command: str) -> subprocess.CompletedProcess:
    if subprocess.run(["unshare", "-r", "-m", "true"], capture_output=True).returncode != 0:
        pytest.skip("unshare -r -m (a user and mount namespace) is not allowed here")
    mount.mkdir()
    script = f"mount -t tmpfs -o {options} tmpfs {shlex.quote(str(mount))} && {command}"
    return subprocess.run(["unshare", "-r", "-m", "sh", "-c", script], capture_output=True,
                          text=True, timeout=120)  # fmt: skip


def _recover_into(mount: Path, options: str, log: Path) -> subprocess.CompletedProcess:
    """``solo-sim recover LOG --out MOUNT/x.mcap`` onto a tmpfs of its own, then ``ls -A MOUNT``
    (on stdout, where recover prints nothing when it fails)."""
    q = shlex.quote
    command = (f"{q(EXE)} recover {q(str(log))} --out {q(str(mount / 'x.mcap'))}; rc=$?; "
               f"ls -A {q(str(mount))}; exit $rc")  # fmt: skip
    return _in_tmpfs(options, mount, command)


def test_recover_onto_a_read_only_filesystem_is_one_line(short_log, tmp_path):
    mount = tmp_path / "ro"
    r = _recover_into(mount, "ro,size=200k", short_log)
    one_line_error(r, 1, f"{mount / 'x.mcap'}: cannot write the recovered log: Read-only file "
                   "system")  # fmt: skip
    assert r.stdout == ""


def test_unreadable_logs_are_one_line(tmp_path):
    one_line_error(solo("check", tmp_path), 2, f"{tmp_path}: is a folder, not a log file")
    one_line_error(solo("recover", tmp_path / "no.mcap"), 2, f"{tmp_path / 'no.mcap'}: no such "
                   "log file")  # fmt: skip
    # A read that fails (EIO) once the file is open: the disk, not the user, so exit 1.
    for args in (("check",), ("recover", "--out", tmp_path / "x.mcap")):
        r = solo(*args, "/proc/self/mem")
        one_line_error(r, 1, "/proc/self/mem: cannot read the log: Input/output error")
    assert list(tmp_path.iterdir()) == []


# Fault 7: on a full disk, 199,000 lines of McapError(AttemptedWriteAfterFailure), a traceback,
# a pyo3 panic at exit and a partial file.


def test_recover_onto_a_full_disk_is_one_line_and_leaves_nothing(long_log, tmp_path):
    mount = tmp_path / "full"
    before = long_log.read_bytes()
    r = _recover_into(mount, "size=200k", long_log)  # a few chunks fit; the 780 kB log does not
    one_line_error(r, 1, f"{mount / 'x.mcap'}: cannot write the recovered log: No space left on "
                   "device")  # fmt: skip
    assert r.stdout == ""  # nothing left in the full filesystem
    assert long_log.read_bytes() == before


# The branches our own logs never take: lz4 and uncompressed chunks, attachments, metadata.


@pytest.mark.parametrize("compression", [CompressionType.LZ4, CompressionType.NONE])
def test_check_and_recover_read_any_writers_chunks(tmp_path, compression):
    f = tmp_path / "any.mcap"
    with open(f, "wb") as out:
        w = Writer(out, compression=compression, chunk_size=200)
        w.start()
        cid = w.register_channel("/raw", "", 0)
        for t in range(50):
            w.add_message(cid, t, bytes(40), t)
        w.add_attachment(1, 2, "notes.txt", "text/plain", b"hello")
        w.add_metadata("solo_sim", {"seed": "0"})
        w.finish()
    rep = check(f)
    assert rep.problems == ["/raw: no decoder for '' messages with schema None"]
    assert rep.messages == {"/raw": 50}
    rec = recover(f)
    assert rec.kept == 50 and rec.notes() == []
    with open(rec.path, "rb") as copy:
        reader = make_reader(copy)
        assert [a.name for a in reader.iter_attachments()] == ["notes.txt"]
        assert [m.name for m in reader.iter_metadata()] == ["solo_sim", "solo_sim_recovered"]
    with pytest.raises(SoloSimError, match="not an MCAP file"):
        recover(_write(tmp_path / "text.mcap", b"hello"))
