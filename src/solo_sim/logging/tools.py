"""``solo-sim check`` and ``solo-sim recover``: validating a log, salvaging a killed or damaged one.

Both read the file record by record from an open file (an MCAP file is 8 bytes of magic, then
records of an opcode byte, a u64 length and a body, then the magic again), so no read is longer
than one record: a chunk or two is in memory whatever the log's size.

``check`` is strict, as the Foxglove app and the ``mcap`` tools would be: magic at both ends and
nothing after the end one; every record whole; every chunk's CRC, the data section's and the
summary's; every message decoded with its channel's schema; per-channel log times never going
back; the statistics, chunk, message and metadata indexes and summary offsets agreeing with what
the file holds. ``recover`` keeps every whole chunk: it skips a damaged one and goes on with the
next (scanning for the next chunk that checks where a length is damaged), stops at the cut-off end
of a killed run, and writes what it kept into a new, indexed file with ``mcap``'s writer.
"""

import io
import os
import struct
import tempfile
from collections import Counter, defaultdict
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Message,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from zlib_ng.zlib_ng import crc32

from ..errors import InputError, SoloSimError

MAGIC = b"\x89MCAP0\r\n"
_HEAD = struct.Struct("<BQ")  # a record's opcode and body length
_CHUNK_HEAD = struct.Struct("<QQQII")  # start and end time, uncompressed size, CRC, name length
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel, sequence, log time, publish time
_FOOTER_BYTES = _HEAD.size + 20
_CHUNK_MIN = _CHUNK_HEAD.size + 8  # a chunk's header with no compression name and no records
# Far above any chunk a writer makes (foxglove-sdk and mcap cut chunks at about 1 MiB; one huge
# message makes a chunk of its own size), and so the most a damaged length can make us allocate.
MAX_RECORD = 1 << 30
_KNOWN = frozenset(Opcode)
_PRIVATE = 0x80  # opcodes from 0x80 up are private records, which readers skip (MCAP spec)
_PLACEHOLDER = (1 << 64) - 1  # the Rust writer's chunk length until it patches the header
_SCAN_BLOCK = 1 << 20  # what the scan for the next whole chunk after damage reads at a time
_CHUNK_OPCODE = bytes([Opcode.CHUNK])
MAX_PROBLEMS = 20  # a damaged log can have a problem per message: the rest are counted
_RECORD_CLASSES: dict[int, Any] = {
    Opcode.HEADER: Header, Opcode.FOOTER: Footer, Opcode.SCHEMA: Schema,
    Opcode.CHANNEL: Channel, Opcode.CHUNK_INDEX: ChunkIndex,
    Opcode.ATTACHMENT: Attachment, Opcode.ATTACHMENT_INDEX: AttachmentIndex,
    Opcode.STATISTICS: Statistics, Opcode.METADATA: Metadata,
    Opcode.METADATA_INDEX: MetadataIndex, Opcode.SUMMARY_OFFSET: SummaryOffset,
    Opcode.DATA_END: DataEnd,
}  # fmt: skip


def _name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.title().replace("_", "")
    except ValueError:
        return f"private (0x{opcode:02x})"


def _seconds(t_ns: int | None) -> str:
    return "?" if t_ns is None else f"{t_ns / 1e9:.2f}"


# --- Records ------------------------------------------------------------------------------------


class _BadRecord(Exception):
    """A record whose framing is whole but whose body is not what its opcode says."""


class _Unframed(Exception):
    """No whole record where one should start: damage, or the cut-off end of a killed run."""

    def __init__(self, offset: int, detail: str, cut: bool) -> None:
        super().__init__(detail)
        self.offset, self.detail, self.cut = offset, detail, cut


class _Body(ReadDataStream):
    """A record body whose every field must be whole: ``mcap``'s reader returns a short last
    field, or raises ``struct.error``, where a length inside the body is damaged."""

    def read(self, length: int) -> bytes:
        data = super().read(length)
        if len(data) != length:
            raise _BadRecord(f"a field of {length} bytes runs past the record's end")
        return data


def _parse_counted(opcode: int, body: bytes) -> tuple[Any, int]:
    """The record in ``body`` and the number of bytes its fields took."""
    stream = _Body(io.BytesIO(body))
    try:
        return _RECORD_CLASSES[opcode].read(stream), stream.count
    except (McapError, struct.error, UnicodeDecodeError, _BadRecord) as exc:
        raise _BadRecord(f"{_name(opcode)} record: {exc or type(exc).__name__}") from None


def _parse(opcode: int, body: bytes) -> Any:
    return _parse_counted(opcode, body)[0]


def _index_entries(body: bytes) -> tuple[int, list[tuple[int, int]]]:
    """The channel and (log time, offset) entries of a MessageIndex record, parsed at once: one
    is written per channel per chunk, and ``mcap``'s reader reads each entry field by field."""
    try:
        channel, length = struct.unpack_from("<HI", body)
    except struct.error:
        raise _BadRecord("MessageIndex record: cut short") from None
    if 6 + length > len(body) or length % 16:
        raise _BadRecord(f"MessageIndex record: {length} bytes of entries in {len(body)}")
    return channel, list(struct.iter_unpack("<QQ", body[6 : 6 + length]))


def _message(buf: bytes, start: int, end: int) -> Message:
    if end - start < _MESSAGE_HEAD.size:
        raise _BadRecord(f"a Message record of {end - start} bytes, shorter than its header")
    channel, sequence, log_time, publish_time = _MESSAGE_HEAD.unpack_from(buf, start)
    data = buf[start + _MESSAGE_HEAD.size : end]
    return Message(channel_id=channel, sequence=sequence, log_time=log_time,
                   publish_time=publish_time, data=data)  # fmt: skip


