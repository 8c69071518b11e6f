"""The records of an MCAP chunk, fast: one compiled pass finds every record,
and only the messages a reader asks for become Python objects.

The mcap library turns every record of a chunk into an object (about 2 us
each); a training log holds millions of messages, most of them on topics a
replay does not read (/tf, /telemetry). Here a chunk is decompressed and
checked (CRC) once, its record table is built by a numba kernel, and the
messages of the wanted channels are cut out of the buffer as bytes.

The kernel calls nothing from another file, so numba's own check of its cache
(this file's time stamp) is enough: it goes where devices.numba_cache points
numba when the bench imported `devices` first, beside this file otherwise.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

import numpy as np
import zstandard
from numba import njit

OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x03, 0x04, 0x05, 0x06
MESSAGE_HEAD = 2 + 4 + 8 + 8  # channel id, sequence, log time, publish time
_CHUNK_HEAD = struct.Struct("<QQQI")  # start time, end time, uncompressed size, CRC
_U32, _U64, _U16 = struct.Struct("<I"), struct.Struct("<Q"), struct.Struct("<H")
# The recorder closes a chunk at 1 MiB (logs/recorder_process.py): one that
# declares far more is damaged, and is refused before anything is allocated
# for it (zstd would allocate what the frame declares).
MAX_CHUNK_BYTES = 256 << 20


class ChunkError(ValueError):
    """A chunk that cannot be read: it fails to decompress, its CRC, or its records."""


@dataclass
class ChunkHead:
    """What a Chunk record says of itself, readable even when its records are not."""

    start_ns: int
    end_ns: int
    uncompressed_size: int
    crc: int
    compression: str
    records: memoryview  # the compressed records


def chunk_head(content: bytes | memoryview) -> ChunkHead:
    """A Chunk record's content (after its opcode and length)."""
    view = memoryview(content)
    try:
        start, end, size, crc = _CHUNK_HEAD.unpack_from(view, 0)
        at = _CHUNK_HEAD.size
        (n,) = _U32.unpack_from(view, at)
        compression = bytes(view[at + 4 : at + 4 + n]).decode()
        at += 4 + n
        (length,) = _U64.unpack_from(view, at)
        at += 8
    except (struct.error, UnicodeDecodeError) as exc:
        raise ChunkError(f"its header is damaged ({exc})") from None
    if at + length > len(view):
        raise ChunkError("its records run past its end")
    return ChunkHead(start, end, size, crc, compression, view[at : at + length])


_zstd = zstandard.ZstdDecompressor()


def chunk_records(head: ChunkHead) -> bytes:
    """The chunk's records, decompressed and checked against its CRC."""
    if head.uncompressed_size > MAX_CHUNK_BYTES:
        raise ChunkError(
            f"it declares {head.uncompressed_size} bytes uncompressed, more than"
            f" {MAX_CHUNK_BYTES >> 20} MiB: its header is damaged"
        )
    try:
        if head.compression == "zstd":
            data = _zstd.decompress(head.records, max_output_size=head.uncompressed_size)
        elif head.compression == "":
            data = bytes(head.records)
        elif head.compression == "lz4":
            import lz4.frame  # mcap's other compression; not ours, read if installed

            data = lz4.frame.decompress(bytes(head.records))
        else:
            raise ChunkError(f"unknown compression '{head.compression}'")
    except zstandard.ZstdError as exc:
        raise ChunkError(f"it does not decompress ({exc})") from None
    except ImportError:
        raise ChunkError("it is lz4-compressed and the lz4 package is not installed") from None
    if len(data) != head.uncompressed_size:
        raise ChunkError(f"it decompresses to {len(data)} bytes, not {head.uncompressed_size}")
    if head.crc and zlib.crc32(data) != head.crc:
        raise ChunkError("its CRC does not match")
    return data


@njit(cache=True)
def _u64(buf, at):
    v = np.uint64(0)
    for k in range(7, -1, -1):
        v = (v << np.uint64(8)) | np.uint64(buf[at + k])
    return v


@njit(cache=True)
def _record_table(buf):
    """Every record of a chunk's records: opcode, content start and length; for
    a message its channel and log time. Returns the count read and whether
    the records ran past the buffer (a damaged chunk without a CRC)."""
    n = buf.size
    count, pos = 0, 0
    while pos + 9 <= n:  # count first: the arrays are sized once
        length = _u64(buf, pos + 1)
        if length > np.uint64(n - pos - 9):
            break
        count += 1
        pos += 9 + np.int64(length)
    op = np.empty(count, np.uint8)
    start = np.empty(count, np.int64)
    size = np.empty(count, np.int64)
    channel = np.zeros(count, np.int64)
    log_time = np.zeros(count, np.int64)
    pos = 0
    for i in range(count):
        length = np.int64(_u64(buf, pos + 1))
        op[i] = buf[pos]
        start[i] = pos + 9
        size[i] = length
        if buf[pos] == 0x05 and length >= 22:
            channel[i] = np.int64(buf[pos + 9]) | (np.int64(buf[pos + 10]) << 8)
            log_time[i] = np.int64(_u64(buf, pos + 9 + 6))
        pos += 9 + length
    return op, start, size, channel, log_time, pos != n


@dataclass
class RecordTable:
    data: bytes
    op: np.ndarray
    start: np.ndarray
    size: np.ndarray
    channel: np.ndarray
    log_time: np.ndarray

    def contents(self, i: int) -> bytes:
        s = int(self.start[i])
        return self.data[s : s + int(self.size[i])]


def record_table(data: bytes) -> RecordTable:
    """The table of a chunk's (decompressed) records; a ChunkError if they do
    not fill it exactly."""
    op, start, size, channel, log_time, broken = _record_table(np.frombuffer(data, np.uint8))
    if broken:
        raise ChunkError("its records do not add up to its length")
    return RecordTable(data, op, start, size, channel, log_time)


def channel_topic(content: bytes | memoryview) -> tuple[int, str]:
    """A Channel record's id and topic."""
    view = memoryview(content)
    (channel_id,) = _U16.unpack_from(view, 0)
    (n,) = _U32.unpack_from(view, 4)
    return channel_id, bytes(view[8 : 8 + n]).decode()
