"""Rebuild a valid, indexed MCAP from a file whose writer died (SIGKILL, power cut, full disk).

Such a file has no summary, no footer and usually a half-written last chunk, so a seeking reader
refuses it. We scan the records front to back ourselves (length-prefixed, so a short tail is
detected exactly), keep every complete record, break up every complete chunk whose CRC checks,
and write everything again through a fresh mcap Writer, which adds the index and summary.
"""

from __future__ import annotations

import struct
from collections import Counter
from dataclasses import asdict, dataclass, field
from io import BytesIO
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk
from mcap.writer import Writer

from hexpipe.errors import HexpipeError

MCAP_MAGIC = b"\x89MCAP0\r\n"
_RECORD_PREFIX = struct.Struct("<BQ")


@dataclass
class RecoverStats:
    """What `recover` got back (counts) and what it had to drop."""

    source: str
    output: str
    source_bytes: int
    was_complete: bool  # the source already had a footer (nothing was lost)
    chunks_recovered: int = 0
    chunks_corrupt: int = 0  # complete records whose CRC or decompression failed
    messages_recovered: int = 0
    metadata_recovered: int = 0
    attachments_recovered: int = 0
    bytes_dropped: int = 0  # the incomplete tail (a chunk the writer never finished)
    messages_per_topic: dict[str, int] = field(default_factory=dict)
    log_time_range_ns: tuple[int, int] | None = None
    method: str = "chunk scan"  # which reading was written: "index" or "chunk scan"
    messages_expected: int | None = None  # the source summary's message count, if readable

    def to_dict(self) -> dict:
        return asdict(self)

    def state_sentence(self) -> str:
        """'was already complete' only when nothing was damaged or missing."""
        if self.was_complete:
            return "was already complete"
        problems = []
        if self.chunks_corrupt:
            problems.append(f"{self.chunks_corrupt} corrupt chunk(s)")
        if self.bytes_dropped:
            problems.append(f"{self.bytes_dropped} unreadable trailing bytes")
        if self.messages_expected is not None and self.messages_recovered < self.messages_expected:
            problems.append(f"{self.messages_expected - self.messages_recovered} of "
                            f"{self.messages_expected} messages lost")
        return (f"was damaged ({', '.join(problems) or 'incomplete'}; read via {self.method})")


def _scan_records(data: bytes, start: int):
    """Yield (opcode, body, end_offset) for each complete record; stop at a short tail."""
    pos = start
    while pos + _RECORD_PREFIX.size <= len(data):
        opcode, length = _RECORD_PREFIX.unpack_from(data, pos)
        body_start = pos + _RECORD_PREFIX.size
        if body_start + length > len(data):
            return
        yield opcode, data[body_start:body_start + length], body_start + length
        pos = body_start + length


def _parse(record_type, body: bytes):
    stream = ReadDataStream(BytesIO(body))
    if record_type is Message:
        return Message.read(stream, len(body))
    return record_type.read(stream)


_PARSERS = {Opcode.HEADER: Header, Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel,
            Opcode.MESSAGE: Message, Opcode.CHUNK: Chunk, Opcode.METADATA: Metadata,
            Opcode.ATTACHMENT: Attachment}


class _Rewriter:
    """Writes recovered records to a new file, renumbering schemas and channels."""

    def __init__(self, writer: Writer, stats: RecoverStats) -> None:
        self.writer = writer
        self.stats = stats
        self.schema_ids: dict[int, int] = {0: 0}
        self.channel_ids: dict[int, int] = {}
        self.topics: dict[int, str] = {}
        self.pending_channels: dict[int, Channel] = {}
        self.counts: Counter[str] = Counter()
        self.t_min: int | None = None
        self.t_max: int | None = None

    def add(self, record) -> None:
        if isinstance(record, Schema):
            if record.id not in self.schema_ids:
                self.schema_ids[record.id] = self.writer.register_schema(
                    record.name, record.encoding, record.data)
        elif isinstance(record, Channel):
            if record.id not in self.channel_ids:
                self.pending_channels[record.id] = record
        elif isinstance(record, Message):
            self._message(record)
        elif isinstance(record, Metadata):
            self.writer.add_metadata(record.name, record.metadata)
            self.stats.metadata_recovered += 1
        elif isinstance(record, Attachment):
            self.writer.add_attachment(record.create_time, record.log_time, record.name,
                                       record.media_type, record.data)
            self.stats.attachments_recovered += 1

    def _channel(self, old_id: int) -> int | None:
        new_id = self.channel_ids.get(old_id)
        if new_id is not None:
            return new_id
        channel = self.pending_channels.get(old_id)
        if channel is None or channel.schema_id not in self.schema_ids:
            return None  # its Channel/Schema record was in a lost chunk: undecodable
        new_id = self.writer.register_channel(channel.topic, channel.message_encoding,
                                              self.schema_ids[channel.schema_id],
                                              dict(channel.metadata))
        self.channel_ids[old_id] = new_id
        self.topics[old_id] = channel.topic
        return new_id

    def _message(self, message: Message) -> None:
        channel = self._channel(message.channel_id)
        if channel is None:
            return
        self.writer.add_message(channel_id=channel, log_time=message.log_time,
                                data=message.data, publish_time=message.publish_time,
                                sequence=message.sequence)
        self.counts[self.topics[message.channel_id]] += 1
        self.t_min = message.log_time if self.t_min is None else min(self.t_min, message.log_time)
        self.t_max = message.log_time if self.t_max is None else max(self.t_max, message.log_time)


