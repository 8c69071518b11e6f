"""Re-computing every episode of a log from its frames and commands alone."""
from __future__ import annotations

import base64
import json
from dataclasses import dataclass

import numpy as np

from devices.protocol import can_codec
from devices.device import GroundTruth, SensorFrame
from devices.protocol import messages as m
from devices.protocol.framing import Deframer
from hil.judge import EpisodeResult, Judge, operator_verdict
from hil.rules import DEVICE_ENDS, ArrayGeometry, EpisodeRules, EpisodeState

# ends that the rules do not make, which a replay takes from the record
OUTSIDE_ENDS = DEVICE_ENDS
TEXT_RULES = ("judge",)        # the rules' fields that are text
from logs.reader import LogContents, LogError


@dataclass
class EpisodeCheck:
    run: int
    episode: int
    try_no: int | None
    direction: str
    recorded: dict | None         # the end event as logged (None: the log breaks off first)
    frames: int
    segments: int
    time_s: float
    score: float
    total_reward: float
    end: str
    damaged: bool = False         # some of its messages were in a chunk the reader skipped

    @property
    def matches(self) -> bool | None:
        if self.recorded is None or self.damaged:
            return None
        r = self.recorded
        return bool(r["segments"] == self.segments and r["end"] == self.end
                    and np.isclose(r["score"], self.score, rtol=0, atol=1e-9)
                    and np.isclose(r["total_reward"], self.total_reward, rtol=1e-12, atol=1e-9))

    def as_dict(self) -> dict:
        return {"run": self.run, "episode": self.episode, "try": self.try_no,
                "direction": self.direction, "frames": self.frames, "segments": self.segments,
                "time_s": self.time_s, "score": self.score, "total_reward": self.total_reward,
                "end": self.end, "recorded": self.recorded, "damaged": self.damaged,
                "matches": self.matches}


# what a message of the wrong shape raises somewhere in the replay
MALFORMED = (KeyError, TypeError, ValueError, IndexError, AttributeError)


def malformed(path, exc: Exception) -> str:
    """The message for a log whose messages are not in the shape hil writes."""
    return (f"{path}: its messages are not in the shape hil writes ({type(exc).__name__}: {exc});"
            f" was it edited, or written by another program?")


def rules_of(log: LogContents) -> tuple[EpisodeRules, ArrayGeometry]:
    meta = log.metadata.get("rules")
    if meta is None:
        run = log.metadata.get("run", {})
        if run.get("perspective") == "robot":
            raise LogError(f"{log.path}: a log of the robot's side ({run.get('command', 'robot')}):"
                           f" it holds the traffic on the wire, not judged episodes; check it"
                           f" with hil replay --wire, or replay the bench's own log")
        if not log.complete:
            raise LogError(f"{log.path}: the file was cut short before its run's rules were"
                           f" recorded: nothing to replay")
        raise LogError(f"{log.path}: no 'rules' metadata: not a log of a bench run")
    # metadata holds strings as they are and everything else as JSON
    values = {k: v if k in TEXT_RULES else json.loads(v) for k, v in meta.items()}
    geometry = ArrayGeometry(np.array(values.pop("lateral_m"), float), float(values.pop("ahead_m")))
    return EpisodeRules.make(**values), geometry


@dataclass
class Step:
    """One frame of a logged episode, replayed through the rules."""

    frame: SensorFrame
    segments: int             # credited once this frame was judged
    t_s: float                # episode time at this frame
    error: float
    seen: bool
    sensors: np.ndarray       # (count,) bool
    markers: np.ndarray       # (2,) bool
    left: float | None        # the command that followed this frame (None: the last frame)
    right: float | None
    reward: float             # of the transition into this frame (0 for the first)


