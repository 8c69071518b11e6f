"""`hil replay --wire`: the raw bytes of /wire re-decoded with today's decoder
and compared with the decoded /sensor and /command channels, read chunk by
chunk: what is held is a window of the latest frames on the wire, whatever
the log's size.

A frame is on the wire before it is logged decoded (the bytes are recorded
as they arrive; the bench then acts on the frame and logs it), within a
hand-over of the recorder (half a second: tens of frames); a log frame is
compared once the wire has reached its sample number, or at the end.

A damaged chunk (logs.reader skips it) takes the wire's bytes and the logged
frames and commands of its span. The frames and commands logged around it
(still waiting when it comes, and in the chunk that follows it, whose bytes
may have been in it) are not held against the wire when the wire lacks
them: they are counted as left out, and the spans are said, instead of a
false mismatch. The decoders drop the part of a frame cut by the gap.
"""

from __future__ import annotations

import base64
from collections import Counter, deque
from dataclasses import dataclass

from devices.protocol import can_codec, messages as m
from devices.protocol.framing import Deframer
from logs.reader import LogContents, LogError, LogStream

SEQ_MODULO = 1 << 16
# frames and commands on the wire kept for the comparison (some 20 MB): the
# log trails the wire by a hand-over, and a log may hold the bytes of many
# frames in one message
WINDOW = 1 << 17
MISMATCHES_SHOWN = 20


@dataclass
class WireCheck:
    rx_bytes: int
    tx_bytes: int
    rx_messages: int
    tx_messages: int
    sensor_frames_on_wire: int
    sensor_frames_logged: int
    commands_on_wire: int
    commands_logged: int
    damaged_frames: int
    mismatches: list[str]
    left_out: list[str]  # damaged spans, and what was not compared around them

    @property
    def matches(self) -> bool:
        return not self.mismatches

    def as_dict(self) -> dict:
        return {**self.__dict__, "matches": self.matches}


