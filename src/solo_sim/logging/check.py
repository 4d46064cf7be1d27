"""``solo-sim check``: validate a log as strictly as the Foxglove app and the ``mcap`` tools would.

Magic at both ends and nothing after the end one; every record whole; every chunk's CRC, the data
section's and the summary's; every message decoded with its channel's schema; per-channel log
times never going back; the statistics, chunk, message and metadata indexes and summary offsets
agreeing with what the file holds.
"""

import struct
from collections import Counter, defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    ChunkIndex,
    Footer,
    Message,
    Schema,
    Statistics,
    SummaryOffset,
)
from zlib_ng.zlib_ng import crc32

from .reading import (
    MAGIC,
    PRIVATE,
    BadRecord,
    Reader,
    Record,
    Unframed,
    chunk_head,
    chunk_records,
    index_entries,
    next_chunk,
    opcode_name,
    open_log,
    parse,
    parse_counted,
    read_message,
)

MAX_PROBLEMS = 20  # a damaged log can have a problem per message: the rest are counted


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

    def __init__(self, r: Reader, rep: CheckReport) -> None:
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
        self.summary: list[Record] = []
        self.summary_channels: dict[int, Channel] = {}  # for the topics of undefined channels
        self.crc = crc32(MAGIC)
        self.data_end: int | None = None  # where the summary section starts

    # The stream.

    def run(self) -> None:
        last = 0  # the last whole record's offset (0: the magic)
        while True:
            try:
                rec = self.r.next()
            except Unframed as bad:
                self._unframed(bad, last + 1 if last else len(MAGIC))
                return
            if rec is None:
                self.rep.add(f"truncated: the file ends at byte {self.r.pos} with no footer "
                             "(a killed run? try solo-sim recover)")  # fmt: skip
                return
            if not last and rec.opcode != Opcode.HEADER:
                self.rep.add(f"the first record is a {opcode_name(rec.opcode)}, not a Header")
            if rec.opcode == Opcode.FOOTER:
                self._footer(rec)
                return
            try:
                self._record(rec)
            except BadRecord as exc:
                self.rep.add(f"byte {rec.offset}: {exc}")
            last = rec.offset

    def _unframed(self, bad: Unframed, scan_from: int) -> None:
        found = next_chunk(self.r, scan_from)
        if found is not None:
            self.rep.add(f"damaged at byte {bad.offset}: {bad.detail}; whole chunks follow from "
                         f"byte {found[0].offset} (try solo-sim recover)")  # fmt: skip
        elif bad.cut:
            self.rep.add(f"truncated at byte {bad.offset}: {bad.detail} "
                         "(a killed run? try solo-sim recover)")  # fmt: skip
        else:
            self.rep.add(f"damaged at byte {bad.offset}: {bad.detail} (try solo-sim recover)")

    def _record(self, rec: Record) -> None:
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

    def _data(self, rec: Record) -> None:
        op = rec.opcode
        if op == Opcode.CHUNK:
            self._chunk(rec)
        elif op == Opcode.MESSAGE:
            self._message(read_message(rec.body, 0, len(rec.body)))
        elif op == Opcode.SCHEMA:
            self._schema(parse(op, rec.body))
        elif op == Opcode.CHANNEL:
            self._channel(parse(op, rec.body))
        elif op == Opcode.MESSAGE_INDEX:
            self._message_index(rec)
        elif op == Opcode.METADATA:
            self.metadata[rec.offset] = (rec.end - rec.offset, parse(op, rec.body).name)
        elif op == Opcode.ATTACHMENT:
            self._attachment(rec)
        elif op == Opcode.HEADER and rec.offset == len(MAGIC):
            parse(op, rec.body)
        elif op < PRIVATE:
            self.rep.add(f"byte {rec.offset}: a {opcode_name(op)} record in the data section")

    def _chunk(self, rec: Record) -> None:
        try:
            head = chunk_head(rec.body)
        except BadRecord as exc:
            # Its message indexes follow: they are no problem of their own.
            self.last_chunk = _SeenChunk((), "")
            raise BadRecord(f"Chunk record: {exc}") from None
        fields = (rec.end - rec.offset, head.start_ns, head.end_ns, head.compression,
                  len(head.data), head.uncompressed_size)  # fmt: skip
        self.last_chunk = self.chunks[rec.offset] = _SeenChunk(fields, head.span)
        self.entries = None
        try:
            records = chunk_records(head)
        except BadRecord as exc:
            raise BadRecord(f"the chunk of {head.span}: {exc}") from None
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

    def _message_index(self, rec: Record) -> None:
        cid, entries = index_entries(rec.body)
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

    def _attachment(self, rec: Record) -> None:
        att, used = parse_counted(rec.opcode, rec.body)
        # The CRC, the last field, covers the fields before it; mcap's reader skips it.
        (crc,) = struct.unpack_from("<I", rec.body, used - 4)
        if crc and crc32(rec.body[: used - 4]) != crc:
            self.rep.add(f"byte {rec.offset}: attachment {att.name!r}: CRC mismatch")
        self.attachments[rec.offset] = (rec.end - rec.offset, att.log_time, att.create_time,
                                        len(att.data), att.name, att.media_type)  # fmt: skip

    def _data_end(self, rec: Record) -> None:
        end = parse(rec.opcode, rec.body)
        if end.data_section_crc and end.data_section_crc != self.crc:
            self.rep.add(f"data section CRC mismatch: {self.crc:08x}, DataEnd says "
                         f"{end.data_section_crc:08x}")  # fmt: skip
        self.data_end = rec.end

    # The end of the file, and the summary against the data.

    def _footer(self, rec: Record) -> None:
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
            self._summary(parse(rec.opcode, rec.body), rec)
        except BadRecord as exc:
            self.rep.add(f"the summary: {exc}")

    def _summary(self, footer: Footer, rec: Record) -> None:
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
                self.rep.add(
                    f"byte {x.offset}: a {opcode_name(x.opcode)} record in the summary section"
                )
            else:
                parsed[x.opcode].append(parse(x.opcode, x.body))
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
                what = opcode_name(so.group_opcode)
                self.rep.add(f"the summary offset of the {what} group does not point at it")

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
    with open_log(path) as f:
        r = Reader(f, Path(path))
        if r.read(len(MAGIC)) != MAGIC:
            rep.add("not an MCAP file (no magic at the start)")
            return rep
        checker = _Checker(r, rep)
        checker.run()
        checker.finish()
    return rep
