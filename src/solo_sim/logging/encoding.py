"""Protobuf messages in bulk: fixed layouts filled from arrays by one compiled pass per block.

Every message solo-sim logs per tick (and ``/scene`` at 50 Hz) has the same fields in every
row; only double values and the timestamp change. A ``Layout`` is such a message body as
constant bytes with doubles at fixed offsets (proto3 allows a zero-valued field to be written
explicitly, so a double is always 8 bytes at its offset). ``Form.encode`` writes a block's
messages, each one or more parts (a layout, optionally wrapped as a nested field), with the
``google.protobuf.Timestamp`` field per part, in one call: the per-row work is byte copies.
Against changing protobuf objects in place and serializing them per message, ``/scene`` went from
about 45 to 4 µs a message (benchmarks/results_logging.md times each stage).
"""

import struct

import numpy as np
from google.protobuf.message import Message

from ..jit import entry, njit
from ..trace import INDEX

_STAMP_MAX = 2 + 1 + 5 + 1 + 5  # key, length, seconds (5 varint bytes), nanoseconds (5)
_VARINT_MAX = 5  # a nested message's length: any block's message is far below 2**35 bytes


def varint(v: int) -> bytes:
    out = bytearray()
    while True:
        b = v & 0x7F
        v >>= 7
        if v:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def key(field: int, wire: int) -> bytes:
    return varint(field << 3 | wire)


def string(field: int, s: str) -> bytes:
    b = s.encode()
    return key(field, 2) + varint(len(b)) + b


class Layout:
    """A message body: constant bytes with doubles at fixed offsets (slot ``s`` at
    ``offsets[s]``), filled from one row of values per message."""

    def __init__(self) -> None:
        self.template = bytearray()
        self.offsets: list[int] = []
        self.columns: list[int] = []  # the trace column of each slot (layouts built by name)

    def const(self, data: bytes) -> "Layout":
        self.template += data
        return self

    def double(self, column: str | None = None) -> "Layout":
        """A double slot: from the trace column ``column``, or (None) from the caller's values."""
        self.offsets.append(len(self.template))
        self.columns.append(-1 if column is None else INDEX[column])
        self.template += bytes(8)
        return self

    def scalar(self, field: int, column: str | None = None) -> "Layout":
        return self.const(key(field, 1)).double(column)

    def packed(self, field: int, columns: list[str | None]) -> "Layout":
        self.const(key(field, 2) + varint(8 * len(columns)))
        for c in columns:
            self.double(c)
        return self

    def nested(self, field: int, inner: "Layout") -> "Layout":
        self.const(key(field, 2) + varint(len(inner.template)))
        return self.append(inner)

    def append(self, other: "Layout") -> "Layout":
        base = len(self.template)
        self.template += other.template
        self.offsets += [base + o for o in other.offsets]
        self.columns += other.columns
        return self

    @classmethod
    def of_message(cls, message: Message, slots: list[tuple[Message, str]]) -> "Layout":
        """The layout of ``message`` serialized, with slot ``s`` the double field
        ``slots[s] = (sub-message, field name)`` of it (its value there is ignored).

        Each slot's field is set to a distinct marker value, the message serialized by protobuf
        itself (so field numbers and order come from the schema), and the markers found."""
        for s, (sub, name) in enumerate(slots):
            setattr(sub, name, _marker(s))
        raw = message.SerializeToString()
        out = cls().const(raw)
        for s in range(len(slots)):
            mark = struct.pack("<d", _marker(s))
            at = raw.find(mark)
            if at < 0 or raw.find(mark, at + 1) >= 0:
                raise ValueError(f"slot {s} ({slots[s][1]}) is not one double in the message")
            out.offsets.append(at)
        return out

    def values(self, rows: np.ndarray) -> np.ndarray:
        """(n, slots) float64, C order: each slot's trace column of ``rows``."""
        return rows.take(self.columns, axis=1)


def _marker(s: int) -> float:
    # Doubles no message holds by chance, whose 8 bytes appear nowhere else in it.
    return struct.unpack("<d", struct.pack("<Q", 0x7FE5_A5A5_0000_0000 + 0x1_0001 * (s + 1)))[0]


