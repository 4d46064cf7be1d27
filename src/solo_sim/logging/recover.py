"""``solo-sim recover``: salvage a killed or damaged log.

Every whole chunk is kept: a damaged one is skipped and the reading goes on with the next (scanning
for the next chunk that checks where a length is damaged), it stops at the cut-off end of a killed
run, and what was kept goes into a new, indexed file with ``mcap``'s writer.
"""

import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    McapRecord,
    Message,
    Schema,
)
from zlib_ng.zlib_ng import crc32

from ..errors import InputError, SoloSimError
from .reading import (
    FOOTER_BYTES,
    HEAD,
    MAGIC,
    BadRecord,
    ChunkHead,
    Reader,
    Record,
    Unframed,
    chunk_head,
    chunk_records,
    index_entries,
    next_chunk,
    open_log,
    parse,
    read_message,
    seconds_text,
)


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
        span = f"t = {seconds_text(self.start_ns)} to {seconds_text(self.end_ns)} s"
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


def _read_summary(r: Reader) -> _Summary | None:
    """The schemas, channels and statistics of the summary a complete log ends with, where its
    footer is whole and its CRC checks; None otherwise."""
    footer_at = r.size - FOOTER_BYTES - len(MAGIC)
    if footer_at < len(MAGIC):
        return None
    r.seek(footer_at)
    tail = r.read(FOOTER_BYTES + len(MAGIC))
    if tail[FOOTER_BYTES:] != MAGIC or HEAD.unpack_from(tail) != (Opcode.FOOTER, 20):
        return None
    footer = parse(Opcode.FOOTER, tail[HEAD.size : FOOTER_BYTES])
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
                schema = parse(rec.opcode, rec.body)
                out.schemas[schema.id] = schema
            elif rec.opcode == Opcode.CHANNEL:
                channel = parse(rec.opcode, rec.body)
                out.channels[channel.id] = channel
            elif rec.opcode == Opcode.STATISTICS:
                out.message_count = parse(rec.opcode, rec.body).message_count
    except (Unframed, BadRecord):
        return None
    # The CRC covers the summary and the footer up to the CRC itself (MCAP spec).
    if footer.summary_crc and crc32(tail[: HEAD.size + 16], crc) != footer.summary_crc:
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

    def __init__(self, r: Reader, out: _Output, result: Recovery, summary: _Summary | None,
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
            except Unframed as bad:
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

    def _record(self, rec: Record) -> None:
        op = rec.opcode
        try:
            if op == Opcode.CHUNK:
                self._chunk(rec)
            elif op == Opcode.MESSAGE:
                self._message(read_message(rec.body, 0, len(rec.body)))
            elif op in (Opcode.SCHEMA, Opcode.CHANNEL):
                self._define(parse(op, rec.body))
            elif op == Opcode.METADATA:
                md = parse(op, rec.body)
                self.out.writer.add_metadata(md.name, md.metadata)
            elif op == Opcode.ATTACHMENT:
                a = parse(op, rec.body)
                self.out.writer.add_attachment(a.create_time, a.log_time, a.name, a.media_type,
                                               a.data)  # fmt: skip
            elif op == Opcode.MESSAGE_INDEX and self.open_loss is not None:
                entries = len(index_entries(rec.body)[1])
                self.open_loss.messages = (self.open_loss.messages or 0) + entries
        except BadRecord:
            if op == Opcode.CHUNK:
                self._lose_chunk(rec)
            # Any other record is one of few bytes (a definition, an index, metadata): a damaged
            # one costs its messages or nothing, as the counts say.

    def _chunk(self, rec: Record) -> None:
        head = chunk_head(rec.body)
        try:
            records = chunk_records(head)
        except BadRecord:
            self._lose_chunk(rec, head)
            return
        self._write_chunk(records)

    def _lose_chunk(self, rec: Record, head: ChunkHead | None = None) -> None:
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

    def _resync(self, bad: Unframed, last: int) -> int | None:
        """Go on after ``bad`` from the next chunk that checks; its offset, None if there is
        none. The damage may be in the record before, whose length led here: the scan starts
        there."""
        losses = self.result.losses
        lost_last = bool(losses) and losses[-1].offset == last
        scan_from = last + 1 if last else len(MAGIC)
        found = next_chunk(self.r, scan_from)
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
    with open_log(path) as f:
        r = Reader(f, path)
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
