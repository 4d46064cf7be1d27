"""Reading an MCAP file record by record: what ``check`` and ``recover`` share.

An MCAP file is 8 bytes of magic, then records of an opcode byte, a u64 length and a body, then
the magic again. The reader goes through an open file one record at a time, so no read is longer
than one record: a chunk or two is in memory whatever the log's size.
"""

import io
import os
import struct
from dataclasses import dataclass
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
HEAD = struct.Struct("<BQ")  # a record's opcode and body length
_CHUNK_HEAD = struct.Struct("<QQQII")  # start and end time, uncompressed size, CRC, name length
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel, sequence, log time, publish time
FOOTER_BYTES = HEAD.size + 20
_CHUNK_MIN = _CHUNK_HEAD.size + 8  # a chunk's header with no compression name and no records
# Far above any chunk a writer makes (foxglove-sdk and mcap cut chunks at about 1 MiB; one huge
# message makes a chunk of its own size), and so the most a damaged length can make us allocate.
MAX_RECORD = 1 << 30
_KNOWN = frozenset(Opcode)
PRIVATE = 0x80  # opcodes from 0x80 up are private records, which readers skip (MCAP spec)
_PLACEHOLDER = (1 << 64) - 1  # the Rust writer's chunk length until it patches the header
_SCAN_BLOCK = 1 << 20  # what the scan for the next whole chunk after damage reads at a time
_CHUNK_OPCODE = bytes([Opcode.CHUNK])
_RECORD_CLASSES: dict[int, Any] = {
    Opcode.HEADER: Header, Opcode.FOOTER: Footer, Opcode.SCHEMA: Schema,
    Opcode.CHANNEL: Channel, Opcode.CHUNK_INDEX: ChunkIndex,
    Opcode.ATTACHMENT: Attachment, Opcode.ATTACHMENT_INDEX: AttachmentIndex,
    Opcode.STATISTICS: Statistics, Opcode.METADATA: Metadata,
    Opcode.METADATA_INDEX: MetadataIndex, Opcode.SUMMARY_OFFSET: SummaryOffset,
    Opcode.DATA_END: DataEnd,
}  # fmt: skip


def opcode_name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.title().replace("_", "")
    except ValueError:
        return f"private (0x{opcode:02x})"


def seconds_text(t_ns: int | None) -> str:
    return "?" if t_ns is None else f"{t_ns / 1e9:.2f}"


# --- Records ------------------------------------------------------------------------------------


class BadRecord(Exception):
    """A record whose framing is whole but whose body is not what its opcode says."""


class Unframed(Exception):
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
            raise BadRecord(f"a field of {length} bytes runs past the record's end")
        return data


def parse_counted(opcode: int, body: bytes) -> tuple[Any, int]:
    """The record in ``body`` and the number of bytes its fields took."""
    stream = _Body(io.BytesIO(body))
    try:
        return _RECORD_CLASSES[opcode].read(stream), stream.count
    except (McapError, struct.error, UnicodeDecodeError, BadRecord) as exc:
        raise BadRecord(f"{opcode_name(opcode)} record: {exc or type(exc).__name__}") from None


def parse(opcode: int, body: bytes) -> Any:
    return parse_counted(opcode, body)[0]


def index_entries(body: bytes) -> tuple[int, list[tuple[int, int]]]:
    """The channel and (log time, offset) entries of a MessageIndex record, parsed at once: one
    is written per channel per chunk, and ``mcap``'s reader reads each entry field by field."""
    try:
        channel, length = struct.unpack_from("<HI", body)
    except struct.error:
        raise BadRecord("MessageIndex record: cut short") from None
    if 6 + length > len(body) or length % 16:
        raise BadRecord(f"MessageIndex record: {length} bytes of entries in {len(body)}")
    return channel, list(struct.iter_unpack("<QQ", body[6 : 6 + length]))


def read_message(buf: bytes, start: int, end: int) -> Message:
    if end - start < _MESSAGE_HEAD.size:
        raise BadRecord(f"a Message record of {end - start} bytes, shorter than its header")
    channel, sequence, log_time, publish_time = _MESSAGE_HEAD.unpack_from(buf, start)
    data = buf[start + _MESSAGE_HEAD.size : end]
    return Message(channel_id=channel, sequence=sequence, log_time=log_time,
                   publish_time=publish_time, data=data)  # fmt: skip


@dataclass(frozen=True, slots=True)
class Record:
    offset: int
    opcode: int
    head: bytes
    body: bytes

    @property
    def end(self) -> int:
        return self.offset + len(self.head) + len(self.body)


class Reader:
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

    def next(self) -> Record | None:
        """The record at the current position, None at the end of the file."""
        offset = self.pos
        head = self.read(HEAD.size)
        if not head:
            return None
        if len(head) < HEAD.size:
            raise Unframed(offset, f"a record header cut off after {len(head)} of 9 bytes", True)
        opcode, length = HEAD.unpack(head)
        if opcode not in _KNOWN and opcode < PRIVATE:
            raise Unframed(offset, f"no record starts here (opcode 0x{opcode:02x})", False)
        left = self.size - self.pos
        if opcode == Opcode.CHUNK and (length == _PLACEHOLDER or length < _CHUNK_MIN):
            # Its writer writes the header, then the data, then patches the header's lengths.
            raise Unframed(offset, "a Chunk record its writer never finished", True)
        if length > left:
            detail = f"a {opcode_name(opcode)} record of {length} bytes, {left} left in the file"
            raise Unframed(offset, detail, True)
        if length > MAX_RECORD:
            raise Unframed(offset, f"a {opcode_name(opcode)} record of {length} bytes", False)
        body = self.read(length)
        if len(body) < length:  # the file shrank while we read it
            raise Unframed(offset, f"a {opcode_name(opcode)} record cut off", True)
        return Record(offset, opcode, head, body)