@dataclass(frozen=True, slots=True)
class _Record:
    offset: int
    opcode: int
    head: bytes
    body: bytes

    @property
    def end(self) -> int:
        return self.offset + len(self.head) + len(self.body)


class _Reader:
    """An open MCAP file read one record at a time: no read longer than a record, and no record
    longer than what is left of the file or than MAX_RECORD."""

    def __init__(self, f: BinaryIO, path: Path) -> None:
        self._f, self.path = f, path
        self.size = os.fstat(f.fileno()).st_size
        self.pos = 0

    def read(self, n: int) -> bytes:
        try:
            data = self._f.read(n)
        except OSError as exc:
            raise SoloSimError(f"{self.path}: cannot read the log: {exc.strerror or exc}") from None
        self.pos += len(data)
        return data

    def seek(self, pos: int) -> None:
        self._f.seek(pos)
        self.pos = pos

    def next(self) -> _Record | None:
        """The record at the current position, None at the end of the file."""
        offset = self.pos
        head = self.read(_HEAD.size)
        if not head:
            return None
        if len(head) < _HEAD.size:
            raise _Unframed(offset, f"a record header cut off after {len(head)} of 9 bytes", True)
        opcode, length = _HEAD.unpack(head)
        if opcode not in _KNOWN and opcode < _PRIVATE:
            raise _Unframed(offset, f"no record starts here (opcode 0x{opcode:02x})", False)
        left = self.size - self.pos
        if opcode == Opcode.CHUNK and (length == _PLACEHOLDER or length < _CHUNK_MIN):
            # Its writer writes the header, then the data, then patches the header's lengths.
            raise _Unframed(offset, "a Chunk record its writer never finished", True)
        if length > left:
            detail = f"a {_name(opcode)} record of {length} bytes, {left} left in the file"
            raise _Unframed(offset, detail, True)
        if length > MAX_RECORD:
            raise _Unframed(offset, f"a {_name(opcode)} record of {length} bytes", False)
        body = self.read(length)
        if len(body) < length:  # the file shrank while we read it
            raise _Unframed(offset, f"a {_name(opcode)} record cut off", True)
        return _Record(offset, opcode, head, body)


# --- Chunks -------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class _ChunkHead:
    start_ns: int
    end_ns: int
    uncompressed_size: int
    crc: int
    compression: str
    data: bytes  # compressed

    @property
    def span(self) -> str:
        return f"t = {_seconds(self.start_ns)} to {_seconds(self.end_ns)} s"


def _chunk_head(body: bytes) -> _ChunkHead:
    try:
        start, end, usize, crc, name_len = _CHUNK_HEAD.unpack_from(body)
        compression = body[_CHUNK_HEAD.size : _CHUNK_HEAD.size + name_len].decode()
        (size,) = struct.unpack_from("<Q", body, _CHUNK_HEAD.size + name_len)
    except (struct.error, UnicodeDecodeError):
        raise _BadRecord("its header is cut short or garbled") from None
    begin = _CHUNK_HEAD.size + name_len + 8
    if begin + size > len(body):
        raise _BadRecord(f"its {size} bytes of records run past its end")
    if usize > MAX_RECORD:
        raise _BadRecord(f"it claims {usize} bytes uncompressed")
    return _ChunkHead(start, end, usize, crc, compression, body[begin : begin + size])


def _decompress(chunk: _ChunkHead) -> bytes:
    size = chunk.uncompressed_size
    if chunk.compression == "zstd":
        import zstandard

        try:
            # A size in the frame header is what zstandard allocates, max_output_size or not.
            framed = zstandard.get_frame_parameters(chunk.data).content_size
            if framed not in (size, zstandard.CONTENTSIZE_UNKNOWN):
                raise _BadRecord(f"its zstd frame holds {framed} bytes, its header says {size}")
            data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=size)
        except zstandard.ZstdError as exc:
            raise _BadRecord(f"zstd: {exc}") from None
    elif chunk.compression == "lz4":
        import lz4.frame

        try:
            data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=size + 1)
        except RuntimeError as exc:
            raise _BadRecord(f"lz4: {exc}") from None
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise _BadRecord(f"unknown compression {chunk.compression!r}")
    if len(data) != size:
        raise _BadRecord(f"it decompresses to {len(data)} bytes, its header says {size}")
    if chunk.crc and crc32(data) != chunk.crc:
        raise _BadRecord(f"CRC mismatch: {crc32(data):08x}, its header says {chunk.crc:08x}")
    return data


def _chunk_records(chunk: _ChunkHead) -> list[tuple[int, McapRecord]]:
    """The schemas, channels and messages of a chunk, in order, each with its offset in the
    chunk's records; all or none (a damaged chunk yields nothing)."""
    data = _decompress(chunk)
    out: list[tuple[int, McapRecord]] = []
    pos, n = 0, len(data)
    while pos < n:
        if pos + _HEAD.size > n:
            raise _BadRecord(f"a record header cut off at byte {pos} of its records")
        opcode, length = _HEAD.unpack_from(data, pos)
        start, end = pos + _HEAD.size, pos + _HEAD.size + length
        if end > n:
            raise _BadRecord(f"a {_name(opcode)} record runs past its end")
        if opcode == Opcode.MESSAGE:
            out.append((pos, _message(data, start, end)))
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
            out.append((pos, _parse(opcode, data[start:end])))
        elif opcode < _PRIVATE:
            raise _BadRecord(f"a {_name(opcode)} record inside a chunk")
        pos = end
    return out


