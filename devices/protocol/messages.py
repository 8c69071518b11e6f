"""Messages of protocol version 1 (docs/protocol.md), to and from bytes.

A message is `type:u8, seq:u16` followed by a body; all integers are little
endian. The framing layer (devices/protocol/framing.py) adds the CRC and COBS.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

PROTOCOL_VERSION = 1
DUTY_SCALE = 10000  # duty on the wire: i16, units of 1e-4 (0.9 is exactly 9000)

HELLO, INFO = 0x01, 0x02
EPISODE_START, EPISODE_READY = 0x10, 0x11
SENSOR = 0x20
COMMAND = 0x30
STOP = 0x40
HEARTBEAT = 0x50
ERROR = 0x60

CAP_GROUND_TRUTH = 0x01  # sensor frames carry the true pose (simulators)
CAP_LOCKSTEP = 0x02  # the device steps once per command
CAP_OPERATOR = 0x04  # episode start waits for a person at the robot

FLAG_TRUTH = 0x01  # this sensor frame carries ground truth

# error codes a device may report
ERR_BAD_FRAME, ERR_UNKNOWN_TYPE, ERR_BAD_STATE, ERR_WATCHDOG, ERR_VERSION, ERR_FAULT = range(1, 7)
ERR_BUSY = 7  # a robot served over TCP, already talking to another bench
ERROR_NAMES = {
    ERR_BAD_FRAME: "bad frame",
    ERR_UNKNOWN_TYPE: "unknown message type",
    ERR_BAD_STATE: "message not allowed now",
    ERR_WATCHDOG: "watchdog: commands stopped",
    ERR_VERSION: "unsupported protocol version",
    ERR_FAULT: "device fault",
    ERR_BUSY: "busy",
}


class ProtocolError(ValueError):
    """Bytes that are not a valid message (after the frame itself checked out)."""


_HEAD = struct.Struct("<BH")
_INFO = struct.Struct("<BBIH")
_START = struct.Struct("<BI")
_SENSOR = struct.Struct("<IIBBHH")
_TRUTH = struct.Struct("<5f")
TRUTH_FIELDS = ("x", "y", "heading", "progress", "off-track distance")
_COMMAND = struct.Struct("<hhH")
_HEARTBEAT = struct.Struct("<IHHH")
_ERROR = struct.Struct("<B")


@dataclass(frozen=True)
class Hello:
    seq: int
    version: int = PROTOCOL_VERSION


@dataclass(frozen=True)
class Info:
    seq: int
    version: int
    sensor_count: int
    ts_us: int
    capabilities: int
    identity: str


@dataclass(frozen=True)
class EpisodeStart:
    seq: int
    reverse: bool
    seed: int


@dataclass(frozen=True)
class EpisodeReady:
    seq: int


@dataclass(frozen=True)
class Sensor:
    seq: int
    time_us: int
    sensors: int
    markers: int
    cmd_seq: int  # seq of the command this frame answers (0: none yet)
    sample: int  # sample number in the episode: 0 at the start, +1 per step
    truth: tuple[float, float, float, float, float] | None = None  # x, y, heading, progress, off


@dataclass(frozen=True)
class Command:
    seq: int
    left: int  # duty * DUTY_SCALE
    right: int
    sample: int  # the sample this command answers


@dataclass(frozen=True)
class Stop:
    seq: int


@dataclass(frozen=True)
class Heartbeat:
    seq: int
    time_us: int
    crc_errors: int  # the device's own counters, saturating at 65535
    gaps: int
    watchdog_trips: int


@dataclass(frozen=True)
class Error:
    seq: int
    code: int
    detail: str

    def describe(self) -> str:
        name = ERROR_NAMES.get(self.code, f"error {self.code}")
        return f"{name}: {self.detail}" if self.detail else name


Message = Hello | Info | EpisodeStart | EpisodeReady | Sensor | Command | Stop | Heartbeat | Error


def _text(raw: bytes, what: str) -> str:
    if not raw:
        raise ProtocolError(f"{what}: missing text length")
    n = raw[0]
    if len(raw) != 1 + n:
        raise ProtocolError(f"{what}: text of {n} bytes, {len(raw) - 1} present")
    return raw[1:].decode("utf-8", errors="replace")


def _pack_text(text: str) -> bytes:
    raw = text.encode("utf-8")[:64]
    return bytes([len(raw)]) + raw


def encode(msg: Message) -> bytes:
    seq = msg.seq & 0xFFFF
    if isinstance(msg, Hello):
        return _HEAD.pack(HELLO, seq) + bytes([msg.version])
    if isinstance(msg, Info):
        return (
            _HEAD.pack(INFO, seq)
            + _INFO.pack(msg.version, msg.sensor_count, msg.ts_us, msg.capabilities)
            + _pack_text(msg.identity)
        )
    if isinstance(msg, EpisodeStart):
        return _HEAD.pack(EPISODE_START, seq) + _START.pack(int(msg.reverse), msg.seed & 0xFFFFFFFF)
    if isinstance(msg, EpisodeReady):
        return _HEAD.pack(EPISODE_READY, seq)
    if isinstance(msg, Sensor):
        flags = FLAG_TRUTH if msg.truth is not None else 0
        body = _SENSOR.pack(
            msg.time_us & 0xFFFFFFFF,
            msg.sensors & 0xFFFFFFFF,
            msg.markers,
            flags,
            msg.cmd_seq & 0xFFFF,
            msg.sample & 0xFFFF,
        )
        if msg.truth is not None:
            body += _TRUTH.pack(*msg.truth)
        return _HEAD.pack(SENSOR, seq) + body
    if isinstance(msg, Command):
        return _HEAD.pack(COMMAND, seq) + _COMMAND.pack(msg.left, msg.right, msg.sample & 0xFFFF)
    if isinstance(msg, Stop):
        return _HEAD.pack(STOP, seq)
    if isinstance(msg, Heartbeat):
        return _HEAD.pack(HEARTBEAT, seq) + _HEARTBEAT.pack(
            msg.time_us & 0xFFFFFFFF,
            min(msg.crc_errors, 0xFFFF),
            min(msg.gaps, 0xFFFF),
            min(msg.watchdog_trips, 0xFFFF),
        )
    if isinstance(msg, Error):
        return _HEAD.pack(ERROR, seq) + _ERROR.pack(msg.code) + _pack_text(msg.detail)
    raise TypeError(f"not a protocol message: {msg!r}")


def decode(raw: bytes) -> Message:
    """Parse one message; raises ProtocolError for anything malformed."""
    if len(raw) < _HEAD.size:
        raise ProtocolError(f"message of {len(raw)} bytes is shorter than its 3-byte header")
    kind, seq = _HEAD.unpack_from(raw)
    body = raw[_HEAD.size :]

    def fixed(st: struct.Struct, name: str, extra_ok: bool = False):
        if len(body) < st.size or (len(body) != st.size and not extra_ok):
            raise ProtocolError(f"{name} body of {len(body)} bytes, expected {st.size}")
        return st.unpack_from(body)

    if kind == HELLO:
        if len(body) != 1:
            raise ProtocolError(f"HELLO body of {len(body)} bytes, expected 1")
        return Hello(seq, body[0])
    if kind == INFO:
        version, count, ts_us, caps = fixed(_INFO, "INFO", extra_ok=True)
        return Info(seq, version, count, ts_us, caps, _text(body[_INFO.size :], "INFO identity"))
    if kind == EPISODE_START:
        reverse, seed = fixed(_START, "EPISODE_START")
        if reverse > 1:
            raise ProtocolError(f"EPISODE_START direction {reverse}, expected 0 or 1")
        return EpisodeStart(seq, bool(reverse), seed)
    if kind == EPISODE_READY:
        if body:
            raise ProtocolError(f"EPISODE_READY body of {len(body)} bytes, expected 0")
        return EpisodeReady(seq)
    if kind == SENSOR:
        time_us, sensors, markers, flags, cmd_seq, sample = fixed(_SENSOR, "SENSOR", extra_ok=True)
        rest = body[_SENSOR.size :]
        truth = None
        if flags & FLAG_TRUTH:
            if len(rest) != _TRUTH.size:
                raise ProtocolError(
                    f"SENSOR ground truth of {len(rest)} bytes, expected {_TRUTH.size}"
                )
            truth = _TRUTH.unpack(rest)
            for name, value in zip(TRUTH_FIELDS, truth):
                if not math.isfinite(value):
                    raise ProtocolError(f"SENSOR ground truth {name} is {value}, not a number")
        elif rest:
            raise ProtocolError(f"SENSOR has {len(rest)} extra bytes")
        if markers > 3:
            raise ProtocolError(f"SENSOR marker bits {markers:#x}, only bits 0 and 1 are defined")
        return Sensor(seq, time_us, sensors, markers, cmd_seq, sample, truth)
    if kind == COMMAND:
        left, right, sample = fixed(_COMMAND, "COMMAND")
        for v in (left, right):
            if abs(v) > DUTY_SCALE:
                raise ProtocolError(f"COMMAND duty {v} outside +-{DUTY_SCALE}")
        return Command(seq, left, right, sample)
    if kind == STOP:
        if body:
            raise ProtocolError(f"STOP body of {len(body)} bytes, expected 0")
        return Stop(seq)
    if kind == HEARTBEAT:
        return Heartbeat(seq, *fixed(_HEARTBEAT, "HEARTBEAT"))
    if kind == ERROR:
        (code,) = fixed(_ERROR, "ERROR", extra_ok=True)
        return Error(seq, code, _text(body[_ERROR.size :], "ERROR detail"))
    raise ProtocolError(f"unknown message type {kind:#04x}")


def duty_to_wire(duty: float) -> int:
    return int(round(max(-1.0, min(1.0, duty)) * DUTY_SCALE))


def duty_from_wire(raw: int) -> float:
    return raw / DUTY_SCALE
