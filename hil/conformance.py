"""A robot checked against docs/protocol.md, clause by clause: what
`hil check-robot` runs. Each check drives the robot through one situation
(the hello, an episode's start, a step, a resent command, a stale command,
garbage on the line, the watchdog, a stop) over the device's own link and
says whether the robot did what the document asks."""

from __future__ import annotations

import os
import sys
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from devices.device import DeviceError
from devices.protocol import messages as m
from devices.transports.serial_link import SerialLink

ANSWER_S = 0.25  # a lockstep answer, or a real-time sample, comes within this
# the robot's 200 ms watchdog, with room for the link and for a robot whose
# clock waits a while for the bench (hil fil's firmware loop holds it 1 s)
WATCHDOG_WAIT_S = 1.6
REALTIME_SAMPLES = 8  # frames a real-time robot is watched (and answered) for
HEARTBEAT_WAIT_S = 1.2  # two of the robot's 0.5 s heartbeat periods and some
WATCHDOG_DUTY = 1000  # 0.1 duty on the wire: the one command that moves the robot


# The clauses, in the order they are checked (SAMPLES: a real-time robot's STEP)
HELLO = "answers HELLO with a valid INFO"
HEARTBEAT = "sends HEARTBEAT outside an episode"
START = "starts an episode: EPISODE_READY, then SENSOR sample 0"
STEP = "steps once for the COMMAND of its sample, answering with the next"
SAMPLES = "samples on its own clock, numbering each frame on from the last"
RESEND = "answers a resent COMMAND with its latest SENSOR, not a second step"
STALE = "ignores a COMMAND for any other sample"
GARBAGE = "resynchronises after garbage on the line"
WATCHDOG = "stops the motors and sends ERROR 4 after 200 ms without a COMMAND"
STOP = "leaves the episode on STOP (a COMMAND after it is ERROR 3)"
HELLO_SECTION = "The exchange 1; What the bench accepts in INFO"


@dataclass(frozen=True)
class Verdict:
    clause: str  # what the document asks, in a few words
    section: str  # where docs/protocol.md says it
    outcome: str  # "kept", "broken" or "not applicable"
    detail: str = ""

    def as_dict(self) -> dict:
        return dict(self.__dict__)


class Session:
    """The robot's side seen through its link: messages in order, sends with
    the bench's own sequence numbers."""

    def __init__(self, device) -> None:
        self.device = device
        self.link = device.link
        self.errors: list[m.Error] = []  # every ERROR the robot sent, in order
        self.pending: deque = deque()  # received, not yet looked at

    def send(self, msg_type, *body) -> int:
        seq = self.device.next_seq()
        self.link.send(msg_type(seq, *body))
        return seq

    def _take(self, timeout: float) -> None:
        got = self.link.receive(timeout)
        self.errors.extend(x for x in got if isinstance(x, m.Error))
        self.pending.extend(got)

    def wait_for(self, want: Callable[[object], bool], timeout: float):
        """The first message satisfying want within timeout, or None; the
        ones before it are dropped, the ones after it kept."""
        deadline = self.device.now() + timeout
        while True:
            while self.pending:
                msg = self.pending.popleft()
                if want(msg):
                    return msg
            left = deadline - self.device.now()
            if left <= 0:
                return None
            self._take(left)

    def quiet(self, seconds: float) -> list:
        """What was pending and everything the robot sends in the next `seconds`."""
        deadline = self.device.now() + seconds
        while (left := deadline - self.device.now()) > 0:
            self._take(left)
        got = list(self.pending)
        self.pending.clear()
        return got


def sensor(sample: int | None = None, cmd_seq: int | None = None) -> Callable[[object], bool]:
    return lambda x: (
        isinstance(x, m.Sensor)
        and (sample is None or x.sample == sample)
        and (cmd_seq is None or x.cmd_seq == cmd_seq)
    )