def _plausible_chunk(block: bytes, i: int, left: int) -> bool:
    """Whether the bytes at ``block[i]`` could start a chunk record ``left`` bytes from the end
    of the file: a cheap filter before reading and decompressing a candidate."""
    fixed = _HEAD.size + _CHUNK_HEAD.size
    if len(block) < i + fixed:
        return False
    _, length = _HEAD.unpack_from(block, i)
    *_, usize, _, name_len = _CHUNK_HEAD.unpack_from(block, i + _HEAD.size)
    if length > min(left - _HEAD.size, MAX_RECORD) or usize > MAX_RECORD or name_len > 4:
        return False
    name = block[i + fixed : i + fixed + name_len]
    if name not in (b"", b"zstd", b"lz4") or len(block) < i + fixed + name_len + 8:
        return False
    (size,) = struct.unpack_from("<Q", block, i + fixed + name_len)
    return length == _CHUNK_HEAD.size + name_len + 8 + size


def _next_chunk(r: _Reader, start: int) -> tuple[_Record, _ChunkHead, list] | None:
    """The first chunk record at or after byte ``start`` that is whole and checks (CRC,
    decompression, records), read and decoded, the reader left after it; None if there is none."""
    pos = start
    while pos < r.size:
        r.seek(pos)
        block = r.read(_SCAN_BLOCK + 64)
        i = block.find(_CHUNK_OPCODE)
        while 0 <= i < _SCAN_BLOCK:
            if _plausible_chunk(block, i, r.size - pos - i):
                r.seek(pos + i)
                try:
                    rec = r.next()
                    if rec is not None:
                        head = _chunk_head(rec.body)
                        return rec, head, _chunk_records(head)
                except (_Unframed, _BadRecord):
                    pass
            i = block.find(_CHUNK_OPCODE, i + 1)
        pos += _SCAN_BLOCK
    return None


def _open(path: Path) -> BinaryIO:
    try:
        return open(path, "rb")
    except FileNotFoundError:
        raise InputError(f"{path}: no such log file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not a log file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read the log: {exc.strerror or exc}") from None


# --- check --------------------------------------------------------------------------------------


@dataclass
class CheckReport:
    path: Path
    problems: list[str] = field(default_factory=list)
    messages: Counter = field(default_factory=Counter)  # topic -> count
    first_ns: int | None = None
    last_ns: int | None = None
    more_problems: int = 0  # problems past MAX_PROBLEMS, counted only

    @property
    def ok(self) -> bool:
        return not self.problems

    def add(self, problem: str) -> None:
        if len(self.problems) < MAX_PROBLEMS:
            self.problems.append(problem)
        else:
            self.more_problems += 1


@dataclass(slots=True)
class _SeenChunk:
    """What a chunk index says of a chunk, as the data section held it (not its data)."""

    # Record length, start and end time, compression, compressed and uncompressed size.
    fields: tuple
    span: str
    index_offsets: dict[int, int] = field(default_factory=dict)  # channel -> its MessageIndex
    index_length: int = 0


