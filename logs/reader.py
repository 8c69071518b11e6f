"""Reading a log back, chunk by chunk, including one cut short by a crash.

`LogStream` hands over the messages of the topics asked for one chunk at a
time, in the order they are in the file, so a reader holds one chunk
(about a megabyte) whatever the file's size. A complete file is read through
its index; a file without a summary (the writer was killed) record by record
up to the point where it breaks off. A damaged chunk in either is skipped
and the rest read. What was lost is reported in `problem` and `lost`, not
raised. `read_log` gathers a whole (small) log into memory on top of it.
"""

from __future__ import annotations

import copy
import io
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import orjson
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Header, Metadata
from zstandard import ZstdError

from logs.chunks import (
    MESSAGE_HEAD,
    OP_CHANNEL,
    OP_CHUNK,
    OP_MESSAGE,
    ChunkError,
    channel_topic,
    chunk_head,
    chunk_records,
    record_table,
)

MAGIC = b"\x89MCAP0\r\n"
_OP_HEADER, _OP_FOOTER, _OP_MESSAGE_INDEX, _OP_ATTACHMENT, _OP_METADATA = (
    0x01,
    0x02,
    0x07,
    0x09,
    0x0C,
)
_RECORD = struct.Struct("<BQ")


class LogError(ValueError):
    """A file that is not a log we can read."""


@dataclass(frozen=True)
class LostChunk:
    """A damaged chunk that was skipped: its log-time span, and the log times
    of the messages it held by topic, from the file's message index (which
    lies outside the chunk's compressed data); None where the file has no
    index (it was cut short) or the index is damaged too."""

    start_ns: int
    end_ns: int
    held: dict[str, list[int]] | None = None


# what a damaged file can raise from inside the mcap library while it is read
_BROKEN = (McapError, ValueError, EOFError, OSError, AssertionError, struct.error, ZstdError)


@dataclass
class Messages:
    """One chunk's messages of one topic, in file order: their log times and
    their payloads (JSON, undecoded)."""

    times: list[int]
    data: list[bytes]


