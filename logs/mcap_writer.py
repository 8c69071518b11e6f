"""An MCAP writer with a cheap message path.

The mcap library's Writer builds a record object and makes a dozen Python
calls per message, which was most of what recording cost the bench's loop.
Here a message is one struct.pack onto the open chunk and two list appends
for its index. A closed chunk is compressed and written by one background
thread (zstd and file writes release the GIL, so the loop goes on meanwhile);
that thread does every write to the file, in submission order. Chunks, their
message indexes and the summary are laid out as the library lays them out,
and every record other than messages and message indexes is built by the
library's record classes, so any MCAP reader reads the file. Schemas and
channels go into the data section right after the header, so a file cut
short still names its channels before its first chunk.
"""

from __future__ import annotations

import struct
import zlib
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from typing import BinaryIO

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
# opcode, record length, channel id, sequence, log time, publish time
_MESSAGE = struct.Struct("<BQHIQQ")
_MESSAGE_FIXED = _MESSAGE.size - 9  # the content bytes before the payload
_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, length, channel id, bytes of entries
MAX_QUEUED = 4  # closed chunks waiting for the writer thread


def _encoded(record: McapRecord) -> bytes:
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


class McapWriter:
    """Chunked, zstd-compressed, indexed MCAP, as the library's Writer lays it out."""

    def __init__(
        self,
        stream: BinaryIO,
        chunk_size: int = 1024 * 1024,
        zstd_level: int = 3,
        profile: str = "",
        library: str = "",
    ) -> None:
        self.stream = stream
        self.chunk_size = chunk_size
        self.compressor = zstandard.ZstdCompressor(level=zstd_level)
        self.schemas: list[Schema] = []
        self.channels: list[Channel] = []
        self.chunk = bytearray()
        self.index: dict[int, list[int]] = {}  # channel id -> log time, offset, log time, ...
        # written by the writer thread only
        self.chunk_indexes: list[ChunkIndex] = []
        self.attachment_indexes: list[AttachmentIndex] = []
        self.metadata_indexes: list[MetadataIndex] = []
        self.counts: dict[int, int] = {}
        self.start_time: int | None = None
        self.end_time = 0
        self.sequence = 0
        self._thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="mcap-writer")
        self._jobs: deque[Future] = deque()
        self.stream.write(MAGIC)
        self._put(Header(profile=profile, library=library))

    # -- the writer thread -----------------------------------------------------------
    def _submit(self, job, *args) -> None:
        """Run job(*args) on the writer thread, after every job before it. A job
        that failed (disk full, ...) raises here, in the caller's thread."""
        jobs = self._jobs
        while jobs and (jobs[0].done() or len(jobs) >= MAX_QUEUED):
            jobs.popleft().result()
        jobs.append(self._thread.submit(job, *args))

    def _wait(self) -> None:
        while self._jobs:
            self._jobs.popleft().result()

    def _put(self, record: McapRecord) -> None:
        self._submit(self.stream.write, _encoded(record))

    # -- records -----------------------------------------------------------------------
    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self.schemas) + 1, name=name, encoding=encoding, data=data)
        self.schemas.append(schema)
        self._put(schema)
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        channel = Channel(
            id=len(self.channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata={},
        )
        self.channels.append(channel)
        self.index[channel.id] = []
        self.counts[channel.id] = 0
        self._put(channel)
        return channel.id

    def add_message(self, channel_id: int, data: bytes, log_time: int) -> None:
        """One message (publish time = log time), onto the open chunk."""
        chunk = self.chunk
        entries = self.index[channel_id]
        entries.append(log_time)
        entries.append(len(chunk))
        self.sequence += 1
        chunk += _MESSAGE.pack(
            Opcode.MESSAGE,
            _MESSAGE_FIXED + len(data),
            channel_id,
            self.sequence & 0xFFFFFFFF,
            log_time,
            log_time,
        )
        chunk += data
        if len(chunk) >= self.chunk_size:
            self.close_chunk()

    def close_chunk(self) -> None:
        """Hand the open chunk and its index to the writer thread; start a new one."""
        if not self.chunk:
            return
        index = {k: entries for k, entries in self.index.items() if entries}
        self._submit(self._write_chunk, self.chunk, index)
        self.chunk = bytearray()
        self.index = {k: [] for k in self.index}

    def _write_chunk(self, data: bytearray, index: dict[int, list[int]]) -> None:
        """The chunk record, then one message index record per channel in it."""
        indexes, where, times = bytearray(), {}, []
        for channel_id, entries in index.items():
            pairs = np.array(entries, "<u8").reshape(-1, 2)
            if np.any(pairs[1:, 0] < pairs[:-1, 0]):  # readers expect log-time order
                pairs = pairs[np.argsort(pairs[:, 0], kind="stable")]
            times += [int(pairs[0, 0]), int(pairs[-1, 0])]
            self.counts[channel_id] += len(pairs)
            where[channel_id] = len(indexes)
            indexes += _INDEX_HEAD.pack(
                Opcode.MESSAGE_INDEX, 6 + pairs.nbytes, channel_id, pairs.nbytes
            )
            indexes += pairs.tobytes()
        start, end = min(times), max(times)
        compressed = self.compressor.compress(data)
        record = _encoded(
            Chunk(
                compression="zstd",
                data=compressed,
                message_start_time=start,
                message_end_time=end,
                uncompressed_crc=zlib.crc32(data),
                uncompressed_size=len(data),
            )
        )
        chunk_start = self.stream.tell()
        self.stream.write(record)
        self.stream.write(indexes)
        self.chunk_indexes.append(
            ChunkIndex(
                message_start_time=start,
                message_end_time=end,
                chunk_start_offset=chunk_start,
                chunk_length=len(record),
                message_index_offsets={
                    k: chunk_start + len(record) + at for k, at in where.items()
                },
                message_index_length=len(indexes),
                compression="zstd",
                compressed_size=len(compressed),
                uncompressed_size=len(data),
            )
        )
        self.start_time = start if self.start_time is None else min(self.start_time, start)
        self.end_time = max(self.end_time, end)

    def flush(self) -> None:
        """Close the open chunk and hand everything to the OS; returns when it
        is done, so a process killed after it keeps all that was written."""
        self.close_chunk()
        self._submit(self.stream.flush)
        self._wait()

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        self._submit(
            self._write_indexed,
            Metadata(name=name, metadata=values),
            lambda offset, length: self.metadata_indexes.append(
                MetadataIndex(offset=offset, length=length, name=name)
            ),
        )

    def add_attachment(self, log_time: int, name: str, media_type: str, data: bytes) -> None:
        self._submit(
            self._write_indexed,
            Attachment(
                create_time=log_time, log_time=log_time, name=name, media_type=media_type, data=data
            ),
            lambda offset, length: self.attachment_indexes.append(
                AttachmentIndex(
                    offset=offset,
                    length=length,
                    log_time=log_time,
                    create_time=log_time,
                    data_size=len(data),
                    name=name,
                    media_type=media_type,
                )
            ),
        )

    def _write_indexed(self, record: McapRecord, index) -> None:
        data = _encoded(record)
        offset = self.stream.tell()
        self.stream.write(data)
        index(offset, len(data))

    def finish(self) -> None:
        """The data end, the summary (schemas, channels, statistics, indexes), the
        footer; returns when all is written."""
        self.close_chunk()
        self._submit(self._write_summary)
        self._wait()
        self._thread.shutdown()

    def _write_summary(self) -> None:
        self.stream.write(_encoded(DataEnd(data_section_crc=0)))
        summary_start = self.stream.tell()
        builder, offsets = RecordBuilder(), []
        stats = Statistics(
            message_count=sum(self.counts.values()),
            schema_count=len(self.schemas),
            channel_count=len(self.channels),
            attachment_count=len(self.attachment_indexes),
            metadata_count=len(self.metadata_indexes),
            chunk_count=len(self.chunk_indexes),
            message_start_time=self.start_time or 0,
            message_end_time=self.end_time,
            channel_message_counts={k: n for k, n in self.counts.items() if n},
        )
        for opcode, records in (
            (Opcode.SCHEMA, self.schemas),
            (Opcode.CHANNEL, self.channels),
            (Opcode.STATISTICS, [stats]),
            (Opcode.CHUNK_INDEX, self.chunk_indexes),
            (Opcode.ATTACHMENT_INDEX, self.attachment_indexes),
            (Opcode.METADATA_INDEX, self.metadata_indexes),
        ):
            start = builder.count
            for record in records:
                record.write(builder)
            offsets.append(
                SummaryOffset(
                    group_opcode=opcode,
                    group_start=summary_start + start,
                    group_length=builder.count - start,
                )
            )
        offset_start = summary_start + builder.count
        for record in offsets:
            record.write(builder)
        summary = builder.end()
        crc = zlib.crc32(
            struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offset_start),
            zlib.crc32(summary),
        )
        self.stream.write(summary)
        self.stream.write(
            _encoded(
                Footer(
                    summary_start=summary_start, summary_offset_start=offset_start, summary_crc=crc
                )
            )
        )
        self.stream.write(MAGIC)
        self.stream.flush()