class _Checker:
    """Everything ``check`` learns from the records, as the stream goes."""

    def __init__(self, r: _Reader, rep: CheckReport) -> None:
        from mcap_protobuf.decoder import DecoderFactory

        self.r, self.rep = r, rep
        self.factory = DecoderFactory()
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.decoders: dict[int, Callable[[bytes], Any] | None] = {}
        self.last_ns: dict[int, int] = {}
        self.counts: Counter[int] = Counter()  # messages by channel id
        self.repeats: dict[tuple[int, str], list] = {}  # (channel, kind) -> [first line, count]
        self.chunks: dict[int, _SeenChunk] = {}
        self.last_chunk: _SeenChunk | None = None  # the chunk whose message indexes come next
        # Its messages' (log time, offset) by channel; None where the chunk did not decode.
        self.entries: dict[int, list[tuple[int, int]]] | None = None
        self.metadata: dict[int, tuple[int, str]] = {}  # offset -> (record length, name)
        self.attachments: dict[int, tuple] = {}
        self.summary: list[_Record] = []
        self.summary_channels: dict[int, Channel] = {}  # for the topics of undefined channels
        self.crc = crc32(MAGIC)
        self.data_end: int | None = None  # where the summary section starts

    # The stream.

    def run(self) -> None:
        last = 0  # the last whole record's offset (0: the magic)
        while True:
            try:
                rec = self.r.next()
            except _Unframed as bad:
                self._unframed(bad, last + 1 if last else len(MAGIC))
                return
            if rec is None:
                self.rep.add(f"truncated: the file ends at byte {self.r.pos} with no footer "
                             "(a killed run? try solo-sim recover)")  # fmt: skip
                return
            if not last and rec.opcode != Opcode.HEADER:
                self.rep.add(f"the first record is a {_name(rec.opcode)}, not a Header")
            if rec.opcode == Opcode.FOOTER:
                self._footer(rec)
                return
            try:
                self._record(rec)
            except _BadRecord as exc:
                self.rep.add(f"byte {rec.offset}: {exc}")
            last = rec.offset

    def _unframed(self, bad: _Unframed, scan_from: int) -> None:
        found = _next_chunk(self.r, scan_from)
        if found is not None:
            self.rep.add(f"damaged at byte {bad.offset}: {bad.detail}; whole chunks follow from "
                         f"byte {found[0].offset} (try solo-sim recover)")  # fmt: skip
        elif bad.cut:
            self.rep.add(f"truncated at byte {bad.offset}: {bad.detail} "
                         "(a killed run? try solo-sim recover)")  # fmt: skip
        else:
            self.rep.add(f"damaged at byte {bad.offset}: {bad.detail} (try solo-sim recover)")

    def _record(self, rec: _Record) -> None:
        if self.data_end is None:
            if rec.opcode == Opcode.DATA_END:
                self._data_end(rec)
                return
            self.crc = crc32(rec.body, crc32(rec.head, self.crc))
            if rec.opcode != Opcode.MESSAGE_INDEX:
                self.last_chunk = None
            self._data(rec)
        else:
            self.summary.append(rec)

    def _data(self, rec: _Record) -> None:
        op = rec.opcode
        if op == Opcode.CHUNK:
            self._chunk(rec)
        elif op == Opcode.MESSAGE:
            self._message(_message(rec.body, 0, len(rec.body)))
        elif op == Opcode.SCHEMA:
            self._schema(_parse(op, rec.body))
        elif op == Opcode.CHANNEL:
            self._channel(_parse(op, rec.body))
        elif op == Opcode.MESSAGE_INDEX:
            self._message_index(rec)
        elif op == Opcode.METADATA:
            self.metadata[rec.offset] = (rec.end - rec.offset, _parse(op, rec.body).name)
        elif op == Opcode.ATTACHMENT:
            self._attachment(rec)
        elif op == Opcode.HEADER and rec.offset == len(MAGIC):
            _parse(op, rec.body)
        elif op < _PRIVATE:
            self.rep.add(f"byte {rec.offset}: a {_name(op)} record in the data section")

    def _chunk(self, rec: _Record) -> None:
        try:
            head = _chunk_head(rec.body)
        except _BadRecord as exc:
            # Its message indexes follow: they are no problem of their own.
            self.last_chunk = _SeenChunk((), "")
            raise _BadRecord(f"Chunk record: {exc}") from None
        fields = (rec.end - rec.offset, head.start_ns, head.end_ns, head.compression,
                  len(head.data), head.uncompressed_size)  # fmt: skip
        self.last_chunk = self.chunks[rec.offset] = _SeenChunk(fields, head.span)
        self.entries = None
        try:
            records = _chunk_records(head)
        except _BadRecord as exc:
            raise _BadRecord(f"the chunk of {head.span}: {exc}") from None
        entries = defaultdict(list)
        for offset, record in records:
            if isinstance(record, Message):
                entries[record.channel_id].append((record.log_time, offset))
                self._message(record)
            elif isinstance(record, Schema):
                self._schema(record)
            else:
                self._channel(record)
        self.entries = dict(entries)

    def _schema(self, schema: Schema) -> None:
        known = self.schemas.setdefault(schema.id, schema)
        if known != schema:
            self.rep.add(f"schema {schema.id} is defined twice, differently")

    def _channel(self, channel: Channel) -> None:
        known = self.channels.setdefault(channel.id, channel)
        if known != channel:
            self.rep.add(f"channel {channel.id} is defined twice, differently")

    def _message(self, msg: Message) -> None:
        cid, t = msg.channel_id, msg.log_time
        self.counts[cid] += 1
        rep = self.rep
        rep.first_ns = t if rep.first_ns is None or t < rep.first_ns else rep.first_ns
        rep.last_ns = t if rep.last_ns is None or t > rep.last_ns else rep.last_ns
        channel = self.channels.get(cid)
        if channel is None:
            self._repeat(cid, "orphan", f"channel {cid}: messages with no Channel record "
                                        "before them")  # fmt: skip
            return
        prev = self.last_ns.get(cid)
        if prev is not None and t < prev:
            self._repeat(cid, "order", f"{channel.topic}: log time goes back at {t} ns")
        self.last_ns[cid] = t
        decoder = self._decoder(channel)
        if decoder is not None:
            try:
                decoder(msg.data)
            except Exception as exc:  # whatever the schema's own decoder raises
                self._repeat(cid, "decode", f"{channel.topic}: cannot decode the message at "
                                            f"{t} ns: {type(exc).__name__}: {exc}")  # fmt: skip

    def _decoder(self, channel: Channel) -> Callable[[bytes], Any] | None:
        if channel.id in self.decoders:
            return self.decoders[channel.id]
        decoder = None
        schema = self.schemas.get(channel.schema_id)
        try:
            decoder = self.factory.decoder_for(channel.message_encoding, schema)
            if decoder is None:
                name = schema.name if schema else None
                self.rep.add(f"{channel.topic}: no decoder for {channel.message_encoding!r} "
                             f"messages with schema {name!r}")  # fmt: skip
        except Exception as exc:  # a schema that does not build: protobuf raises its own
            self.rep.add(f"{channel.topic}: cannot use its schema: {type(exc).__name__}: {exc}")
        self.decoders[channel.id] = decoder
        return decoder

    def _repeat(self, cid: int, kind: str, line: str) -> None:
        seen = self.repeats.setdefault((cid, kind), [line, 0])
        seen[1] += 1

    def _message_index(self, rec: _Record) -> None:
        cid, entries = _index_entries(rec.body)
        chunk = self.last_chunk
        if chunk is None:
            self.rep.add(f"byte {rec.offset}: a MessageIndex record that follows no chunk")
            return
        chunk.index_offsets[cid] = rec.offset
        chunk.index_length += rec.end - rec.offset
        if self.entries is None:
            return
        if sorted(entries) != sorted(self.entries.pop(cid, [])):
            self.rep.add(f"byte {rec.offset}: the message index of {self._topic(cid)} "
                         f"disagrees with its chunk ({chunk.span})")  # fmt: skip

    def _attachment(self, rec: _Record) -> None:
        att, used = _parse_counted(rec.opcode, rec.body)
        # The CRC, the last field, covers the fields before it; mcap's reader skips it.
        (crc,) = struct.unpack_from("<I", rec.body, used - 4)
        if crc and crc32(rec.body[: used - 4]) != crc:
            self.rep.add(f"byte {rec.offset}: attachment {att.name!r}: CRC mismatch")
        self.attachments[rec.offset] = (rec.end - rec.offset, att.log_time, att.create_time,
                                        len(att.data), att.name, att.media_type)  # fmt: skip

    def _data_end(self, rec: _Record) -> None:
        end = _parse(rec.opcode, rec.body)
        if end.data_section_crc and end.data_section_crc != self.crc:
            self.rep.add(f"data section CRC mismatch: {self.crc:08x}, DataEnd says "
                         f"{end.data_section_crc:08x}")  # fmt: skip
        self.data_end = rec.end

    # The end of the file, and the summary against the data.

    def _footer(self, rec: _Record) -> None:
        end = self.r.pos
        magic = self.r.read(len(MAGIC))
        if magic != MAGIC:
            what = "cut off" if len(magic) < len(MAGIC) else "not there"
            self.rep.add(f"truncated at byte {end}: the end magic is {what} "
                         "(a killed run? try solo-sim recover)")  # fmt: skip
        elif extra := self.r.size - self.r.pos:
            self.rep.add(f"{extra} byte{'s' if extra > 1 else ''} of foreign data after the end "
                         f"magic at byte {end} (two runs writing one file?)")  # fmt: skip
        try:
            self._summary(_parse(rec.opcode, rec.body), rec)
        except _BadRecord as exc:
            self.rep.add(f"the summary: {exc}")

    def _summary(self, footer: Footer, rec: _Record) -> None:
        if self.data_end is None:
            self.rep.add("no DataEnd record before the footer")
        crc = crc32(b"".join(x.head + x.body for x in self.summary))
        if footer.summary_crc and crc32(rec.head + rec.body[:16], crc) != footer.summary_crc:
            self.rep.add("summary CRC mismatch")
        start = self.summary[0].offset if self.summary else 0
        offsets = [x.offset for x in self.summary if x.opcode == Opcode.SUMMARY_OFFSET]
        if (footer.summary_start, footer.summary_offset_start) != (start, min(offsets, default=0)):
            self.rep.add("the footer's summary offsets do not point at the summary")
        parsed: dict[int, list] = defaultdict(list)
        for x in self.summary:
            if x.opcode not in _SUMMARY_OPCODES:
                self.rep.add(f"byte {x.offset}: a {_name(x.opcode)} record in the summary section")
            else:
                parsed[x.opcode].append(_parse(x.opcode, x.body))
        self._summary_definitions(parsed)
        self._statistics(parsed[Opcode.STATISTICS])
        self._chunk_indexes(parsed[Opcode.CHUNK_INDEX])
        self._other_indexes(parsed)
        self._summary_offsets(parsed[Opcode.SUMMARY_OFFSET])

    def _summary_definitions(self, parsed: dict[int, list]) -> None:
        for kind, ours, opcode in (("schema", self.schemas, Opcode.SCHEMA),
                                   ("channel", self.channels, Opcode.CHANNEL)):  # fmt: skip
            theirs = {x.id: x for x in parsed[opcode]}
            if missing := sorted(theirs.keys() - ours.keys()):
                self.rep.add(f"the summary has {kind}s the data section lacks: {missing}")
            if differ := sorted(i for i in theirs.keys() & ours.keys() if theirs[i] != ours[i]):
                self.rep.add(f"the summary's {kind}s {differ} differ from the data section's")
        self.summary_channels = {x.id: x for x in parsed[Opcode.CHANNEL]}

    def _statistics(self, found: list[Statistics]) -> None:
        if len(found) != 1:
            self.rep.add("no summary or statistics section" if not found
                         else f"{len(found)} statistics records")  # fmt: skip
            return
        stats = found[0]
        counted = sum(self.counts.values())
        if counted != stats.message_count:
            self.rep.add(f"{counted} messages read, statistics say {stats.message_count}")
        said = stats.channel_message_counts
        ids = sorted(set(self.counts) | set(said))
        if differ := [f"{self._topic(i)} {self.counts[i]} read, {said.get(i, 0)} said"
                      for i in ids if self.counts[i] != said.get(i, 0)]:  # fmt: skip
            self.rep.add(f"per-channel counts differ from the statistics: {', '.join(differ)}")
        held = {"schemas": (len(self.schemas), stats.schema_count),
                "channels": (len(self.channels), stats.channel_count),
                "chunks": (len(self.chunks), stats.chunk_count),
                "metadata records": (len(self.metadata), stats.metadata_count),
                "attachments": (len(self.attachments), stats.attachment_count)}  # fmt: skip
        if differ := [f"{said} {what} (the file holds {n})"
                      for what, (n, said) in held.items() if n != said]:  # fmt: skip
            self.rep.add(f"statistics say {', '.join(differ)}")
        span = (self.rep.first_ns, self.rep.last_ns) if counted else (0, 0)
        if span != (stats.message_start_time, stats.message_end_time):
            self.rep.add(f"messages from {span[0]} to {span[1]} ns, statistics say "
                         f"{stats.message_start_time} to {stats.message_end_time}")  # fmt: skip

    def _chunk_indexes(self, indexes: list[ChunkIndex]) -> None:
        for ci in indexes:
            seen = self.chunks.get(ci.chunk_start_offset)
            if seen is None:
                self.rep.add(f"a chunk index points at byte {ci.chunk_start_offset}, where no "
                             "chunk is")  # fmt: skip
                continue
            ours = (*seen.fields, seen.index_offsets, seen.index_length)
            theirs = (ci.chunk_length, ci.message_start_time, ci.message_end_time, ci.compression,
                      ci.compressed_size, ci.uncompressed_size, ci.message_index_offsets,
                      ci.message_index_length)  # fmt: skip
            if ours != theirs:
                self.rep.add(f"the chunk index of the chunk at byte {ci.chunk_start_offset} "
                             "disagrees with the chunk or its message indexes")  # fmt: skip
        unindexed = len(set(self.chunks) - {ci.chunk_start_offset for ci in indexes})
        if indexes and unindexed:
            self.rep.add(f"{unindexed} chunks have no chunk index")

    def _other_indexes(self, parsed: dict[int, list]) -> None:
        for mi in parsed[Opcode.METADATA_INDEX]:
            if self.metadata.get(mi.offset) != (mi.length, mi.name):
                self.rep.add(f"the metadata index of {mi.name!r} points at no such record")
        for ai in parsed[Opcode.ATTACHMENT_INDEX]:
            ours = (ai.length, ai.log_time, ai.create_time, ai.data_size, ai.name, ai.media_type)
            if self.attachments.get(ai.offset) != ours:
                self.rep.add(f"the attachment index of {ai.name!r} points at no such record")

    def _summary_offsets(self, offsets: list[SummaryOffset]) -> None:
        groups: dict[int, tuple[int, int]] = {}
        for x in self.summary:
            first, _ = groups.get(x.opcode, (x.offset, 0))
            groups[x.opcode] = (first, x.end)
        for so in offsets:
            group = (so.group_start, so.group_start + so.group_length)
            if so.group_length and groups.get(so.group_opcode) != group:
                self.rep.add(f"the summary offset of the {_name(so.group_opcode)} group does not "
                             "point at it")  # fmt: skip

    def _topic(self, cid: int) -> str:
        channel = self.channels.get(cid) or self.summary_channels.get(cid)
        return channel.topic if channel else f"channel {cid}"

    def finish(self) -> None:
        for (_, _), (line, n) in self.repeats.items():
            more = "" if n == 1 else f" (and {n - 1} more time{'s' if n > 2 else ''})"
            self.rep.add(line + more)
        for cid, n in self.counts.items():
            self.rep.messages[self._topic(cid)] += n
        if n := self.rep.more_problems:
            self.rep.problems.append(f"... and {n} more problem{'s' if n > 1 else ''}")