def check_robot(device, start_wait_s: float = 30.0) -> list[Verdict]:
    """Every clause, in order, for a device that speaks the protocol (a
    ProtocolDevice, or one in front of it: its link and seq pass through); a
    clause that cannot be reached (no hello, no episode) makes the later ones
    not applicable."""
    verdicts: list[Verdict] = []
    add = verdicts.append
    try:
        info = device.open()
    except DeviceError as exc:
        add(Verdict(HELLO, HELLO_SECTION, "broken", str(exc)))
        return verdicts + _unreached("no hello")
    mode = "lockstep" if device.lockstep else "real time"
    add(
        Verdict(
            HELLO,
            HELLO_SECTION,
            "kept",
            f"{info.identity!r}: {info.sensor_count}"
            f" sensors, Ts {info.ts_s * 1e3:g} ms, {mode}"
            f"{', operator' if device.operator else ''}",
        )
    )
    s = Session(device)
    heartbeat = s.wait_for(lambda x: isinstance(x, m.Heartbeat), HEARTBEAT_WAIT_S)
    add(
        Verdict(
            HEARTBEAT,
            "The robot's watchdog",
            "kept" if heartbeat else "broken",
            "" if heartbeat else f"none within {HEARTBEAT_WAIT_S:g} s",
        )
    )
    start_seq = s.send(m.EpisodeStart, False, 0)
    # info, not the wire's hello: a robot whose start button this process
    # presses itself (the firmware in the loop) needs no person
    wait = start_wait_s if info.operator else 2.0
    if info.operator:
        print(
            f"check-robot: place the robot at the start and press its start button"
            f" (waiting {wait:g} s)",
            file=sys.stderr,
            flush=True,
        )
    first = s.wait_for(sensor(sample=0), wait)
    if first is None:
        add(
            Verdict(
                START,
                "The exchange 2",
                "broken",
                f"no SENSOR of sample 0 within {wait:g} s of EPISODE_START seq {start_seq}",
            )
        )
        return verdicts + _unreached("no episode")
    add(
        Verdict(
            START,
            "The exchange 2",
            "kept" if first.cmd_seq == 0 else "broken",
            "" if first.cmd_seq == 0 else f"sample 0 carries cmd_seq {first.cmd_seq}, not 0",
        )
    )
    sample = _lockstep_checks(s, add) if device.lockstep else _realtime_checks(s, add)
    _watchdog_check(s, add, sample)
    _stop_check(s, add)
    return verdicts


def _lockstep_checks(s: Session, add) -> int:
    """The lockstep clauses; the robot's sample number after them."""
    seq = s.send(m.Command, 0, 0, 0)
    one = s.wait_for(sensor(cmd_seq=seq), ANSWER_S)
    ok = one is not None and one.sample == 1
    add(
        Verdict(
            STEP,
            "The exchange 3; Sample numbers",
            "kept" if ok else "broken",
            "" if ok else ("no answer" if one is None else f"answered with sample {one.sample}"),
        )
    )
    if not ok:
        return 0 if one is None else one.sample
    again = s.send(m.Command, 0, 0, 0)  # the host lost the answer: the same sample
    repeat = s.wait_for(sensor(cmd_seq=again), ANSWER_S)
    ok = repeat is not None and repeat.sample == 1
    add(
        Verdict(
            RESEND,
            "The exchange 3 (lockstep)",
            "kept" if ok else "broken",
            ""
            if ok
            else (
                "no answer"
                if repeat is None
                else f"answered with sample {repeat.sample}, not 1 again"
            ),
        )
    )
    stale = s.send(m.Command, 0, 0, (1 - 5) & 0xFFFF)  # a command for a sample long past
    moved = [x for x in s.quiet(0.1) if isinstance(x, m.Sensor) and x.cmd_seq == stale]
    add(
        Verdict(
            STALE,
            "What a robot does: a COMMAND for another sample",
            "kept" if not moved else "broken",
            "" if not moved else f"answered it with sample {moved[0].sample}",
        )
    )
    if not _garbage(s, add):
        return 1
    seq = s.send(m.Command, 0, 0, 1)
    two = s.wait_for(sensor(cmd_seq=seq), ANSWER_S)
    ok = two is not None and two.sample == 2
    add(
        Verdict(
            GARBAGE,
            "Framing (serial)",
            "kept" if ok else "broken",
            "" if ok else "no answer to the next COMMAND",
        )
    )
    return 2 if ok else 1


