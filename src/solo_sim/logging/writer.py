"""An MCAP writer that takes a block of messages as arrays and writes it as one chunk.

A logged run's messages are fixed layouts filled from the Trace in bulk (mcap_log.py); handing
them one at a time to a general-purpose writer cost more than the physics (about 3 µs a message
in foxglove-sdk's Rust writer, plus the Python call). Here a block's message records are packed
by one compiled function into one buffer, compressed once (zstd) and written as one chunk with
its message indexes, so the cost per message is a few copies. The file is a standard MCAP
(spec: https://mcap.dev/spec): magic, header, schemas and channels, chunks with their message
indexes, metadata, data end (with the data section's CRC), then the summary (schemas, channels,
statistics, chunk and metadata indexes, summary offsets) and the footer with the summary's CRC.

Between blocks the file is complete records, so a run killed at any moment leaves whole chunks
and at most one cut-off record for ``solo-sim recover`` to drop. Same input, same bytes.
"""

import struct
from dataclasses import dataclass
from itertools import accumulate
from typing import BinaryIO

import numpy as np
import zstandard
from zlib_ng.zlib_ng import crc32  # zlib.crc32 at six times the speed

from ..jit import entry, njit

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS, OP_METADATA = 7, 8, 11, 12
OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 13, 14, 15
_MESSAGE_HEAD = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel, sequence, log and publish time
# Measured on the 5 s nominal run's blocks (benchmarks/results_speed.md): zstd level 1 took
# 14.8 ms for 3.0 MB (ratio 2.76), level -1 11.8 ms (2.74), level -3 8.6 ms (2.61), level -5
# 7.3 ms (2.50), lz4 10.1 ms (2.29). Compression was the largest part of a logged tick; -3 keeps
# the log within 6 % of level 1's size at 0.58 of its time.
ZSTD_LEVEL = -3


def _str(s: str) -> bytes:
    b = s.encode()
    return struct.pack("<I", len(b)) + b


def _map(pairs: dict[str, str]) -> bytes:
    body = b"".join(_str(k) + _str(v) for k, v in sorted(pairs.items()))
    return struct.pack("<I", len(body)) + body


def _record(opcode: int, body: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(body)) + body


@njit(cache=True, nogil=True)
def pack_messages(channel, count, log_time, data, starts, ends, out, index, fill):
    """Message records for messages ``k`` (channel id, log time and payload
    ``data[starts[k]:ends[k]]`` each), in order, into ``out``; returns the bytes written.

    ``count[c]`` is channel ``c``'s messages so far: each message's sequence number, counted
    on. ``index`` gets the chunk's message indexes: rows of (log time, record offset), grouped
    by channel in id order, each group in message order. Publish time is the log time.
    ``fill`` (int64, one more than ``count``) is scratch: nothing is allocated here, so the
    function runs from saved machine code. Bytes are copied through views of exactly the bytes
    concerned, which LLVM vectorises."""
    for c in range(fill.size):
        fill[c] = 0
    for k in range(channel.size):  # fill[c]: channel c's first row of ``index``, then its next
        fill[channel[k] + 1] += 1
    for c in range(count.size):
        fill[c + 1] += fill[c]
    pos = 0
    for k in range(channel.size):
        c, n, t = channel[k], ends[k] - starts[k], log_time[k]
        record = out[pos : pos + _MESSAGE_HEAD + n]
        record[0] = OP_MESSAGE
        length = _MESSAGE_HEAD - 9 + n
        s = count[c]
        count[c] = s + 1
        for b in range(8):
            record[1 + b] = (length >> (8 * b)) & 0xFF
            record[15 + b] = (t >> (8 * b)) & 0xFF
            record[23 + b] = (t >> (8 * b)) & 0xFF
        record[9] = c & 0xFF
        record[10] = (c >> 8) & 0xFF
        for b in range(4):
            record[11 + b] = (s >> (8 * b)) & 0xFF
        payload, src = record[_MESSAGE_HEAD:], data[starts[k] : ends[k]]
        for b in range(n):
            payload[b] = src[b]
        index[fill[c], 0] = t
        index[fill[c], 1] = pos
        fill[c] += 1
        pos += _MESSAGE_HEAD + n
    return pos


_PACK_MESSAGES = entry(pack_messages)  # what Python calls: saved machine code when there is some