_SUMMARY_OPCODES = frozenset({Opcode.SCHEMA, Opcode.CHANNEL, Opcode.STATISTICS,
                              Opcode.CHUNK_INDEX, Opcode.ATTACHMENT_INDEX, Opcode.METADATA_INDEX,
                              Opcode.SUMMARY_OFFSET})  # fmt: skip


def check(path: Path) -> CheckReport:
    """Validate the MCAP log at ``path``; the report counts every message read, up to the first
    problem that stops the reading (a cut-off or damaged record)."""
    rep = CheckReport(Path(path))
    with _open(path) as f:
        r = _Reader(f, Path(path))
        if r.read(len(MAGIC)) != MAGIC:
            rep.add("not an MCAP file (no magic at the start)")
            return rep
        checker = _Checker(r, rep)
        checker.run()
        checker.finish()
    return rep


# --- recover ------------------------------------------------------------------------------------


@dataclass
class Loss:
    """A stretch of the input that ``recover`` could not use: a damaged chunk, or unreadable
    bytes up to the next chunk that checks."""

    offset: int
    nbytes: int
    start_ns: int | None
    end_ns: int | None
    chunk: bool
    messages: int | None = None  # from the message indexes after a damaged chunk, if whole

    def describe(self) -> str:
        span = f"t = {_seconds(self.start_ns)} to {_seconds(self.end_ns)} s"
        count = "" if self.messages is None else f", {self.messages} messages"
        where = "" if self.chunk else f"{self.nbytes} bytes from byte {self.offset}, "
        return f"{where}{span}{count}"