@dataclass
class ReplayedEpisode:
    key: tuple[int, int]
    start: dict
    recorded: dict | None
    steps: list[Step]
    judge: Judge
    damaged: bool = False     # frames or commands of it were lost with a damaged chunk

    @property
    def state(self) -> EpisodeState:
        return self.judge.state

    @property
    def total_reward(self) -> float:
        return self.judge.total_reward

    @property
    def end(self) -> str:
        if self.recorded is not None and self.recorded["end"] in OUTSIDE_ENDS:
            return self.recorded["end"]   # the link or a person, not the rules, ended it
        return self.judge.end

    def verdict(self) -> EpisodeResult:
        """The episode's result recomputed; under the operator judge the
        segments are the person's, as recorded (nothing else knows them)."""
        result = self.judge.result(self.start["direction"], end=self.end)
        if self.judge.rules.judge == "operator" and self.recorded is not None:
            result = operator_verdict(result, int(self.recorded["segments"]), self.judge.rules.segments)
        return result


def replay_episodes(log: LogContents) -> list[ReplayedEpisode]:
    """Every episode of the log, re-run through the rules from its frames and
    commands alone."""
    rules, geometry = rules_of(log)
    starts = {(e["run"], e["episode"]): e for e in log.topic("/episode") if e["event"] == "start"}
    ends = {(e["run"], e["episode"]): e for e in log.topic("/episode") if e["event"] == "end"}
    spans = _episode_spans(log)
    frames: dict = {}
    for f in log.topic("/sensor"):
        frames.setdefault((f["run"], f["episode"]), []).append(f)
    commands: dict = {}
    for c in log.topic("/command"):
        commands.setdefault((c["run"], c["episode"]), []).append(c)
    out = []
    for key, start in starts.items():
        fs, cs = frames.get(key, []), commands.get(key, [])
        if not fs:
            continue
        judge = Judge(rules, geometry)
        state, steps = judge.state, []
        for k, f in enumerate(fs):
            frame = logged_frame(f)
            reward = 0.0
            if k == 0:
                judge.begin(frame, bool(start.get("reverse", False)))
            else:
                if k - 1 >= len(cs) or not judge.running:
                    break
                reward = judge.update(frame, cs[k - 1]["left"], cs[k - 1]["right"])
            nxt = cs[k] if k < len(cs) else None
            steps.append(Step(frame, int(state.segments[0]), float(state.t[0]),
                              float(state.error[0]), bool(state.seen[0]), judge.sensors[0],
                              judge.markers[0], None if nxt is None else nxt["left"],
                              None if nxt is None else nxt["right"], reward))
        out.append(ReplayedEpisode(key, start, ends.get(key), steps, judge,
                                   log.lost_between(*spans[key])))
    return out


def _episode_spans(log: LogContents) -> dict[tuple[int, int], tuple[int, int]]:
    """Each episode's log-time span, from its start event to its end event (to
    the next start when the end event is missing): what a damaged chunk that
    overlaps it may have taken from it."""
    events = [(t, e) for t, e in log.messages.get("/episode", []) if e["event"] in ("start", "end")]
    starts = sorted((t, (e["run"], e["episode"])) for t, e in events if e["event"] == "start")
    ends = {(e["run"], e["episode"]): t for t, e in events if e["event"] == "end"}
    spans = {}
    for i, (t, key) in enumerate(starts):
        after = starts[i + 1][0] if i + 1 < len(starts) else 1 << 63
        spans[key] = (t, ends.get(key, after))
    return spans


def check_episodes(log: LogContents) -> list[EpisodeCheck]:
    out = []
    for ep in replay_episodes(log):
        r = ep.verdict()
        out.append(EpisodeCheck(ep.key[0], ep.key[1], ep.start["try"], ep.start["direction"],
                                ep.recorded, len(ep.steps), r.segments, r.time_s, r.score,
                                r.total_reward, r.end, ep.damaged))
    return out


def logged_frame(f: dict) -> SensorFrame:
    """A /sensor message as the frame it records."""
    truth = f["truth"]
    return SensorFrame(f["seq"], f["t_s"], f["sensors"], f["markers"],
                       None if truth is None else GroundTruth(**truth))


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

    @property
    def matches(self) -> bool:
        return not self.mismatches

    def as_dict(self) -> dict:
        return {**self.__dict__, "matches": self.matches}