class Unwrapped:
    """16-bit sequence numbers as one count that does not wrap, one number at a
    time: each step is taken as the nearest one modulo 65536 (a repeat is 0, a
    small step back is negative), starting from the count nearest `near`
    (default: the first as is)."""

    def __init__(self, near: int | None = None) -> None:
        self.last = near

    def next(self, seq: int) -> int:
        if self.last is None:
            self.last = seq
        else:
            self.last += (seq - self.last + SEQ_MODULO // 2) % SEQ_MODULO - SEQ_MODULO // 2
        return self.last


class _Decoders:
    """The bytes of each direction decoded as they come (serial: COBS frames
    across messages; CAN: frames reassembled per id)."""

    def __init__(self, on_can: bool) -> None:
        self.on_can = on_can
        self.parts = {d: can_codec.Assembler() if on_can else Deframer() for d in ("rx", "tx")}
        self.nbytes = {"rx": 0, "tx": 0}
        self.count = {"rx": 0, "tx": 0}
        self.after_gap: dict[
            str, Deframer
        ] = {}  # serial: the bytes up to the first delimiter after a gap

    def feed(self, w: dict) -> list[m.Message]:
        data = base64.b64decode(w["data_b64"])
        d = w["direction"]
        self.nbytes[d] += len(data)
        if self.on_can:
            msg = self.parts[d].feed(w["can_id"], data)
            out = [] if msg is None else [msg]
        elif d in self.after_gap:
            # the bytes before the first delimiter may be the tail of a frame
            # whose head was lost: a whole frame there counts, a broken one not
            cut = data.find(0)
            head, data = (data, b"") if cut < 0 else (data[: cut + 1], data[cut + 1 :])
            out = self.after_gap[d].feed(head)
            if cut >= 0:
                del self.after_gap[d]
            out += self.parts[d].feed(data)
        else:
            out = self.parts[d].feed(data)
        self.count[d] += len(out)
        return out

    def gap(self) -> None:
        """Bytes are missing here: the head of a frame before the gap is
        dropped, and the bytes after it up to the first delimiter are read
        on their own (a whole frame counts, the tail of a lost one is not
        counted as damaged); CAN: frames being reassembled are dropped."""
        for d, part in self.parts.items():
            if self.on_can:
                part.parts.clear()
            else:
                part.buffer.clear()  # the head of a frame whose tail was lost
                part.skipping = False
                self.after_gap[d] = Deframer()

    @property
    def damaged(self) -> int:
        if self.on_can:
            return self.parts["rx"].malformed + self.parts["tx"].malformed
        return self.parts["rx"].stats.errors + self.parts["tx"].stats.errors


class _Comparison:
    """The logged channels against the wire, as both stream in."""

    def __init__(self, robot_side: bool) -> None:
        # the emulator's log sees the link from the robot's end: it sends the frames
        self.from_robot = "tx" if robot_side else "rx"
        self.wire_seq = Unwrapped()
        self.by_seq: dict[int, m.Sensor] = {}  # the latest WINDOW samples, by unwrapped seq
        self.order: deque[int] = deque()
        self.samples = 0
        self.top: int | None = None  # the highest sample number on the wire so far
        self.logged_seq: Unwrapped | None = None
        self.frames_waiting: deque[tuple[int, dict]] = deque()
        self.sent: Counter = Counter()  # the latest WINDOW commands' duties
        self.sent_order: deque = deque()
        self.commands_on_wire = 0
        self.commands_waiting: deque[tuple[int, dict]] = deque()
        self.frames_logged = self.commands_logged = 0
        self.mismatches: list[str] = []
        self.more_mismatches = 0
        self.near_gap = False  # the next chunk's messages follow a damaged one
        self.frames_left_out = self.commands_left_out = 0

    def wire(self, direction: str, msg: m.Message) -> None:
        if direction == self.from_robot and isinstance(msg, m.Sensor):
            seq = self.wire_seq.next(msg.seq)
            if seq not in self.by_seq and (not self.order or seq > self.order[0]):
                # a reused seq is a duplicate: the bench kept the first; a
                # sample the robot sent again after a resent command has a
                # seq of its own and is on the wire but not logged
                self.by_seq[seq] = msg
                self.order.append(seq)
                self.samples += 1
                if len(self.order) > WINDOW:
                    del self.by_seq[self.order.popleft()]
            self.top = seq if self.top is None else max(self.top, seq)
        elif direction != self.from_robot and isinstance(msg, m.Command):
            pair = (m.duty_from_wire(msg.left), m.duty_from_wire(msg.right))
            self.sent[pair] += 1
            self.sent_order.append(pair)
            self.commands_on_wire += 1
            if len(self.sent_order) > WINDOW:
                old = self.sent_order.popleft()
                self.sent[old] -= 1
                if not self.sent[old]:
                    del self.sent[old]

    def logged(self, frames: list[dict], commands: list[dict]) -> None:
        self.frames_logged += len(frames)
        self.commands_logged += len(commands)
        near = self.near_gap
        self.near_gap = False
        self.frames_waiting.extend((near, f) for f in frames)
        self.commands_waiting.extend((self.commands_on_wire, near, c) for c in commands)

    def gap(self) -> None:
        """A damaged chunk was skipped here: what waits, and what the next
        chunk logs, may lack its bytes through no fault of the link."""
        self.frames_waiting = deque((True, f) for _, f in self.frames_waiting)
        self.commands_waiting = deque((since, True, c) for since, _, c in self.commands_waiting)
        self.near_gap = True

    def settle(self, final: bool = False) -> None:
        """Compare what the wire has caught up with (everything, at the end)."""
        while self.frames_waiting:
            _, f = self.frames_waiting[0]
            if self.logged_seq is None:
                if self.top is None and not final:
                    break
                # logged frames count from the wire's first sample
                self.logged_seq = Unwrapped(self.order[0] if self.order else 0)
            peek = Unwrapped(self.logged_seq.last).next(f["seq"])  # its number, not yet taken
            if not final and (self.top is None or peek > self.top):
                break
            seq = self.logged_seq.next(f["seq"])
            near, _ = self.frames_waiting.popleft()
            s = self.by_seq.get(seq)
            if s is None and near:
                self.frames_left_out += 1
            elif s is None:
                self._say(f"sensor frame seq {f['seq']} is logged but not on the wire")
            elif (s.sensors, s.markers, s.time_us) != (
                f["sensors"],
                f["markers"],
                round(f["t_s"] * 1e6),
            ):
                self._say(f"sensor frame seq {f['seq']} differs from its bytes")
        waiting = deque()
        for since, near, c in self.commands_waiting:
            if (c["left"], c["right"]) in self.sent:
                continue
            if final or self.commands_on_wire - since > WINDOW // 2:
                if near:
                    self.commands_left_out += 1
                else:
                    self._say(f"command {c['seq']} ({c['left']}, {c['right']}) is not on the wire")
            else:
                waiting.append((since, near, c))
        self.commands_waiting = waiting

    def _say(self, text: str) -> None:
        if len(self.mismatches) < MISMATCHES_SHOWN:
            self.mismatches.append(text)
        else:
            self.more_mismatches += 1


def check_wire(log: LogStream | LogContents) -> WireCheck:
    """Re-decode the raw bytes of /wire with today's decoder and compare them
    with the decoded /sensor and /command channels."""
    decoders: _Decoders | None = None
    compare: _Comparison | None = None
    gaps = 0
    for found in _chunks(log):
        if compare is None:
            compare = _Comparison(log.metadata.get("run", {}).get("perspective") == "robot")
        if len(log.lost) > gaps:  # damaged chunks were skipped before this one
            gaps = len(log.lost)
            compare.gap()
            if decoders is not None:
                decoders.gap()
        for w in found.get("/wire", ()):
            if decoders is None:
                decoders = _Decoders(w["can_id"] is not None)
            for msg in decoders.feed(w):
                compare.wire(w["direction"], msg)
        compare.logged(found.get("/sensor", []), found.get("/command", []))
        compare.settle()
    if decoders is None:
        raise LogError(
            f"{log.path}: no raw traffic in this log (a run on the in-process"
            f" simulator has no wire)"
        )
    if len(log.lost) > gaps:  # the last chunks were damaged
        compare.gap()
    compare.settle(final=True)
    mismatches = compare.mismatches
    if compare.more_mismatches:
        mismatches = [*mismatches, f"... and {compare.more_mismatches} more"]
    return WireCheck(
        decoders.nbytes["rx"],
        decoders.nbytes["tx"],
        decoders.count["rx"],
        decoders.count["tx"],
        compare.samples,
        compare.frames_logged,
        compare.commands_on_wire,
        compare.commands_logged,
        decoders.damaged,
        mismatches,
        left_out(log, compare),
    )


def left_out(log: LogStream | LogContents, compare: _Comparison) -> list[str]:
    """The damaged spans the check left out, and what it did not compare around them."""
    if not log.lost:
        return []
    spans = ", ".join(log.span(a, b) for a, b in log.lost)
    return [
        f"{len(log.lost)} damaged chunk{'s' if len(log.lost) > 1 else ''} left out (at"
        f" {spans} of the log): their traffic and messages are lost; {compare.frames_left_out}"
        f" sensor frames and {compare.commands_left_out} commands logged beside them whose"
        f" bytes were in them were not compared"
    ]


def _chunks(log: LogStream | LogContents):
    topics = ("/wire", "/sensor", "/command")
    if isinstance(log, LogContents):
        yield {t: log.topic(t) for t in topics}
        return
    for found in log.chunks(set(topics)):
        yield {t: log.decode(t, msgs) for t, msgs in found.items()}