def _scan(data: bytes, stats: RecoverStats) -> tuple[list, Header | None, bool, int]:
    """Front-to-back record scan: (records, header, footer seen, end of the good part)."""
    records: list = []
    good_end = len(MCAP_MAGIC)
    header: Header | None = None
    footer = False
    for opcode, body, end in _scan_records(data, len(MCAP_MAGIC)):
        good_end = end
        if opcode == Opcode.FOOTER:
            good_end = len(data)  # the trailing magic follows: the file was complete
            footer = True
            break
        record_type = _PARSERS.get(opcode)
        if record_type is None:
            continue  # indexes, statistics, ...: the new writer makes its own
        try:
            record = _parse(record_type, body)
        except Exception:  # noqa: BLE001, S112 - a record that does not parse is corrupt: skip
            continue
        if isinstance(record, Header):
            header = record
        elif isinstance(record, Chunk):
            try:
                records.extend(breakup_chunk(record, validate_crc=True))
                stats.chunks_recovered += 1
            except Exception:  # noqa: BLE001 - bad CRC / truncated compression: drop chunk
                stats.chunks_corrupt += 1
        else:
            records.append(record)
    return records, header, footer, good_end


def _from_index(data: bytes, summary, stats: RecoverStats) -> list:
    """Every record the summary's indexes reach (chunks through the chunk index, whose
    offsets do not depend on the chunks' own length fields)."""
    from hexpipe.logs.integrity import chunk_records, read_chunk_at

    records: list = list(summary.schemas.values()) + list(summary.channels.values())
    for ci in summary.chunk_indexes:
        try:
            records.extend(chunk_records(read_chunk_at(data, ci.chunk_start_offset,
                                                       ci.chunk_length)))
            stats.chunks_recovered += 1
        except Exception:  # noqa: BLE001 - see integrity.chunk_records
            stats.chunks_corrupt += 1
    for index, kind in [(mi, Metadata) for mi in summary.metadata_indexes] + \
            [(ai, Attachment) for ai in summary.attachment_indexes]:
        offset = index.offset
        try:
            opcode, length = _RECORD_PREFIX.unpack_from(data, offset)
            body = data[offset + _RECORD_PREFIX.size:offset + _RECORD_PREFIX.size + length]
            records.append(_parse(kind, body))
        except Exception:  # noqa: BLE001, S112 - a damaged metadata record: skip it
            continue
    return records


def _messages(records: list) -> int:
    return sum(isinstance(r, Message) for r in records)


def recover(broken: str | Path, fixed: str | Path) -> RecoverStats:
    """Copy every complete record and chunk of `broken` into a valid, indexed MCAP `fixed`.

    Two readings: the summary's indexes (when the footer and summary are intact) and a
    front-to-back chunk scan (when they are not, or when the index misses something); the one
    that recovers more messages is written. A file is called complete only when both agree
    that nothing is damaged or missing. The output is written to a temporary name and renamed.
    Returns counts of what came back; raises HexpipeError when `broken` is no MCAP at all.
    """
    from hexpipe.atomic import atomic_output
    from hexpipe.errors import DamagedData
    from hexpipe.logs.integrity import read_summary

    broken, fixed = Path(broken), Path(fixed)
    if not broken.is_file():
        raise HexpipeError(f"{broken} does not exist or is not a file; give the broken .mcap")
    if fixed.resolve() == broken.resolve():
        raise HexpipeError(f"--out {fixed} is the input file; write the recovered copy elsewhere")
    data = broken.read_bytes()
    if not data:
        raise HexpipeError(f"{broken} is empty (0 bytes): the recorder wrote nothing to recover")
    if not data.startswith(MCAP_MAGIC):
        raise HexpipeError(f"{broken} is not an MCAP file (its first bytes are {data[:8]!r})")
    scan_stats = RecoverStats(source=str(broken), output=str(fixed), source_bytes=len(data),
                              was_complete=False)
    records, header, footer, good_end = _scan(data, scan_stats)
    scan_stats.bytes_dropped = len(data) - good_end
    if header is None and not records:
        raise DamagedData(f"{broken} holds no MCAP records ({len(data)} bytes: only the magic "
                          "and no header); there is nothing to recover")
    stats, method = scan_stats, "chunk scan"
    summary = read_summary(data)
    index_stats = None
    if summary is not None:
        index_stats = RecoverStats(source=str(broken), output=str(fixed),
                                   source_bytes=len(data), was_complete=False)
        index_records = _from_index(data, summary, index_stats)
        if _messages(index_records) >= _messages(records):
            records, stats, method = index_records, index_stats, "index"
            stats.bytes_dropped = scan_stats.bytes_dropped
    expected = summary.statistics.message_count if summary is not None and \
        summary.statistics is not None else None
    stats.method = method
    stats.was_complete = bool(
        footer and index_stats is not None and scan_stats.bytes_dropped == 0
        and scan_stats.chunks_corrupt == 0 and index_stats.chunks_corrupt == 0
        and scan_stats.chunks_recovered == index_stats.chunks_recovered
        and (expected is None or _messages(records) == expected))
    stats.messages_expected = expected

    fixed.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(fixed) as tmp, open(tmp, "wb") as out:
        writer = Writer(out)
        library = (header.library if header else "") + " (recovered by hexpipe)"
        writer.start(profile=header.profile if header else "", library=library.strip())
        rewriter = _Rewriter(writer, stats)
        for record in records:
            rewriter.add(record)
        writer.add_metadata("hexpipe.recovery", {
            "source": broken.name, "source_bytes": str(len(data)), "method": method,
            "bytes_dropped": str(stats.bytes_dropped),
            "chunks_recovered": str(stats.chunks_recovered),
            "chunks_corrupt": str(stats.chunks_corrupt)})
        writer.finish()
    stats.messages_per_topic = dict(rewriter.counts)
    stats.messages_recovered = sum(rewriter.counts.values())
    if rewriter.t_min is not None:
        stats.log_time_range_ns = (rewriter.t_min, rewriter.t_max)
    return stats