def _garbage(s: Session, add) -> bool:
    """200 random bytes, then a delimiter, on a byte-stream link; False (and
    the clause not applicable) on another kind of link."""
    if not isinstance(s.link, SerialLink):
        add(Verdict(GARBAGE, "Framing (serial)", "not applicable", "not a byte stream"))
        return False
    s.link.send_bytes(bytes(b for b in os.urandom(200) if b) + b"\x00")
    return True


def _realtime_checks(s: Session, add) -> int:
    """The real-time clauses; the newest sample number seen."""
    samples = []  # answered as a bench would, at zero duty
    s.send(m.Command, 0, 0, 0)  # sample 0's answer
    while len(samples) < REALTIME_SAMPLES:
        frame = s.wait_for(sensor(), ANSWER_S)
        if frame is None:
            break
        samples.append(frame.sample)
        s.send(m.Command, 0, 0, frame.sample)
    forward = len(samples) >= 2 and all(
        ((b - a) & 0xFFFF) in range(1, 0x8000) for a, b in zip(samples, samples[1:])
    )
    add(
        Verdict(
            SAMPLES,
            "The exchange 3; Sample numbers",
            "kept" if forward else "broken",
            f"samples {samples[:6]}{'...' if len(samples) > 6 else ''}",
        )
    )
    for clause in (RESEND, STALE):
        add(Verdict(clause, "The exchange 3 (lockstep)", "not applicable", "a real-time robot"))
    newest = samples[-1] if samples else 0
    if not _garbage(s, add):
        return newest
    # answered on: a robot that lost the command in the garbage applies a later one
    after, applied = {s.send(m.Command, 0, 0, newest)}, None
    for _ in range(REALTIME_SAMPLES):
        frame = s.wait_for(sensor(), ANSWER_S)
        if frame is None:
            break
        newest = frame.sample
        if frame.cmd_seq in after:
            applied = frame
            break
        after.add(s.send(m.Command, 0, 0, frame.sample))
    add(
        Verdict(
            GARBAGE,
            "Framing (serial)",
            "kept" if applied else "broken",
            ""
            if applied
            else f"no frame applied a COMMAND sent after it in {REALTIME_SAMPLES} samples",
        )
    )
    return newest


def _watchdog_check(s: Session, add, sample: int) -> None:
    # the watchdog stops motors that run: one COMMAND at a low duty, then none
    s.send(m.Command, WATCHDOG_DUTY, WATCHDOG_DUTY, sample)
    tripped = (
        s.wait_for(lambda x: isinstance(x, m.Error) and x.code == m.ERR_WATCHDOG, WATCHDOG_WAIT_S)
        is not None
    )
    add(
        Verdict(
            WATCHDOG,
            "The robot's watchdog",
            "kept" if tripped else "broken",
            "" if tripped else f"no ERROR 4 within {WATCHDOG_WAIT_S:g} s",
        )
    )


def _stop_check(s: Session, add) -> None:
    s.send(m.Stop)
    s.quiet(0.05)
    before = len(s.errors)
    s.send(m.Command, 0, 0, 0)
    s.quiet(0.15)
    refused = any(e.code == m.ERR_BAD_STATE for e in s.errors[before:])
    add(
        Verdict(
            STOP,
            "The exchange 4; Messages: code",
            "kept" if refused else "broken",
            "" if refused else "no ERROR 3 for a COMMAND after STOP",
        )
    )


def _unreached(why: str) -> list[Verdict]:
    later = [HEARTBEAT, START, STEP, RESEND, STALE, GARBAGE, WATCHDOG, STOP]
    if why == "no episode":
        later = later[2:]
    return [Verdict(c, "", "not applicable", why) for c in later]