class Form:
    """A message made of parts, each a ``Layout`` after its own Timestamp field (field 1) and,
    with a field number (not 0), wrapped as that nested field: ``[(layout, field), ...]``.
    Built once per channel; ``encode`` then writes a block of messages in one compiled pass."""

    def __init__(self, parts: list[tuple[Layout, int]]) -> None:
        if any(not 0 <= field < 16 for _, field in parts):
            raise ValueError("a wrapping field number must be below 16 (a one-byte key)")
        self.slots = [len(layout.offsets) for layout, _ in parts]
        self._keys = np.array([key(f, 2)[0] if f else 0 for _, f in parts], dtype=np.uint8)
        self._templates = np.frombuffer(b"".join(bytes(lay.template) for lay, _ in parts),
                                        dtype=np.uint8)  # fmt: skip
        self._tbounds = np.cumsum([0] + [len(lay.template) for lay, _ in parts], dtype=np.int64)
        self._offsets = np.array([o for lay, _ in parts for o in lay.offsets], dtype=np.int64)
        self._obounds = np.cumsum([0, *self.slots], dtype=np.int64)
        self._per_row = self._templates.size + len(parts) * (1 + _VARINT_MAX + _STAMP_MAX)

    def encode(self, t_ns: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(data, bounds): message ``k``, stamped ``t_ns[k]`` and filled from ``values[k]`` (every
        part's slots in order, float64), is ``data[bounds[k]:bounds[k + 1]]``."""
        t_ns = np.ascontiguousarray(t_ns, dtype=np.int64)
        n = t_ns.size
        values = np.ascontiguousarray(values, dtype="<f8").reshape(n, sum(self.slots))
        data = np.empty(n * self._per_row, dtype=np.uint8)
        bounds = np.empty(n + 1, dtype=np.int64)
        size = _ENCODE(t_ns, self._keys, self._templates, self._tbounds, self._offsets,
                       self._obounds, values.view(np.uint8), data, bounds)  # fmt: skip
        return data[:size], bounds


@njit(cache=True, nogil=True)
def _varint_size(v):
    n = 1
    while v >= 0x80:
        v >>= 7
        n += 1
    return n


@njit(cache=True, nogil=True)
def _put_varint(data, pos, v):
    while v >= 0x80:
        data[pos] = (v & 0x7F) | 0x80
        v >>= 7
        pos += 1
    data[pos] = v
    return pos + 1


@njit(cache=True, nogil=True)
def _encode(t_ns, keys, templates, tbounds, offsets, obounds, values, data, bounds):
    pos = 0
    for k in range(t_ns.size):
        bounds[k] = pos
        sec, nsec = t_ns[k] // 1_000_000_000, t_ns[k] % 1_000_000_000
        inner = 0  # proto3-minimal Timestamp: zero fields left out
        if sec:
            inner += 1 + _varint_size(sec)
        if nsec:
            inner += 1 + _varint_size(nsec)
        row = values[k]
        for p in range(keys.size):
            t0, t1 = tbounds[p], tbounds[p + 1]
            if keys[p]:
                data[pos] = keys[p]
                pos = _put_varint(data, pos + 1, 2 + inner + t1 - t0)
            data[pos] = 0x0A
            data[pos + 1] = inner  # at most 12: one varint byte
            pos += 2
            if sec:
                data[pos] = 0x08
                pos = _put_varint(data, pos + 1, sec)
            if nsec:
                data[pos] = 0x10
                pos = _put_varint(data, pos + 1, nsec)
            # Copies through views of exactly the bytes concerned: indexing the whole arrays
            # at computed positions kept LLVM from vectorising the copy (12x slower).
            n = t1 - t0
            out, template = data[pos : pos + n], templates[t0:t1]
            for b in range(n):
                out[b] = template[b]
            for s in range(obounds[p], obounds[p + 1]):
                slot, value = out[offsets[s] : offsets[s] + 8], row[8 * s : 8 * s + 8]
                for b in range(8):
                    slot[b] = value[b]
            pos += n
    bounds[t_ns.size] = pos
    return pos


_ENCODE = entry(_encode)  # what Python calls: saved machine code when there is some
