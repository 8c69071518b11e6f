"""A robot that speaks the wire protocol, over any message link (serial, CAN,
the mock): the hello exchange, episodes, lockstep or real-time exchange,
timeouts, and the loop statistics of docs/protocol.md."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from devices.device import (
    Device,
    DeviceFault,
    DeviceInfo,
    GroundTruth,
    LinkLost,
    MotorCommand,
    ProtocolViolation,
    SensorFrame,
    SessionRefused,
)
from devices.protocol import messages as m
from devices.transports.clock import WALL_NOW, Now
from devices.transports.identity import IDENTITY_BYTES
from devices.transports.link import Link

HELLO_TIMEOUT_S = 0.5
HELLO_TRIES = 3
READY_TIMEOUT_S = 2.0  # a simulator places its robot at once
LINK_TIMEOUT_S = 0.25  # no sensor frame for this long: the link is lost
# A robot that is a thread of this process (python-can's virtual bus, the
# emulator or the firmware served on a pty): a 250 ms silence there is this
# process descheduled or stalled (a GC, a compile, a loaded machine), not a
# cable pulled. Its link is called lost after 2 s instead, long enough for
# those, short enough to end a try whose robot thread has died.
IN_PROCESS_LINK_TIMEOUT_S = 2.0
RETRY_S = 0.03  # lockstep: resend a command unanswered for this long
START_REPEAT_S = 0.5  # EPISODE_START is sent again after this long without a ready


@dataclass
class LoopStats:
    """Timing of the exchange, for real-time mode (docs/protocol.md)."""

    frames: int = 0
    first_frame_at: float | None = None
    last_frame_at: float | None = None
    rtt_s: list[float] = field(default_factory=list)  # command sent -> its sensor frame
    missed_deadlines: int = 0  # frames sampled before our command for them arrived
    watchdog_trips: int = 0
    resends: int = 0  # lockstep commands sent again after no answer
    sample_gaps: int = 0  # real time: sample numbers skipped (frames the robot dropped)

    def summary(self) -> dict:
        span = (self.last_frame_at or 0) - (self.first_frame_at or 0)
        rtt = np.array(self.rtt_s) if self.rtt_s else np.array([np.nan])
        return {
            "frames": self.frames,
            "rate_hz": (self.frames - 1) / span if span > 0 else float("nan"),
            "rtt_p50_ms": float(np.percentile(rtt, 50) * 1e3),
            "rtt_p99_ms": float(np.percentile(rtt, 99) * 1e3),
            "missed_deadlines": self.missed_deadlines,
            "watchdog_trips": self.watchdog_trips,
            "resends": self.resends,
            "sample_gaps": self.sample_gaps,
        }


# What an INFO may say (docs/protocol.md, "INFO"): any other value is refused at the hello.
SENSOR_COUNTS = range(5, 33)  # the line followers there are: 5 to 32 sensors
TS_US = range(1000, 100_001)  # a sampling period of 1 ms to 100 ms
KNOWN_CAPABILITIES = m.CAP_GROUND_TRUTH | m.CAP_LOCKSTEP | m.CAP_OPERATOR


def info_problem(info: m.Info) -> str:
    """'' for an INFO the bench accepts, else what is wrong with it."""
    if info.version != m.PROTOCOL_VERSION:
        return f"says protocol version {info.version}; this bench speaks {m.PROTOCOL_VERSION}"
    if info.sensor_count not in SENSOR_COUNTS:
        return (
            f"reports {info.sensor_count} sensors; the bench takes"
            f" {SENSOR_COUNTS.start} to {SENSOR_COUNTS.stop - 1}"
        )
    if info.ts_us not in TS_US:
        return (
            f"reports a sampling period of {info.ts_us} us; the bench takes"
            f" {TS_US.start} to {TS_US.stop - 1} us"
        )
    if info.capabilities & ~KNOWN_CAPABILITIES:
        return (
            f"sets capability bits {info.capabilities & ~KNOWN_CAPABILITIES:#04x}, which"
            f" version {m.PROTOCOL_VERSION} does not define (it defines"
            f" {KNOWN_CAPABILITIES:#04x})"
        )
    raw = info.identity.encode("utf-8")
    if "\ufffd" in info.identity or len(raw) > IDENTITY_BYTES:
        return f"identity is not UTF-8 text of at most {IDENTITY_BYTES} bytes"
    if any(ord(c) < 0x20 or ord(c) == 0x7F for c in info.identity):
        return f"identity {info.identity!r} has control characters"
    return ""


class ProtocolDevice(Device):
    def __init__(
        self,
        link: Link | None,
        kind: str,
        link_timeout_s: float = LINK_TIMEOUT_S,
        now: Now = WALL_NOW,
    ) -> None:
        # None until open() for a transport that makes its link as it opens (serial, CAN)
        self.link: Link | None = link
        self.kind = kind
        self.now = now  # the clock of timeouts and loop statistics (the link's)
        self.link_timeout_s = link_timeout_s
        self.seq = 0
        self.lockstep = True
        self.operator = False
        self.loop = LoopStats()
        self.info: DeviceInfo | None = None
        self._sample = 0  # the sample our next command answers
        self._seen_sample = 0  # the last sample number received
        self._pending: deque = deque()
        self.tap = None  # handed to the link: sees the raw traffic (logging)

    @property
    def name(self) -> str:
        return self.link.name

    def next_seq(self) -> int:
        """The seq of the bench's next message (from 1, wrapping at 65535)."""
        self.seq = (self.seq + 1) & 0xFFFF
        return self.seq

    def _wait(self, want, timeout: float, what: str):
        """Messages until one satisfies want(msg), in order of arrival; the ones
        before it are dropped, the ones after it kept for the next call.
        Device errors are raised."""
        deadline = self.now() + timeout
        while True:
            while self._pending:
                msg = self._pending.popleft()
                if isinstance(msg, m.Error):
                    self._device_error(msg)
                elif want(msg):
                    return msg
            left = deadline - self.now()
            if left <= 0:
                raise LinkLost(
                    f"{self.name}: {what} did not come within {timeout * 1000:.0f} ms"
                    + self._noise_hint()
                )
            self._pending.extend(self.link.receive(left))

    def _noise_hint(self) -> str:
        s = self.link.stats
        if s.errors:
            return (
                f" ({s.errors} damaged frames received: {s.crc_errors} CRC, {s.cobs_errors}"
                f" COBS, {s.malformed} malformed, {s.overruns} overruns;"
                f" check the baud rate and the wiring)"
            )
        return ""

    def _device_error(self, msg: m.Error) -> None:
        if msg.code == m.ERR_WATCHDOG:
            self.loop.watchdog_trips += 1
            return
        if msg.code == m.ERR_BUSY:  # "busy: another bench is connected", said as sent
            self.refused = True
            raise SessionRefused(f"{self.name}: {msg.describe()}")
        if msg.code == m.ERR_VERSION:
            self.refused = True
            raise SessionRefused(f"{self.name}: the robot refused the protocol: {msg.describe()}")
        raise DeviceFault(f"{self.name}: the robot reported {msg.describe()}")

    # -- lifecycle -------------------------------------------------------------
    def open(self) -> DeviceInfo:
        self.link.tap = self.tap
        for _ in range(HELLO_TRIES):
            self.link.send(m.Hello(self.next_seq()))
            try:
                info = self._wait(
                    lambda x: isinstance(x, m.Info), HELLO_TIMEOUT_S, "an answer to hello"
                )
            except LinkLost:
                continue
            problem = info_problem(info)
            if problem:
                raise ProtocolViolation(f"{self.name}: the robot's INFO {problem}")
            self.lockstep = bool(info.capabilities & m.CAP_LOCKSTEP)
            self.operator = bool(info.capabilities & m.CAP_OPERATOR)
            self.info = DeviceInfo(
                self.kind,
                info.identity,
                info.sensor_count,
                info.ts_us / 1e6,
                bool(info.capabilities & m.CAP_GROUND_TRUTH),
                self.operator,
            )
            return self.info
        raise LinkLost(
            f"{self.name}: no answer to hello after {HELLO_TRIES} tries"
            f" ({HELLO_TRIES * HELLO_TIMEOUT_S:.1f} s); is the robot powered, on this"
            f" port, at this baud rate?" + self.hello_hint() + self._noise_hint()
        )

    def hello_hint(self) -> str:
        """More to say when the hello went unanswered, for a transport that knows more."""
        return ""

    def start_episode(self, reverse: bool, seed: int) -> SensorFrame:
        # The first frame of an episode (sample 0, answering no command) also
        # proves the robot ready if its EPISODE_READY was lost on the way.
        first_frame = lambda x: isinstance(x, m.Sensor) and x.sample == 0 and x.cmd_seq == 0  # noqa: E731
        timeout = self.operator_wait_s if self.operator else READY_TIMEOUT_S
        deadline = self.now() + timeout
        while True:
            self._pending.clear()
            self.link.send(m.EpisodeStart(self.next_seq(), reverse, seed))
            try:
                got = self._wait(
                    lambda x: isinstance(x, m.EpisodeReady) or first_frame(x),
                    min(START_REPEAT_S, timeout),
                    "the robot's ready",
                )
                if not isinstance(got, m.Sensor):
                    got = self._wait(first_frame, self.link_timeout_s, "the first sensor frame")
                break
            except LinkLost:
                if self.now() < deadline:
                    continue
                if self.operator:
                    raise LinkLost(
                        f"{self.name}: no one started the robot within {timeout:g} s: place it"
                        f" on the start line, driving {'reversed' if reverse else 'forward'}"
                        f" (direction {int(reverse)}), and press its start button; --operator-wait"
                        f" gives a person longer"
                    ) from None
                raise
        self._sample = self._seen_sample = got.sample
        return self._frame(got, self.now())

    def exchange(self, command: MotorCommand) -> SensorFrame:
        self.send(command)
        return self.receive()

    def send(self, command: MotorCommand) -> None:
        self._duties = (m.duty_to_wire(command.left), m.duty_to_wire(command.right))
        self._started = self.now()
        self._send_command()

    def _send_command(self) -> None:
        self._seq_sent = self.next_seq()
        self.link.send(m.Command(self._seq_sent, *self._duties, self._sample))
        self._sent_at = self.now()

    def receive(self) -> SensorFrame:
        while True:
            seq, sent, started = self._seq_sent, self._sent_at, self._started
            if self.lockstep:
                want = lambda x, seq=seq: isinstance(x, m.Sensor) and x.cmd_seq == seq  # noqa: E731
                left_s = self.link_timeout_s - (sent - started)
                try:
                    frame = self._wait(want, min(RETRY_S, max(left_s, 0.0)), "a sensor frame")
                    break
                except LinkLost:
                    if sent - started + RETRY_S >= self.link_timeout_s:
                        raise LinkLost(
                            f"{self.name}: no sensor frame for"
                            f" {self.link_timeout_s * 1000:.0f} ms, {self.loop.resends}"
                            f" commands resent" + self._noise_hint()
                        ) from None
                    self.loop.resends += 1
                    self._send_command()
                    continue
            frame = self._wait(
                lambda x: isinstance(x, m.Sensor), self.link_timeout_s, "a sensor frame"
            )
            break
        self._check_sample(frame)
        if not self.lockstep:  # act on the newest sample, drop the ones queued behind it
            self._pending.extend(self.link.receive(0.0))
            while self._pending:
                msg = self._pending.popleft()
                if isinstance(msg, m.Sensor):
                    self._check_sample(msg)
                    frame = msg
                elif isinstance(msg, m.Error):
                    self._device_error(msg)
        now = self.now()
        if frame.cmd_seq == seq:
            self.loop.rtt_s.append(now - sent)
        elif not self.lockstep:
            self.loop.missed_deadlines += 1
        self._sample = frame.sample
        return self._frame(frame, now)

    def _check_sample(self, frame: m.Sensor) -> None:
        """The sample numbers a robot may send (docs/protocol.md, "Sample numbers"):
        in lockstep the answer to the command for sample k is sample k + 1; in
        real time each frame's number is past the last one's (numbers skipped
        are samples the robot dropped, counted), modulo 65536."""
        step = (frame.sample - self._seen_sample) & 0xFFFF
        if self.lockstep and step != 1:
            raise ProtocolViolation(
                f"{self.name}: sample numbers jumped from {self._seen_sample} to {frame.sample}:"
                f" in lockstep the answer to the command for sample {self._sample} is sample"
                f" {(self._sample + 1) & 0xFFFF}"
            )
        if step == 0 or step >= 0x8000:
            raise ProtocolViolation(
                f"{self.name}: sample numbers went from {self._seen_sample} back to"
                f" {frame.sample}: each frame's number must follow the last one's"
            )
        self.loop.sample_gaps += step - 1
        self._seen_sample = frame.sample

    def stop(self) -> None:
        if self.link is None:  # never opened
            return
        try:
            self.link.send(m.Stop(self.next_seq()))
        except LinkLost:
            pass

    def close(self) -> None:
        if self.link is not None:
            self.link.close()

    def set_tap(self, tap) -> None:
        self.tap = tap  # kept for a link opened later (see open)
        if self.link is not None:
            self.link.tap = tap

    def _frame(self, s: m.Sensor, now: float) -> SensorFrame:
        self.loop.frames += 1
        if self.loop.first_frame_at is None:
            self.loop.first_frame_at = now
        self.loop.last_frame_at = now
        truth = GroundTruth(*s.truth) if s.truth is not None else None
        return SensorFrame(s.seq, s.time_us / 1e6, s.sensors, s.markers, truth)