@dataclass
class Recovery:
    """What ``recover`` wrote and what it had to leave out. Unpacks as ``(path, kept)``."""

    path: Path
    kept: int = 0
    expected: int | None = None  # the input's own message count, where its summary checks
    losses: list[Loss] = field(default_factory=list)
    orphans: int = 0  # messages whose channel or schema was in a damaged chunk
    cut: tuple[int, int] | None = None  # (offset, bytes) of the unfinished end of a killed run
    trailing: int = 0  # bytes after the input's end magic

    def __iter__(self) -> Iterator:
        return iter((self.path, self.kept))

    def notes(self) -> list[str]:
        """One clause per kind of loss, for the one line ``solo-sim recover`` prints."""
        out = []
        chunks = [x.describe() for x in self.losses if x.chunk]
        stretches = [x.describe() for x in self.losses if not x.chunk]
        for items, what in ((chunks, "damaged chunk"), (stretches, "unreadable stretch")):
            if items:
                shown = "; ".join(items[:5]) + ("; ..." if len(items) > 5 else "")
                out.append(f"skipped {len(items)} {what}{'s' if len(items) > 1 else ''} ({shown})")
        if self.orphans:
            out.append(f"dropped {self.orphans} messages whose channel definition was lost")
        if self.cut:
            out.append(f"dropped the unfinished end ({self.cut[1]} bytes from byte {self.cut[0]})")
        if self.trailing:
            out.append(f"ignored {self.trailing} bytes after the log's end magic")
        return out


@dataclass
class _Summary:
    schemas: dict[int, Schema]
    channels: dict[int, Channel]
    message_count: int | None