SEQ_MODULO = 1 << 16


def unwrap_seq(seqs: list[int], near: int | None = None) -> list[int]:
    """16-bit sequence numbers as one count that does not wrap: each step is
    taken as the nearest one modulo 65536 (a repeat is 0, a small step back is
    negative), starting from the count nearest `near` (default: the first as is)."""
    out: list[int] = []
    last = near
    for seq in seqs:
        if last is None:
            last = seq
        else:
            last += (seq - last + SEQ_MODULO // 2) % SEQ_MODULO - SEQ_MODULO // 2
        out.append(last)
    return out


def check_wire(log: LogContents) -> WireCheck:
    """Re-decode the raw bytes of /wire with today's decoder and compare them
    with the decoded /sensor and /command channels."""
    wire = log.topic("/wire")
    if not wire:
        raise LogError(f"{log.path}: no raw traffic in this log (a run on the in-process"
                       f" simulator has no wire)")
    on_can = any(w["can_id"] is not None for w in wire)
    rx, tx = [], []
    if on_can:
        parts = {"rx": can_codec.Assembler(), "tx": can_codec.Assembler()}
        for w in wire:
            msg = parts[w["direction"]].feed(w["can_id"], base64.b64decode(w["data_b64"]))
            if msg is not None:
                (rx if w["direction"] == "rx" else tx).append(msg)
        damaged = parts["rx"].malformed + parts["tx"].malformed
        nbytes = {d: sum(len(base64.b64decode(w["data_b64"])) for w in wire if w["direction"] == d)
                  for d in ("rx", "tx")}
    else:
        streams = {d: b"".join(base64.b64decode(w["data_b64"]) for w in wire if w["direction"] == d)
                   for d in ("rx", "tx")}
        decoders = {d: Deframer() for d in streams}
        rx, tx = decoders["rx"].feed(streams["rx"]), decoders["tx"].feed(streams["tx"])
        damaged = decoders["rx"].stats.errors + decoders["tx"].stats.errors
        nbytes = {d: len(v) for d, v in streams.items()}
    # frames by their sequence number, unwrapped (it wraps at 65535 -> 0): a
    # duplicated frame repeats its seq; a sample the robot sent again after a
    # resent command has a seq of its own and is on the wire but not logged
    # (the bench had acted on the first one)
    # the emulator's log sees the link from the robot's end: it sends the frames
    robot_side = log.metadata.get("run", {}).get("perspective") == "robot"
    from_robot, from_bench = (tx, rx) if robot_side else (rx, tx)
    on_wire = [msg for msg in from_robot if isinstance(msg, m.Sensor)]
    wire_seqs = unwrap_seq([s.seq for s in on_wire])
    by_seq: dict = {}
    for seq, msg in zip(wire_seqs, on_wire):
        by_seq.setdefault(seq, msg)    # a reused seq is a duplicate: the bench kept the first
    samples = list(by_seq.values())
    logged = log.topic("/sensor")
    logged_seqs = unwrap_seq([f["seq"] for f in logged], wire_seqs[0] if wire_seqs else 0)
    mismatches = []
    for f, seq in zip(logged, logged_seqs):
        s = by_seq.get(seq)
        if s is None:
            mismatches.append(f"sensor frame seq {f['seq']} is logged but not on the wire")
        elif (s.sensors, s.markers, s.time_us) != (f["sensors"], f["markers"], round(f["t_s"] * 1e6)):
            mismatches.append(f"sensor frame seq {f['seq']} differs from its bytes")
    commands = [x for x in from_bench if isinstance(x, m.Command)]
    sent = {(m.duty_from_wire(c.left), m.duty_from_wire(c.right)) for c in commands}
    for c in log.topic("/command"):
        if (c["left"], c["right"]) not in sent:
            mismatches.append(f"command {c['seq']} ({c['left']}, {c['right']}) is not on the wire")
    return WireCheck(nbytes["rx"], nbytes["tx"], len(rx), len(tx), len(samples), len(logged),
                     len(commands), len(log.topic("/command")), damaged, mismatches[:20])