class LogStream:
    """A log opened for reading front to back. `metadata`, `library` and the
    attachments' names are known on opening when the file has its summary,
    and as they are met otherwise; `complete`, `problem`, `lost` and `counts`
    are final once `chunks` has been read to the end."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            self._file = open(self.path, "rb")
        except FileNotFoundError:
            raise LogError(f"{self.path}: no such log file") from None
        except IsADirectoryError:
            raise LogError(f"{self.path}: is a folder, expected an .mcap log") from None
        if self._file.read(len(MAGIC)) != MAGIC:
            self._file.close()
            raise LogError(
                f"{self.path}: not an MCAP file (it does not start with the MCAP magic bytes)"
            )
        self.size = os.fstat(self._file.fileno()).st_size
        self.position = len(MAGIC)  # how far the reading has got, for progress
        self.chunk_offset = 0  # where the chunk last handed over starts
        self.metadata: dict[str, dict] = {}
        self.attachment_names: list[str] = []
        self.library = ""
        self.complete = True
        self.counts: dict[str, int] = {}  # messages read, by topic (all topics)
        self.lost: list[tuple[int, int]] = []  # log-time spans of skipped chunks
        self.lost_chunks: list[LostChunk] = []  # the same chunks, with what they held
        self.origin_ns: int | None = None  # the log's first log time: spans are said from it
        self._skipped: list[tuple[int, int]] = []
        self._problems: list[str] = []
        self._not_json = ""
        self._channels: dict[int, str] = {}
        self._attached: dict[str, bytes] = {}  # a file without a summary: as met
        self._summary = None
        self._reader = None
        try:
            self._file.seek(0)  # the library checks the magic bytes itself
            self._reader = make_reader(self._file)
            summary = self._reader.get_summary()
        except _BROKEN:
            summary = None
        if summary is not None and summary.chunk_indexes:
            self._summary = summary
            stats = summary.statistics
            self.origin_ns = (
                stats.message_start_time
                if stats is not None and stats.message_count
                else min(c.message_start_time for c in summary.chunk_indexes)
            )
            self._channels = {cid: c.topic for cid, c in summary.channels.items()}
            try:
                self.library = self._reader.get_header().library
            except _BROKEN:
                self.library = ""  # unknown: read it as ours rather than refuse it
            try:
                self.metadata = {m.name: dict(m.metadata) for m in self._reader.iter_metadata()}
                self.attachment_names = [a.name for a in summary.attachment_indexes]
            except _BROKEN as exc:
                self._problems.append(
                    f"its metadata or attachments are damaged ({type(exc).__name__}: {exc})"
                )
        else:
            self.complete = False
            self._peek_header()
        if self.library and not self.library.startswith("hil"):
            self._file.close()
            raise LogError(f"{self.path}: an MCAP file written by '{self.library}', not by hil")

    # -- what the reading found ------------------------------------------------------------
    @property
    def problem(self) -> str:
        """What was lost, said once (final after the last chunk)."""
        problems = list(self._problems)
        if self._skipped:
            n = len(self._skipped)
            spans = ", ".join(self.span(a, b) for a, b in self._skipped[:5])
            problems.append(
                f"{n} damaged chunk{'s' if n > 1 else ''} skipped (at {spans}"
                f"{', ...' if n > 5 else ''} of the log): their messages are lost,"
                f" the rest was read"
            )
        if self._not_json:
            problems.append(self._not_json)
        return "; ".join(problems)

    def lost_between(self, first_ns: int, last_ns: int, topics: set[str] | None = None) -> bool:
        """Whether a damaged chunk held messages logged in [first_ns, last_ns]
        (of `topics`, where the file's index says what the chunk held)."""
        return lost_between(self.lost_chunks, self.lost, first_ns, last_ns, topics)

    def span(self, start_ns: int, end_ns: int) -> str:
        """A log-time span in seconds from the log's first message."""
        return log_span(start_ns, end_ns, self.origin_ns)

    def attachments(self) -> dict[str, bytes]:
        """The attachments, read now (they are only indexed on opening)."""
        if self._summary is not None:
            try:
                with open(self.path, "rb") as f:
                    return {a.name: a.data for a in make_reader(f).iter_attachments()}
            except _BROKEN as exc:
                self._problems.append(
                    f"its metadata or attachments are damaged ({type(exc).__name__}: {exc})"
                )
                return {}
        return dict(self._attached)

    def decode(self, topic: str, messages: Messages) -> list[dict]:
        """A chunk's messages of one topic as dicts; one that is not JSON is
        dropped and said in `problem`."""
        return self.decode_timed(topic, messages)[1]

    def decode_timed(self, topic: str, messages: Messages) -> tuple[list[int], list[dict]]:
        """As `decode`, with the log times of the messages kept."""
        try:
            return messages.times, orjson.loads(b"[" + b",".join(messages.data) + b"]")
        except orjson.JSONDecodeError:
            times, payloads = [], []
            for t, data in zip(messages.times, messages.data):
                try:
                    payloads.append(orjson.loads(data))
                    times.append(t)
                except orjson.JSONDecodeError:
                    self._not_json = self._not_json or f"a message on {topic} is not JSON"
            return times, payloads

    # -- reading ---------------------------------------------------------------------------
    def chunks(
        self, topics: set[str] | None = None, between: tuple[int, int] | None = None
    ) -> Iterator[dict[str, Messages]]:
        """Each chunk's messages of `topics` (None: all), by topic, front to
        back; once. Chunks that yield none of them are not handed over.
        `between`: only the chunks that start at these file offsets or between
        them (chunk_offset of earlier readings), to read one part again."""
        try:
            source = self._indexed(between) if self._summary is not None else self._records(between)
            for table in source:
                found = self._messages(table, topics)
                if found:
                    yield found
        finally:
            self._file.close()

    def again(self, between: tuple[int, int], topics: set[str]) -> Iterator[dict[str, Messages]]:
        """Chunks of an earlier reading read again (the chunks starting at
        offsets `between`, as chunk_offset gave them), with the channels that
        reading met; what it finds is not added to this stream's counts."""
        other = copy.copy(self)
        other._file = open(self.path, "rb")
        other.counts, other.lost, other._skipped, other._problems = {}, [], [], []
        other._channels = dict(self._channels)
        return other.chunks(topics, between)

    def _indexed(self, between: tuple[int, int] | None):
        """A complete file's chunks, through its index: a damaged chunk is
        skipped and reading goes on with the next, so one bad sector costs
        one chunk, not the rest of the log."""
        first, last = between or (0, self.size)
        for index in sorted(self._summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            if not first <= index.chunk_start_offset <= last:
                continue
            self.chunk_offset = index.chunk_start_offset
            self._file.seek(index.chunk_start_offset)
            record = self._file.read(index.chunk_length)
            self.position = index.chunk_start_offset + index.chunk_length
            table = self._table(record[9:]) if record[:1] == bytes([OP_CHUNK]) else None
            if table is None:
                self._skip(index.message_start_time, index.message_end_time, self._held(index))
            else:
                yield table

    def _records(self, between: tuple[int, int] | None):
        """Record by record, for a file with no summary (cut short by a crash):
        a damaged chunk is skipped as in _indexed; a record that runs past the
        end of the file ends the reading there."""
        f = self._file
        first, last = between or (len(MAGIC), self.size)
        f.seek(first)
        while f.tell() <= last:
            self.chunk_offset = f.tell()
            head = f.read(_RECORD.size)
            if len(head) < _RECORD.size:
                break
            op, length = _RECORD.unpack(head)
            if length > self.size - f.tell():
                break  # it stops in the middle of a record
            content = f.read(length)
            self.position = f.tell()
            if op == OP_CHUNK:
                table = self._table(content)
                if table is None:
                    try:
                        c = chunk_head(content)
                        self._skip(c.start_ns, c.end_ns)
                    except ChunkError:
                        self._skip(0, 0)
                else:
                    times = table.log_time[table.op == OP_MESSAGE]
                    if self.origin_ns is None and len(times):
                        self.origin_ns = int(times.min())
                    yield table
            elif op in (OP_CHANNEL, OP_MESSAGE, _OP_HEADER, _OP_METADATA, _OP_ATTACHMENT):
                try:
                    table = self._loose(op, content)
                except _BROKEN as exc:
                    self._problems.append(
                        f"the file breaks off ({type(exc).__name__}: {exc});"
                        f" read everything before it"
                    )
                    return
                if table is not None:
                    yield table
            elif op == _OP_FOOTER:
                self.complete = True
                break
        if not self.complete and not self._problems:
            self._problems.append(
                "the file ends without its summary (the run was cut short,"
                " or the file was not copied whole)"
            )

    def _peek_header(self) -> None:
        """The library that wrote a file without a summary, from its Header."""
        self._file.seek(len(MAGIC))
        head = self._file.read(_RECORD.size)
        if len(head) == _RECORD.size and head[0] == _OP_HEADER:
            op, length = _RECORD.unpack(head)
            try:
                self.library = Header.read(
                    ReadDataStream(io.BytesIO(self._file.read(length)))
                ).library
            except _BROKEN:
                self.library = ""

    def _loose(self, op: int, content: bytes):
        """A record outside a chunk: taken in, or a one-message table."""
        stream = ReadDataStream(io.BytesIO(content))
        if op == OP_CHANNEL:
            c = Channel.read(stream)
            self._channels[c.id] = c.topic
        elif op == _OP_HEADER:
            self.library = Header.read(stream).library
        elif op == _OP_METADATA:
            m = Metadata.read(stream)
            self.metadata[m.name] = dict(m.metadata)
        elif op == _OP_ATTACHMENT:
            a = Attachment.read(stream)
            self._attached[a.name] = a.data
            self.attachment_names.append(a.name)
        elif op == OP_MESSAGE:
            return record_table(_RECORD.pack(op, len(content)) + content)
        return None

    def _table(self, chunk: bytes):
        try:
            return record_table(chunk_records(chunk_head(chunk)))
        except ChunkError:
            return None

    def _skip(self, start_ns: int, end_ns: int, held: dict[str, list[int]] | None = None) -> None:
        if start_ns > end_ns:  # a damaged chunk header (a file without an index)
            start_ns = end_ns = 0
        if start_ns and (self.origin_ns is None or start_ns < self.origin_ns):
            self.origin_ns = start_ns
        self._skipped.append((start_ns, end_ns))
        self.lost.append((start_ns, end_ns))
        self.lost_chunks.append(LostChunk(start_ns, end_ns, held))

    def _held(self, index) -> dict[str, list[int]] | None:
        """The log times of a chunk's messages by topic, from its MessageIndex
        records (written after the chunk, outside its compressed data)."""
        held: dict[str, list[int]] = {}
        try:
            for cid, offset in index.message_index_offsets.items():
                self._file.seek(offset)
                head = self._file.read(_RECORD.size + 6)
                op, length = _RECORD.unpack(head[: _RECORD.size])
                channel, size = struct.unpack("<HI", head[_RECORD.size :])
                if op != _OP_MESSAGE_INDEX or channel != cid or size % 16 or size > length:
                    return None
                pairs = np.frombuffer(self._file.read(size), "<u8")
                if len(pairs) * 8 != size:
                    return None
                held[self._channels.get(cid, f"channel {cid}")] = pairs[0::2].astype(int).tolist()
        except (struct.error, ValueError, OSError):
            return None
        return held

    def _messages(self, table, topics: set[str] | None) -> dict[str, Messages]:
        for i in (table.op == OP_CHANNEL).nonzero()[0]:  # channels defined in the chunk
            cid, topic = channel_topic(table.contents(int(i)))
            self._channels[cid] = topic
        is_message = table.op == OP_MESSAGE
        found: dict[str, Messages] = {}
        channels = table.channel[is_message]
        for cid in set(channels.tolist()):
            topic = self._channels.get(cid)
            if topic is None:
                continue
            picked = is_message & (table.channel == cid)
            count = int(picked.sum())
            self.counts[topic] = self.counts.get(topic, 0) + count
            if topics is not None and topic not in topics:
                continue
            data = table.data
            at = (table.start[picked] + MESSAGE_HEAD).tolist()
            ends = (table.start[picked] + table.size[picked]).tolist()
            found[topic] = Messages(
                table.log_time[picked].tolist(), [data[a:b] for a, b in zip(at, ends)]
            )
        return found


@dataclass
class LogContents:
    """A whole log in memory: every message by topic (for small logs and tests)."""

    path: Path
    messages: dict[str, list[tuple[int, dict]]] = field(
        default_factory=dict
    )  # topic -> (t_ns, payload)
    metadata: dict[str, dict] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    library: str = ""
    complete: bool = True
    problem: str = ""  # why reading stopped early, if it did
    lost: list[tuple[int, int]] = field(default_factory=list)  # log-time spans of skipped chunks
    lost_chunks: list[LostChunk] = field(default_factory=list)
    origin_ns: int | None = None

    def lost_between(self, first_ns: int, last_ns: int, topics: set[str] | None = None) -> bool:
        return lost_between(self.lost_chunks, self.lost, first_ns, last_ns, topics)

    def span(self, start_ns: int, end_ns: int) -> str:
        return log_span(start_ns, end_ns, self.origin_ns)

    def topic(self, name: str) -> list[dict]:
        return [p for _, p in self.messages.get(name, [])]


def read_log(path: str | Path) -> LogContents:
    """Every message of a log, in memory."""
    stream = LogStream(path)
    out = LogContents(stream.path, library=stream.library)
    for found in stream.chunks():
        for topic, messages in found.items():
            out.messages.setdefault(topic, []).extend(zip(*stream.decode_timed(topic, messages)))
    out.attachments = stream.attachments()
    out.metadata, out.library, out.complete = stream.metadata, stream.library, stream.complete
    out.problem, out.lost = stream.problem, stream.lost
    out.lost_chunks, out.origin_ns = stream.lost_chunks, stream.origin_ns
    return out


def lost_between(
    chunks: list[LostChunk],
    spans: list[tuple[int, int]],
    first_ns: int,
    last_ns: int,
    topics: set[str] | None,
) -> bool:
    """Whether a damaged chunk held messages logged in [first_ns, last_ns]: of
    `topics` by the times its index gives, or by its span where the index
    says nothing (or `spans` alone, given by hand)."""
    if not chunks:
        return any(a <= last_ns and b >= first_ns for a, b in spans)
    for c in chunks:
        if not (c.start_ns <= last_ns and c.end_ns >= first_ns):
            continue
        if c.held is None or topics is None:
            return True
        if any(first_ns <= t <= last_ns for topic in topics for t in c.held.get(topic, ())):
            return True
    return False


def log_span(start_ns: int, end_ns: int, origin_ns: int | None) -> str:
    """A log-time span as seconds from the log's first message ("12.10-14.00
    s"): log times are the wall clock or a simulated run's robot clock
    (docs/logs.md), so a time of day would mislead; a span whose times are
    not known (a chunk whose own header is damaged) says so."""
    if start_ns == end_ns == 0:
        return "an unknown time"
    origin = start_ns if origin_ns is None else origin_ns
    return f"{(start_ns - origin) / 1e9:.2f}-{(end_ns - origin) / 1e9:.2f} s"