@njit(cache=True, nogil=True)
def merge_streams(times, firsts, bounds, bases, ids, channel, log_time, starts, ends, cursor):
    """Several streams' messages merged by log time, ties in stream order, into ``channel``,
    ``log_time``, ``starts`` and ``ends`` (``write_block``'s arguments).

    Stream ``s`` is messages ``firsts[s] .. firsts[s + 1] - 1`` of ``times`` (each stream in
    time order), of channel ``ids[s]``; its bounds (``n + 1`` each) are concatenated in
    ``bounds``, and its data starts at ``bases[s]`` of the concatenated data. ``cursor`` (one
    per stream) is scratch, so that the function allocates nothing (saved machine code)."""
    k = ids.size
    for s in range(k):
        cursor[s] = firsts[s]
    for m in range(times.size):
        best = -1
        for s in range(k):
            r = cursor[s]
            if r < firsts[s + 1] and (best < 0 or times[r] < times[cursor[best]]):
                best = s
        r = cursor[best]
        cursor[best] = r + 1
        channel[m] = ids[best]
        log_time[m] = times[r]
        starts[m] = bases[best] + bounds[r + best]
        ends[m] = bases[best] + bounds[r + best + 1]


_MERGE_STREAMS = entry(merge_streams)


def merge(
    ids: np.ndarray, log_times: list[np.ndarray], bounds: list[np.ndarray], sizes: list[int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(channel, log_time, starts, ends) for ``write_block`` of streams merged by log time, ties
    in stream order: stream ``s`` is channel ``ids[s]``, its messages' log times (in order)
    ``log_times[s]``, payload ``k`` in ``[bounds[s][k], bounds[s][k + 1])`` of its ``sizes[s]``
    bytes of data, the streams' data concatenated in order."""
    times = np.concatenate(log_times).astype(np.int64, copy=False)
    n = times.size
    channel, log_time = np.empty(n, np.int64), np.empty(n, np.int64)
    starts, ends = np.empty(n, np.int64), np.empty(n, np.int64)
    _MERGE_STREAMS(
        times,
        np.array([0, *accumulate(b.size - 1 for b in bounds)], np.int64),
        np.concatenate(bounds).astype(np.int64, copy=False),
        np.array([0, *accumulate(sizes)][:-1], np.int64),
        np.ascontiguousarray(ids, np.int64), channel, log_time, starts, ends,
        np.empty(len(bounds), np.int64),
    )  # fmt: skip
    return channel, log_time, starts, ends


@dataclass
class _Channel:
    id: int
    schema_id: int
    count: int = 0


class BlockWriter:
    """Writes an MCAP file to ``f`` (binary, positioned at 0) one chunk per ``write_block``.

    Raises whatever ``f.write`` raises (``OSError`` on a full disk), at once.
    """

    def __init__(self, f: BinaryIO, library: str) -> None:
        self._f = f
        self._pos = 0
        self._crc = 0  # of the data section so far
        self._schemas: dict[tuple[str, str, bytes], int] = {}
        self._schema_records: list[bytes] = []
        self._channels: dict[str, _Channel] = {}
        self._by_id: dict[int, _Channel] = {}
        self._channel_records: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._start_ns: int | None = None
        self._end_ns = 0
        self._zstd = zstandard.ZstdCompressor(level=ZSTD_LEVEL)
        self._out = np.empty(0, dtype=np.uint8)
        self._write(MAGIC + _record(OP_HEADER, _str("") + _str(library)))

    def _write(self, data: bytes) -> None:
        self._f.write(data)
        self._crc = crc32(data, self._crc)
        self._pos += len(data)

    def channel(self, topic: str, schema_name: str, schema: bytes, encoding: str) -> int:
        """The id of ``topic``'s channel, written (with its schema) on first use; ids count from
        1 in the order topics are first used, schemas likewise."""
        ch = self._channels.get(topic)
        if ch is not None:
            return ch.id
        key = (schema_name, "protobuf", schema)
        sid = self._schemas.get(key)
        out = b""
        if sid is None:
            sid = self._schemas[key] = len(self._schemas) + 1
            body = struct.pack("<H", sid) + _str(schema_name) + _str("protobuf")
            rec = _record(OP_SCHEMA, body + struct.pack("<I", len(schema)) + schema)
            self._schema_records.append(rec)
            out += rec
        ch = _Channel(len(self._channels) + 1, sid)
        self._channels[topic] = self._by_id[ch.id] = ch
        body = struct.pack("<HH", ch.id, sid) + _str(topic) + _str(encoding) + _map({})
        rec = _record(OP_CHANNEL, body)
        self._channel_records.append(rec)
        self._write(out + rec)
        return ch.id

    def write_block(
        self,
        channel: np.ndarray,
        log_time: np.ndarray,
        data: np.ndarray,
        starts: np.ndarray,
        ends: np.ndarray,
    ) -> None:
        """One chunk of messages in the order given: ``channel`` (ids from ``channel()``) and
        ``log_time`` (ns) per message, payload ``k`` in ``data[starts[k]:ends[k]]``."""
        n = channel.size
        if n == 0:
            return
        size = n * _MESSAGE_HEAD + int((ends - starts).sum())
        if self._out.size < size:  # kept between blocks: a fresh buffer faults in every page
            self._out = np.empty(size, dtype=np.uint8)
        counts = np.array([0] + [c.count for c in self._by_id.values()], dtype=np.int64)
        before = counts.copy()
        index = np.empty((n, 2), dtype="<u8")
        _PACK_MESSAGES(channel, counts, log_time, data, starts, ends, self._out, index,
                       np.empty(counts.size + 1, dtype=np.int64))  # fmt: skip
        raw = self._out[:size]
        compressed = self._zstd.compress(raw)
        t0, t1 = int(log_time.min()), int(log_time.max())
        body = (struct.pack("<QQQI", t0, t1, size, crc32(raw)) + _str("zstd")
                + struct.pack("<Q", len(compressed)))  # fmt: skip
        chunk_start = self._pos
        chunk = struct.pack("<BQ", OP_CHUNK, len(body) + len(compressed)) + body
        self._write(chunk)
        self._write(compressed)
        chunk_length = self._pos - chunk_start
        indexes, entries = [], []
        pos, row = self._pos, 0
        for cid, ch in self._by_id.items():
            m = int(counts[cid] - before[cid])
            if not m:
                continue
            ch.count += m
            pairs = index[row : row + m]
            row += m
            rec = _record(OP_MESSAGE_INDEX, struct.pack("<HI", cid, pairs.nbytes) + pairs.tobytes())
            entries.append(struct.pack("<HQ", cid, pos))
            indexes.append(rec)
            pos += len(rec)
        self._write(b"".join(indexes))
        index_map = b"".join(entries)
        self._chunk_indexes.append(_record(OP_CHUNK_INDEX, struct.pack(
            "<QQQQI", t0, t1, chunk_start, chunk_length, len(index_map)) + index_map
            + struct.pack("<Q", self._pos - chunk_start - chunk_length) + _str("zstd")
            + struct.pack("<QQ", len(compressed), size)))  # fmt: skip
        self._start_ns = t0 if self._start_ns is None else min(self._start_ns, t0)
        self._end_ns = max(self._end_ns, t1)

    def flush(self) -> None:
        self._f.flush()

    def write_metadata(self, name: str, metadata: dict[str, str]) -> None:
        rec = _record(OP_METADATA, _str(name) + _map(metadata))
        self._metadata_indexes.append(_record(OP_METADATA_INDEX, struct.pack(
            "<QQ", self._pos, len(rec)) + _str(name)))  # fmt: skip
        self._write(rec)

    def close(self) -> None:
        """Data end, summary and footer; the file is then complete (it is not closed here)."""
        self._write(_record(OP_DATA_END, struct.pack("<I", self._crc)))
        summary_start = self._pos
        counts = b"".join(struct.pack("<HQ", c.id, c.count) for c in self._channels.values())
        total = sum(c.count for c in self._channels.values())
        stats = _record(OP_STATISTICS, struct.pack(
            "<QHIIIIQQ", total, len(self._schemas), len(self._channels), 0,
            len(self._metadata_indexes), len(self._chunk_indexes), self._start_ns or 0,
            self._end_ns) + struct.pack("<I", len(counts)) + counts)  # fmt: skip
        groups = [
            (OP_SCHEMA, self._schema_records),
            (OP_CHANNEL, self._channel_records),
            (OP_STATISTICS, [stats]),
            (OP_CHUNK_INDEX, self._chunk_indexes),
            (OP_METADATA_INDEX, self._metadata_indexes),
        ]
        summary, offsets, pos = [], [], summary_start
        for opcode, recs in groups:
            if recs:
                blob = b"".join(recs)
                offsets.append(_record(OP_SUMMARY_OFFSET, struct.pack("<BQQ", opcode, pos,
                                                                      len(blob))))  # fmt: skip
                summary.append(blob)
                pos += len(blob)
        summary_bytes = b"".join(summary) + b"".join(offsets)
        footer_head = struct.pack("<BQQQ", OP_FOOTER, 20, summary_start, pos)
        crc = crc32(footer_head, crc32(summary_bytes))
        self._f.write(summary_bytes + footer_head + struct.pack("<I", crc) + MAGIC)
        self._f.flush()
