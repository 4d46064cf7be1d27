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
import zlib
from dataclasses import dataclass
from typing import BinaryIO

import numpy as np
import zstandard
from numba import njit

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS, OP_METADATA = 7, 8, 11, 12
OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 13, 14, 15
_MESSAGE_HEAD = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel, sequence, log and publish time
# On these messages (doubles, mostly) level 1 gives zstd's default level 3's ratio (2.82 against
# 2.83 on a 2 s nominal run) at 1.5x its speed (172 against 112 MB/s here); lz4 was faster still
# (314 MB/s) but 14 % larger.
ZSTD_LEVEL = 1


def _str(s: str) -> bytes:
    b = s.encode()
    return struct.pack("<I", len(b)) + b


def _map(pairs: dict[str, str]) -> bytes:
    body = b"".join(_str(k) + _str(v) for k, v in sorted(pairs.items()))
    return struct.pack("<I", len(body)) + body


def _record(opcode: int, body: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(body)) + body


@njit(cache=True, nogil=True)
def pack_messages(channel, sequence, log_time, data, starts, ends, out, offsets):
    """Message records for messages ``k`` (channel, sequence and log time per message, payload
    ``data[starts[k]:ends[k]]``), in order, into ``out``; ``offsets[k]`` gets each record's
    offset. Returns the bytes written. Publish time is the log time."""
    pos = 0
    for k in range(channel.size):
        n = ends[k] - starts[k]
        offsets[k] = pos
        out[pos] = OP_MESSAGE
        length = 2 + 4 + 8 + 8 + n
        for b in range(8):
            out[pos + 1 + b] = (length >> (8 * b)) & 0xFF
        c = channel[k]
        out[pos + 9] = c & 0xFF
        out[pos + 10] = (c >> 8) & 0xFF
        s = sequence[k]
        for b in range(4):
            out[pos + 11 + b] = (s >> (8 * b)) & 0xFF
        t = log_time[k]
        for b in range(8):
            v = (t >> (8 * b)) & 0xFF
            out[pos + 15 + b] = v
            out[pos + 23 + b] = v
        out[pos + _MESSAGE_HEAD : pos + _MESSAGE_HEAD + n] = data[starts[k] : ends[k]]
        pos += _MESSAGE_HEAD + n
    return pos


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
        self._write(MAGIC + _record(OP_HEADER, _str("") + _str(library)))

    def _write(self, data: bytes) -> None:
        self._f.write(data)
        self._crc = zlib.crc32(data, self._crc)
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
        sequence = np.empty(n, dtype=np.int64)
        masks = {cid: channel == cid for cid in np.unique(channel).tolist()}
        for cid, mask in masks.items():
            ch = self._by_id[cid]
            sequence[mask] = np.arange(ch.count, ch.count + int(mask.sum()))
            ch.count += int(mask.sum())
        records = np.empty(n * _MESSAGE_HEAD + int((ends - starts).sum()), dtype=np.uint8)
        offsets = np.empty(n, dtype=np.int64)
        size = pack_messages(channel, sequence, log_time, data, starts, ends, records, offsets)
        raw = records[:size].tobytes()
        compressed = self._zstd.compress(raw)
        t0, t1 = int(log_time.min()), int(log_time.max())
        body = (struct.pack("<QQQI", t0, t1, len(raw), zlib.crc32(raw)) + _str("zstd")
                + struct.pack("<Q", len(compressed)))  # fmt: skip
        chunk_start = self._pos
        chunk = struct.pack("<BQ", OP_CHUNK, len(body) + len(compressed)) + body
        self._write(chunk)
        self._write(compressed)
        chunk_length = self._pos - chunk_start
        indexes, entries = [], []
        pos = self._pos
        for cid, mask in masks.items():
            pairs = np.empty((int(mask.sum()), 2), dtype="<u8")
            pairs[:, 0], pairs[:, 1] = log_time[mask], offsets[mask]
            rec = _record(OP_MESSAGE_INDEX, struct.pack("<HI", cid, pairs.nbytes) + pairs.tobytes())
            entries.append(struct.pack("<HQ", cid, pos))
            indexes.append(rec)
            pos += len(rec)
        self._write(b"".join(indexes))
        index_map = b"".join(entries)
        self._chunk_indexes.append(_record(OP_CHUNK_INDEX, struct.pack(
            "<QQQQI", t0, t1, chunk_start, chunk_length, len(index_map)) + index_map
            + struct.pack("<Q", self._pos - chunk_start - chunk_length) + _str("zstd")
            + struct.pack("<QQ", len(compressed), len(raw))))  # fmt: skip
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
        crc = zlib.crc32(footer_head, zlib.crc32(summary_bytes))
        self._f.write(summary_bytes + footer_head + struct.pack("<I", crc) + MAGIC)
        self._f.flush()