def _read_summary(r: _Reader) -> _Summary | None:
    """The schemas, channels and statistics of the summary a complete log ends with, where its
    footer is whole and its CRC checks; None otherwise."""
    footer_at = r.size - _FOOTER_BYTES - len(MAGIC)
    if footer_at < len(MAGIC):
        return None
    r.seek(footer_at)
    tail = r.read(_FOOTER_BYTES + len(MAGIC))
    if tail[_FOOTER_BYTES:] != MAGIC or _HEAD.unpack_from(tail) != (Opcode.FOOTER, 20):
        return None
    footer = _parse(Opcode.FOOTER, tail[_HEAD.size : _FOOTER_BYTES])
    if not len(MAGIC) <= footer.summary_start < footer_at:
        return None
    r.seek(footer.summary_start)
    out, crc = _Summary({}, {}, None), 0
    try:
        while r.pos < footer_at:
            rec = r.next()
            if rec is None or rec.end > footer_at:
                return None
            crc = crc32(rec.body, crc32(rec.head, crc))
            if rec.opcode == Opcode.SCHEMA:
                schema = _parse(rec.opcode, rec.body)
                out.schemas[schema.id] = schema
            elif rec.opcode == Opcode.CHANNEL:
                channel = _parse(rec.opcode, rec.body)
                out.channels[channel.id] = channel
            elif rec.opcode == Opcode.STATISTICS:
                out.message_count = _parse(rec.opcode, rec.body).message_count
    except (_Unframed, _BadRecord):
        return None
    # The CRC covers the summary and the footer up to the CRC itself (MCAP spec).
    if footer.summary_crc and crc32(tail[: _HEAD.size + 16], crc) != footer.summary_crc:
        return None
    return out


def _write_error(target: Path, exc: OSError) -> SoloSimError:
    # mcap_log imports MuJoCo and numba: only on this path.
    from .mcap_log import LogWriteError

    return LogWriteError(f"{target}: cannot write the recovered log: {exc.strerror or exc}")


class _Output:
    """The recovered log: ``mcap``'s writer on a temporary file of its own beside the final
    name, renamed over it by ``finish``. The writer raises the OSError of a full or read-only
    disk at once, where foxglove-sdk's logs it once per message and goes on."""

    def __init__(self, target: Path) -> None:
        from mcap.writer import CompressionType, Writer

        self.target = target
        fd, name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
        self.tmp = Path(name)
        self.file = os.fdopen(fd, "wb")
        try:
            umask = os.umask(0)
            os.umask(umask)
            os.fchmod(fd, 0o666 & ~umask)  # mkstemp's 0600 is for the temporary file only
            self.writer = Writer(self.file, compression=CompressionType.ZSTD,
                                 enable_data_crcs=True)  # fmt: skip
            self.writer.start(profile="", library="solo-sim recover")
        except BaseException:
            self.discard()
            raise
        self.schema_ids: dict[int, int] = {}  # input id -> output id
        self.channel_ids: dict[int, int] = {}

    def message(self, channel: Channel, schema: Schema | None, msg: Message) -> None:
        out_id = self.channel_ids.get(channel.id)
        if out_id is None:
            schema_id = 0
            if schema is not None:
                schema_id = self.schema_ids.get(schema.id) or self.writer.register_schema(
                    schema.name, schema.encoding, schema.data
                )
                self.schema_ids[schema.id] = schema_id
            out_id = self.writer.register_channel(channel.topic, channel.message_encoding,
                                                  schema_id, channel.metadata)  # fmt: skip
            self.channel_ids[channel.id] = out_id
        self.writer.add_message(out_id, msg.log_time, msg.data, msg.publish_time, msg.sequence)

    def finish(self) -> None:
        self.writer.finish()
        self.file.flush()
        os.fsync(self.file.fileno())
        self.file.close()
        os.replace(self.tmp, self.target)

    def discard(self) -> None:
        try:
            self.file.close()
        except OSError:  # the buffered bytes of a full disk: the file goes either way
            pass
        self.tmp.unlink(missing_ok=True)


