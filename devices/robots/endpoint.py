"""The robot's side of the protocol, around the simulator: what the emulator
and the mock device run, and what firmware implements (docs/protocol.md).

It is driven by `receive(bytes, now)` (a byte stream; or `receive_messages`
for CAN, whose frames arrive as messages) and `poll(now)`, and queues what it
sends in `outbox` as (time to send, message). `due(now)` hands out the frames
that are due as bytes, `due_messages(now)` as messages. Faults (bit errors,
truncation, drops, duplicates, latency, a disconnect, silence) are applied as
frames leave, so the same robot serves a clean link and a bad one.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass

from devices.device import MotorCommand
from devices.protocol import messages as m
from devices.protocol.framing import Deframer, LinkStats, SequenceCheck, frame
from devices.world.sim_device import SimDevice

WATCHDOG_S = 0.2  # motors to zero when no command came for this long
HEARTBEAT_S = 0.5  # when no episode runs


@dataclass(frozen=True)
class Faults:
    """Faults injected on frames the robot sends (and its behaviour)."""

    bit_error_rate: float = 0.0  # per bit of every byte sent
    drop: float = 0.0  # probability that a frame is not sent
    duplicate: float = 0.0  # probability that a frame is sent twice
    truncate: float = 0.0  # probability that a frame loses its tail
    latency_s: float = 0.0  # added to every frame
    disconnect_after_s: float | None = None  # the link goes dead after this long
    vanish_after_frames: int | None = None  # silent after this many sensor frames
    garbage_before_hello: int = 0  # random bytes sent before the first INFO
    version: int = m.PROTOCOL_VERSION  # the version the robot claims
    silent: bool = False  # never answers anything
    ground_truth: bool = True  # False: sends no true pose, as a real robot
    mislabel_frame: int | None = None  # this sensor frame's sample number is 10 ahead
    nan_truth_frame: int | None = None  # this sensor frame's true x is NaN
    error_after: tuple[int, int] | None = None  # (frames, code): ERROR code after that many
    unattended: bool = False  # an operator's robot that no one starts: never ready
    seed: int = 0


class RobotEndpoint:
    def __init__(
        self,
        device: SimDevice,
        lockstep: bool = True,
        faults: Faults = Faults(),
        identity: str = "hil emulator",
    ) -> None:
        self.device = device
        self.lockstep = lockstep
        self.faults = faults
        self.identity = identity
        self.rand = random.Random(faults.seed)
        self.stats = LinkStats()
        self.deframer = Deframer(self.stats)
        self.incoming = SequenceCheck(self.stats)
        self.outbox: deque[tuple[float, object]] = deque()  # message, or raw bytes
        self.seq = 0
        self.started_at: float | None = None
        self.in_episode = False
        self.duty = (0.0, 0.0)
        self.cmd_seq = 0
        self.sample = 0
        self.last_frame = None
        self._sample_sent_at: dict[int, float] = {}
        self.loop_rtt_s: list[float] = []  # sample sent -> the command answering it arrived
        self.answered = -1  # sample the latest command answered
        self.missed_ticks = 0  # real time: ticks with no answer to the last sample
        self.missed_ticks_total = 0  # the same since the start, over every episode
        self.last_command_at = 0.0
        self.next_tick = 0.0
        self.next_heartbeat = 0.0
        self.watchdog_trips = 0
        self.sensor_frames = 0
        self.hello_seen = False
        self.dead = False
        device.open()

    # -- input ---------------------------------------------------------------
    def receive(self, data: bytes, now: float) -> None:
        self.receive_messages(self.deframer.feed(data), now)

    def receive_messages(self, msgs: list, now: float) -> None:
        if self.started_at is None:
            self.started_at = now
        for msg in msgs:
            if isinstance(msg, m.Hello):
                self.incoming.reset()  # a new session: the host counts from 1 again
            if not self.incoming.accept(msg.seq):
                continue
            self._handle(msg, now)

    def _handle(self, msg: m.Message, now: float) -> None:
        if isinstance(msg, m.Hello):
            if not self.hello_seen and self.faults.garbage_before_hello:
                junk = bytes(
                    self.rand.randrange(1, 256) for _ in range(self.faults.garbage_before_hello)
                )
                self._queue_raw(junk, now)
            self.hello_seen = True
            if msg.version != m.PROTOCOL_VERSION:
                self._send(
                    now,
                    m.Error,
                    m.ERR_VERSION,
                    f"host speaks {msg.version}, robot speaks {m.PROTOCOL_VERSION}",
                )
                return
            info = self.device.info
            caps = (
                (m.CAP_GROUND_TRUTH if self.faults.ground_truth else 0)
                | (m.CAP_LOCKSTEP if self.lockstep else 0)
                | (m.CAP_OPERATOR if self.faults.unattended else 0)
            )
            self._send(
                now,
                m.Info,
                self.faults.version,
                info.sensor_count,
                int(round(info.ts_s * 1e6)),
                caps,
                self.identity,
            )
        elif isinstance(msg, m.EpisodeStart):
            if self.faults.unattended:
                return
            first = self.device.start_episode(msg.reverse, msg.seed)
            self.in_episode = True
            self.duty = (0.0, 0.0)
            self.cmd_seq = 0
            self.sample = 0
            self.answered = 0
            self.loop_rtt_s.clear()  # loop figures are per episode
            self.missed_ticks = 0
            self.last_command_at = now
            self.next_tick = now + self.device.info.ts_s
            self._send(now, m.EpisodeReady)
            self._send_sensor(first, now)
        elif isinstance(msg, m.Command):
            if not self.in_episode:
                self._send(now, m.Error, m.ERR_BAD_STATE, "command outside an episode")
                return
            self.duty = (m.duty_from_wire(msg.left), m.duty_from_wire(msg.right))
            self.cmd_seq = msg.seq
            self.last_command_at = now
            self.answered = msg.sample
            sent = self._sample_sent_at.pop(msg.sample, None)
            if sent is not None:  # the loop, as the robot sees it: sample out, command in
                self.loop_rtt_s.append(now - sent)
            if not self.lockstep:
                return
            if msg.sample == self.sample:
                self._step(now)
            elif msg.sample == (self.sample - 1) & 0xFFFF and self.last_frame is not None:
                # the host did not get our answer: send the same sample again
                self._send_sensor(self.last_frame, now, fresh=False)
        elif isinstance(msg, m.Stop):
            self.device.stop()
            self.duty = (0.0, 0.0)
            self.in_episode = False
        elif isinstance(msg, (m.Heartbeat,)):
            pass
        else:
            self._send(now, m.Error, m.ERR_UNKNOWN_TYPE, f"{type(msg).__name__} is robot-to-host")

    # -- time ----------------------------------------------------------------
    def poll(self, now: float) -> None:
        """Run what is due: the watchdog, real-time ticks, heartbeats."""
        if self.started_at is None:
            self.started_at = now
        if self.in_episode and now - self.last_command_at > WATCHDOG_S and self.duty != (0.0, 0.0):
            self.duty = (0.0, 0.0)
            self.device.stop()
            self.watchdog_trips += 1
            self._send(
                now,
                m.Error,
                m.ERR_WATCHDOG,
                f"no command for {WATCHDOG_S * 1000:.0f} ms; motors at zero",
            )
        if self.in_episode and not self.lockstep:
            ts = self.device.info.ts_s
            while now >= self.next_tick:
                self._step(now)  # sampled now: the tick may have been late
                self.next_tick += ts
        if not self.in_episode and self.hello_seen and now >= self.next_heartbeat:
            self.next_heartbeat = now + HEARTBEAT_S
            self._send(
                now,
                m.Heartbeat,
                self._time_us(now),
                self.stats.crc_errors,
                self.stats.gaps,
                self.watchdog_trips,
            )

    def next_event(self, now: float) -> float:
        """When poll() next has something to do."""
        due = now + 0.05
        if self.in_episode:
            due = min(due, self.last_command_at + WATCHDOG_S + 1e-3)
            if not self.lockstep:
                due = min(due, self.next_tick)
        if self.outbox:
            due = min(due, self.outbox[0][0])
        return due

    def _step(self, now: float) -> None:
        if not self.lockstep and self.answered != self.sample:
            self.missed_ticks += 1  # the command for the last sample came too late
            self.missed_ticks_total += 1
        frame_ = self.device.exchange(MotorCommand(self.cmd_seq, *self.duty))
        self.sample = (self.sample + 1) & 0xFFFF
        self._send_sensor(frame_, now)

    def _time_us(self, now: float) -> int:
        return int(round((now - (self.started_at or now)) * 1e6))

    def _send_sensor(self, f, now: float, fresh: bool = True) -> None:
        truth = None
        if f.truth is not None and self.faults.ground_truth:
            t = f.truth
            truth = (t.x, t.y, t.heading, t.progress_m, t.off_track_m)
        if fresh:
            self.sensor_frames += 1
            self.last_frame = f
            self._sample_sent_at[self.sample] = now
            if len(self._sample_sent_at) > 64:
                self._sample_sent_at.pop(next(iter(self._sample_sent_at)))
        sample, faults = self.sample, self.faults
        if fresh and self.sensor_frames == faults.mislabel_frame:
            sample = (sample + 10) & 0xFFFF
        if fresh and truth is not None and self.sensor_frames == faults.nan_truth_frame:
            truth = (math.nan,) + truth[1:]
        self._send(
            now,
            m.Sensor,
            int(round(f.t_s * 1e6)),
            f.sensors,
            f.markers,
            self.cmd_seq,
            sample,
            truth,
        )
        if fresh and faults.error_after is not None and self.sensor_frames == faults.error_after[0]:
            code = faults.error_after[1]
            self._send(now, m.Error, code, f"mock: error {code} after {self.sensor_frames} frames")

    # -- output, with faults ---------------------------------------------------
    def _send(self, now: float, kind: type, *body) -> None:
        """Queue the message kind(seq, *body) under the robot's next seq."""
        f = self.faults
        if self.dead or f.silent:
            return
        if (
            f.disconnect_after_s is not None
            and self.started_at is not None
            and now - self.started_at >= f.disconnect_after_s
        ):
            self.dead = True
            return
        if f.vanish_after_frames is not None and self.sensor_frames > f.vanish_after_frames:
            self.dead = True
            return
        self.seq = (self.seq + 1) & 0xFFFF
        msg = kind(self.seq, *body)
        if f.drop and self.rand.random() < f.drop:
            return
        copies = 2 if f.duplicate and self.rand.random() < f.duplicate else 1
        for _ in range(copies):
            self._queue_raw(msg, now)

    def _queue_raw(self, item, now: float) -> None:
        self.outbox.append((now + self.faults.latency_s, item))

    def _wire_bytes(self, item) -> bytes:
        if isinstance(item, bytes):
            data = item
        else:
            data = frame(item)
            if self.faults.truncate and self.rand.random() < self.faults.truncate:
                data = data[: self.rand.randrange(1, len(data) - 1)] + b"\x00"
            if self.faults.bit_error_rate:
                data = self._flip_bits(data)
        self.stats.bytes_out += len(data)
        return data

    def _flip_bits(self, data: bytes) -> bytes:
        """Flip each bit with probability p, jumping from flip to flip with
        geometric gaps (cheap at the low rates of a real link)."""
        out = bytearray(data)
        p = self.faults.bit_error_rate
        k = -1
        while True:
            k += 1 + (int(math.log(1.0 - self.rand.random()) / math.log(1.0 - p)) if p < 1 else 0)
            if k >= len(out) * 8:
                return bytes(out)
            out[k // 8] ^= 1 << (k % 8)

    def report(self) -> dict:
        """Link figures since the start, loop figures of the latest episode
        (and the missed ticks of all of them), as the robot saw them."""
        rtt = sorted(self.loop_rtt_s)
        pick = lambda q: rtt[min(len(rtt) - 1, int(q * len(rtt)))] * 1e3 if rtt else None  # noqa: E731
        return {
            **self.stats.as_dict(),
            "watchdog_trips": self.watchdog_trips,
            "sensor_frames": self.sensor_frames,
            "missed_ticks": self.missed_ticks,
            "missed_ticks_total": self.missed_ticks_total,
            "loop_rtt_p50_ms": pick(0.5),
            "loop_rtt_p99_ms": pick(0.99),
        }

    def due(self, now: float) -> bytes:
        """The frames whose time to leave has come, as bytes on a serial line."""
        out = bytearray()
        while self.outbox and self.outbox[0][0] <= now:
            out += self._wire_bytes(self.outbox.popleft()[1])
        return bytes(out)

    def due_messages(self, now: float) -> list:
        """The messages whose time to leave has come (CAN: no byte stream,
        so no garbage, truncation or bit errors; the bus's own CRC drops a
        damaged frame, which `drop` models)."""
        out = []
        while self.outbox and self.outbox[0][0] <= now:
            item = self.outbox.popleft()[1]
            if not isinstance(item, bytes):
                out.append(item)
        return out