# --- Chunks -------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class ChunkHead:
    start_ns: int
    end_ns: int
    uncompressed_size: int
    crc: int
    compression: str
    data: bytes  # compressed

    @property
    def span(self) -> str:
        return f"t = {seconds_text(self.start_ns)} to {seconds_text(self.end_ns)} s"


def chunk_head(body: bytes) -> ChunkHead:
    try:
        start, end, usize, crc, name_len = _CHUNK_HEAD.unpack_from(body)
        compression = body[_CHUNK_HEAD.size : _CHUNK_HEAD.size + name_len].decode()
        (size,) = struct.unpack_from("<Q", body, _CHUNK_HEAD.size + name_len)
    except (struct.error, UnicodeDecodeError):
        raise BadRecord("its header is cut short or garbled") from None
    begin = _CHUNK_HEAD.size + name_len + 8
    if begin + size > len(body):
        raise BadRecord(f"its {size} bytes of records run past its end")
    if usize > MAX_RECORD:
        raise BadRecord(f"it claims {usize} bytes uncompressed")
    return ChunkHead(start, end, usize, crc, compression, body[begin : begin + size])


def _decompress(chunk: ChunkHead) -> bytes:
    size = chunk.uncompressed_size
    if chunk.compression == "zstd":
        import zstandard

        try:
            # A size in the frame header is what zstandard allocates, max_output_size or not.
            framed = zstandard.get_frame_parameters(chunk.data).content_size
            if framed not in (size, zstandard.CONTENTSIZE_UNKNOWN):
                raise BadRecord(f"its zstd frame holds {framed} bytes, its header says {size}")
            data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=size)
        except zstandard.ZstdError as exc:
            raise BadRecord(f"zstd: {exc}") from None
    elif chunk.compression == "lz4":
        import lz4.frame

        try:
            data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=size + 1)
        except RuntimeError as exc:
            raise BadRecord(f"lz4: {exc}") from None
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise BadRecord(f"unknown compression {chunk.compression!r}")
    if len(data) != size:
        raise BadRecord(f"it decompresses to {len(data)} bytes, its header says {size}")
    if chunk.crc and crc32(data) != chunk.crc:
        raise BadRecord(f"CRC mismatch: {crc32(data):08x}, its header says {chunk.crc:08x}")
    return data


def chunk_records(chunk: ChunkHead) -> list[tuple[int, McapRecord]]:
    """The schemas, channels and messages of a chunk, in order, each with its offset in the
    chunk's records; all or none (a damaged chunk yields nothing)."""
    data = _decompress(chunk)
    out: list[tuple[int, McapRecord]] = []
    pos, n = 0, len(data)
    while pos < n:
        if pos + HEAD.size > n:
            raise BadRecord(f"a record header cut off at byte {pos} of its records")
        opcode, length = HEAD.unpack_from(data, pos)
        start, end = pos + HEAD.size, pos + HEAD.size + length
        if end > n:
            raise BadRecord(f"a {opcode_name(opcode)} record runs past its end")
        if opcode == Opcode.MESSAGE:
            out.append((pos, read_message(data, start, end)))
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
            out.append((pos, parse(opcode, data[start:end])))
        elif opcode < PRIVATE:
            raise BadRecord(f"a {opcode_name(opcode)} record inside a chunk")
        pos = end
    return out


def _plausible_chunk(block: bytes, i: int, left: int) -> bool:
    """Whether the bytes at ``block[i]`` could start a chunk record ``left`` bytes from the end
    of the file: a cheap filter before reading and decompressing a candidate."""
    fixed = HEAD.size + _CHUNK_HEAD.size
    if len(block) < i + fixed:
        return False
    _, length = HEAD.unpack_from(block, i)
    *_, usize, _, name_len = _CHUNK_HEAD.unpack_from(block, i + HEAD.size)
    if length > min(left - HEAD.size, MAX_RECORD) or usize > MAX_RECORD or name_len > 4:
        return False
    name = block[i + fixed : i + fixed + name_len]
    if name not in (b"", b"zstd", b"lz4") or len(block) < i + fixed + name_len + 8:
        return False
    (size,) = struct.unpack_from("<Q", block, i + fixed + name_len)
    return length == _CHUNK_HEAD.size + name_len + 8 + size


def next_chunk(r: Reader, start: int) -> tuple[Record, ChunkHead, list] | None:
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
                        head = chunk_head(rec.body)
                        return rec, head, chunk_records(head)
                except (Unframed, BadRecord):
                    pass
            i = block.find(_CHUNK_OPCODE, i + 1)
        pos += _SCAN_BLOCK
    return None


def open_log(path: Path) -> BinaryIO:
    try:
        return open(path, "rb")
    except FileNotFoundError:
        raise InputError(f"{path}: no such log file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not a log file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read the log: {exc.strerror or exc}") from None