class _Salvage:
    """The records of the input, streamed into an _Output: whole chunks kept, damaged ones
    skipped, the cut-off end dropped."""

    def __init__(self, r: _Reader, out: _Output, result: Recovery, summary: _Summary | None,
                 complete: bool) -> None:  # fmt: skip
        self.r, self.out, self.result, self.complete = r, out, result, complete
        self.fallback = summary or _Summary({}, {}, None)
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.last_ns: int | None = None
        self.open_loss: Loss | None = None  # a damaged chunk, whose message indexes follow

    def run(self) -> None:
        last = 0  # the last whole record's offset (0: the magic)
        while True:
            try:
                rec = self.r.next()
            except _Unframed as bad:
                found = self._resync(bad, last)
                if found is None:
                    return
                last = found  # so that each scan starts past the last one's find
                continue
            if rec is None:
                self._unfinished(last)
                return
            if rec.opcode == Opcode.FOOTER:
                if self.r.read(len(MAGIC)) == MAGIC:
                    self.result.trailing = self.r.size - self.r.pos
                return
            if rec.opcode != Opcode.MESSAGE_INDEX:
                self.open_loss = None
            self._record(rec)
            last = rec.offset

    def _record(self, rec: _Record) -> None:
        op = rec.opcode
        try:
            if op == Opcode.CHUNK:
                self._chunk(rec)
            elif op == Opcode.MESSAGE:
                self._message(_message(rec.body, 0, len(rec.body)))
            elif op in (Opcode.SCHEMA, Opcode.CHANNEL):
                self._define(_parse(op, rec.body))
            elif op == Opcode.METADATA:
                md = _parse(op, rec.body)
                self.out.writer.add_metadata(md.name, md.metadata)
            elif op == Opcode.ATTACHMENT:
                a = _parse(op, rec.body)
                self.out.writer.add_attachment(a.create_time, a.log_time, a.name, a.media_type,
                                               a.data)  # fmt: skip
            elif op == Opcode.MESSAGE_INDEX and self.open_loss is not None:
                entries = len(_index_entries(rec.body)[1])
                self.open_loss.messages = (self.open_loss.messages or 0) + entries
        except _BadRecord:
            if op == Opcode.CHUNK:
                self._lose_chunk(rec)
            # Any other record is one of few bytes (a definition, an index, metadata): a damaged
            # one costs its messages or nothing, as the counts say.

    def _chunk(self, rec: _Record) -> None:
        head = _chunk_head(rec.body)
        try:
            records = _chunk_records(head)
        except _BadRecord:
            self._lose_chunk(rec, head)
            return
        self._write_chunk(records)

    def _lose_chunk(self, rec: _Record, head: _ChunkHead | None = None) -> None:
        start, end = (head.start_ns, head.end_ns) if head else (self.last_ns, None)
        self.open_loss = Loss(rec.offset, rec.end - rec.offset, start, end, chunk=True)
        self.result.losses.append(self.open_loss)

    def _write_chunk(self, records: list[tuple[int, McapRecord]]) -> None:
        for _, record in records:
            if isinstance(record, Message):
                self._message(record)
            else:
                self._define(record)

    def _define(self, record: Schema | Channel) -> None:
        (self.schemas if isinstance(record, Schema) else self.channels)[record.id] = record

    def _message(self, msg: Message) -> None:
        cid = msg.channel_id
        channel = self.channels.get(cid) or self.fallback.channels.get(cid)
        schema = None
        if channel is not None and channel.schema_id:
            sid = channel.schema_id
            schema = self.schemas.get(sid) or self.fallback.schemas.get(sid)
        if channel is None or (channel.schema_id and schema is None):
            self.result.orphans += 1
            return
        self.out.message(channel, schema, msg)
        self.result.kept += 1
        self.last_ns = msg.log_time

    def _unfinished(self, last: int) -> None:
        """A killed run's log can end with a whole chunk record whose header its writer never
        patched: the end of the log, not damage in it."""
        losses = self.result.losses
        if not self.complete and losses and losses[-1].offset == last:
            lost = losses.pop()
            self.result.cut = (lost.offset, lost.nbytes)

    def _resync(self, bad: _Unframed, last: int) -> int | None:
        """Go on after ``bad`` from the next chunk that checks; its offset, None if there is
        none. The damage may be in the record before, whose length led here: the scan starts
        there."""
        losses = self.result.losses
        lost_last = bool(losses) and losses[-1].offset == last
        scan_from = last + 1 if last else len(MAGIC)
        found = _next_chunk(self.r, scan_from)
        if found is None:
            start = losses.pop().offset if lost_last else bad.offset
            if self.complete:
                losses.append(Loss(start, self.r.size - start, self.last_ns, None, chunk=False))
            else:
                self.result.cut = (start, self.r.size - start)
            return None
        rec, head, records = found
        if lost_last:
            losses[-1].nbytes = rec.offset - losses[-1].offset
            if losses[-1].end_ns is None:
                losses[-1].end_ns = head.start_ns
        else:
            losses.append(Loss(bad.offset, rec.offset - bad.offset, self.last_ns, head.start_ns,
                               chunk=False))  # fmt: skip
        self.open_loss = None
        self._write_chunk(records)
        return rec.offset


def _default_name(log: Path) -> str:
    stem = log.name.removesuffix(".tmp").removesuffix(".mcap").removesuffix(".partial")
    return f"{stem}.recovered.mcap"


def _target(log: Path, out: Path | None, force: bool) -> Path:
    """Where ``recover`` writes: ``out``, a file in the folder ``out``, or beside the log."""
    if out is None:
        target = log.with_name(_default_name(log))
    elif out.is_dir():
        target = out / _default_name(log)
    else:
        target = out
    if not target.parent.is_dir():
        why = (f"{target.parent} is not a folder" if target.parent.exists()
               else f"no such folder {target.parent}")  # fmt: skip
        raise InputError(f"{target}: cannot write there: {why}")
    if target.is_dir():
        raise InputError(f"{target}: is a folder")
    if target.exists() and os.path.samefile(target, log):
        raise InputError(f"{target}: is the log being recovered; give another --out")
    if (target.exists() or target.is_symlink()) and not force:
        raise InputError(f"{target}: already exists (--force to overwrite it)")
    return target


def recover(path: Path, out: Path | None = None, force: bool = False) -> Recovery:
    """Salvage the log at ``path`` into ``out`` (a file, or a folder for
    ``<stem>.recovered.mcap``; default: beside the log). An existing file is overwritten only
    with ``force``, the log itself never; a failed write leaves nothing behind."""
    path = Path(path)
    with _open(path) as f:
        r = _Reader(f, path)
        if r.read(len(MAGIC)) != MAGIC:
            raise InputError(f"{path}: not an MCAP file (no magic at the start)")
        target = _target(path, Path(out) if out is not None else None, force)
        summary = _read_summary(r)
        r.seek(r.size - len(MAGIC))
        complete = r.read(len(MAGIC)) == MAGIC
        r.seek(len(MAGIC))
        result = Recovery(target, expected=summary.message_count if summary else None)
        try:
            output = _Output(target)
        except OSError as exc:
            raise _write_error(target, exc) from None
        try:
            _Salvage(r, output, result, summary, complete).run()
            kept = {"source": str(path), "messages": str(result.kept)}
            output.writer.add_metadata("solo_sim_recovered", kept)
            output.finish()
        except BaseException as exc:
            output.discard()
            if isinstance(exc, OSError):
                raise _write_error(target, exc) from None
            raise
    return result
