"""Serial framing: payload + CRC-16/CCITT-FALSE, COBS-encoded, 0x00-delimited.

CRC-16/CCITT-FALSE: polynomial 0x1021, initial value 0xFFFF, no reflection,
no final XOR; check value 0x29B1 for b"123456789". It is appended to the
payload little endian, then the whole is COBS-encoded and followed by one
zero byte. A receiver that joins mid-stream, or meets garbage, discards bytes
up to the next zero and resynchronises there.
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import asdict, dataclass

from devices.protocol import cobs
from devices.protocol.messages import Message, ProtocolError, decode, encode

DELIMITER = b"\x00"
MAX_FRAME = 256  # encoded bytes between delimiters; more is an overrun


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (binascii.crc_hqx with initial value 0xFFFF)."""
    return binascii.crc_hqx(data, 0xFFFF)


def frame(msg: Message) -> bytes:
    payload = encode(msg)
    return cobs.encode(payload + struct.pack("<H", crc16(payload))) + DELIMITER


@dataclass
class LinkStats:
    frames: int = 0  # valid messages received
    crc_errors: int = 0
    cobs_errors: int = 0
    malformed: int = 0  # a good CRC around a message we cannot parse
    overruns: int = 0  # more than MAX_FRAME bytes without a delimiter
    gaps: int = 0  # sequence numbers skipped
    duplicates: int = 0  # a sequence number seen again (the message is dropped)
    bytes_in: int = 0
    bytes_out: int = 0

    def as_dict(self) -> dict:
        return asdict(self)

    @property
    def errors(self) -> int:
        return self.crc_errors + self.cobs_errors + self.malformed + self.overruns


class SequenceCheck:
    """Counts gaps and duplicates in one direction's 16-bit sequence numbers."""

    def __init__(self, stats: LinkStats) -> None:
        self.stats = stats
        self.last: int | None = None

    def accept(self, seq: int) -> bool:
        """True if the message is new; False for a duplicate or a stale one."""
        if self.last is None:
            self.last = seq
            return True
        step = (seq - self.last) & 0xFFFF
        if step == 0 or step >= 0x8000:
            self.stats.duplicates += 1
            return False
        self.stats.gaps += step - 1
        self.last = seq
        return True

    def reset(self) -> None:
        self.last = None


class Deframer:
    """Bytes in, messages out; every bad frame is counted, never raised."""

    def __init__(self, stats: LinkStats | None = None) -> None:
        self.stats = stats or LinkStats()
        self.buffer = bytearray()
        self.skipping = False  # inside an overrun: drop until the next delimiter
        self.last_error = ""

    def feed(self, data: bytes) -> list[Message]:
        self.stats.bytes_in += len(data)
        out: list[Message] = []
        start = 0
        while True:
            end = data.find(0, start)
            if end < 0:
                self._append(data[start:])
                return out
            self._append(data[start:end])
            if not self.skipping and self.buffer:
                msg = self._parse(bytes(self.buffer))
                if msg is not None:
                    out.append(msg)
            self.buffer.clear()
            self.skipping = False
            start = end + 1

    def _append(self, chunk: bytes) -> None:
        if self.skipping or not chunk:
            return
        self.buffer += chunk
        if len(self.buffer) > MAX_FRAME:
            self.stats.overruns += 1
            self.last_error = f"more than {MAX_FRAME} bytes without a frame delimiter"
            self.buffer.clear()
            self.skipping = True

    def _parse(self, block: bytes) -> Message | None:
        try:
            raw = cobs.decode(block)
        except cobs.CobsError as exc:
            self.stats.cobs_errors += 1
            self.last_error = f"bad COBS block: {exc}"
            return None
        if len(raw) < 5:
            self.stats.cobs_errors += 1
            self.last_error = f"frame of {len(raw)} bytes is too short"
            return None
        payload, (crc,) = raw[:-2], struct.unpack("<H", raw[-2:])
        if crc16(payload) != crc:
            self.stats.crc_errors += 1
            self.last_error = f"CRC mismatch (got {crc:#06x}, computed {crc16(payload):#06x})"
            return None
        try:
            msg = decode(payload)
        except ProtocolError as exc:
            self.stats.malformed += 1
            self.last_error = str(exc)
            return None
        self.stats.frames += 1
        return msg
