"""Re-computing every episode of a log from its frames and commands alone."""

from __future__ import annotations

import json
import tempfile
from collections import OrderedDict, deque
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
import orjson

from devices.device import MARKER_LEFT, MARKER_RIGHT, SENSOR_BITS, GroundTruth, SensorFrame
from hil.judge import EpisodeResult, FrameArrays, Judge, JudgedFrames, operator_verdict
from hil.offline.lost_episodes import (
    END_OF_TIME,
    LostEpisode,
    SeenEpisodes,
    describe,
    lost_episodes,
    unexplained_text,
)
from hil.rules import ABORTED, DEVICE_ENDS, ArrayGeometry, EpisodeRules, EpisodeState

# ends that the rules do not make, which a replay takes from the record
OUTSIDE_ENDS = (*DEVICE_ENDS, ABORTED)
TEXT_RULES = ("judge",)  # the rules' fields that are text
from logs.reader import LogContents, LogError, LogStream, LostChunk


@dataclass
class EpisodeCheck:
    run: int
    episode: int
    try_no: int | None
    direction: str
    recorded: dict | None  # the end event as logged (None: the log breaks off first)
    frames: int
    segments: int
    time_s: float
    score: float
    total_reward: float
    end: str
    damaged: bool = False  # some of its messages were in a chunk the reader skipped
    # A person stopped it (recorded as aborted, or cut without an end in a log
    # closed whole): its record is of the frames up to the stop, and the frame
    # in flight then may be judged and not logged, so it is listed, not compared.
    aborted: bool = False

    @property
    def matches(self) -> bool | None:
        if self.recorded is None or self.damaged or self.aborted:
            return None
        r = self.recorded
        return bool(
            r["segments"] == self.segments
            and r["end"] == self.end
            and np.isclose(r["score"], self.score, rtol=0, atol=1e-9)
            and np.isclose(r["total_reward"], self.total_reward, rtol=1e-12, atol=1e-9)
        )

    def as_dict(self) -> dict:
        return {
            "run": self.run,
            "episode": self.episode,
            "try": self.try_no,
            "direction": self.direction,
            "frames": self.frames,
            "segments": self.segments,
            "time_s": self.time_s,
            "score": self.score,
            "total_reward": self.total_reward,
            "end": self.end,
            "recorded": self.recorded,
            "damaged": self.damaged,
            "aborted": self.aborted,
            "matches": self.matches,
        }


# what a message of the wrong shape raises somewhere in the replay
MALFORMED = (KeyError, TypeError, ValueError, IndexError, AttributeError)


def malformed(path, exc: Exception) -> str:
    """The message for a log whose messages are not in the shape hil writes."""
    return (
        f"{path}: its messages are not in the shape hil writes ({type(exc).__name__}: {exc});"
        f" was it edited, or written by another program?"
    )


def rules_of(log: LogStream | LogContents) -> tuple[EpisodeRules, ArrayGeometry]:
    meta = log.metadata.get("rules")
    if meta is None:
        run = log.metadata.get("run", {})
        if run.get("perspective") == "robot":
            raise LogError(
                f"{log.path}: a log of the robot's side ({run.get('command', 'robot')}):"
                f" it holds the traffic on the wire, not judged episodes; check it"
                f" with hil replay --wire, or replay the bench's own log"
            )
        if not log.complete:
            raise LogError(
                f"{log.path}: the file was cut short before its run's rules were"
                f" recorded: nothing to replay"
            )
        raise LogError(f"{log.path}: no 'rules' metadata: not a log of a bench run")
    # metadata holds strings as they are and everything else as JSON
    values = {k: v if k in TEXT_RULES else json.loads(v) for k, v in meta.items()}
    geometry = ArrayGeometry(np.array(values.pop("lateral_m"), float), float(values.pop("ahead_m")))
    return EpisodeRules.make(**values), geometry


@dataclass
class Step:
    """One frame of a logged episode, replayed through the rules."""

    frame: SensorFrame
    segments: int  # credited once this frame was judged
    t_s: float  # episode time at this frame
    error: float
    seen: bool
    sensors: np.ndarray  # (count,) bool
    markers: np.ndarray  # (2,) bool
    left: float | None  # the command that followed this frame (None: the last frame)
    right: float | None
    reward: float  # of the transition into this frame (0 for the first)


@dataclass
class ReplayedEpisode:
    key: tuple[int, int]
    start: dict
    recorded: dict | None
    frames: list[dict]  # the judged frames as logged (/sensor messages)
    arrays: FrameArrays
    judged: JudgedFrames
    judge: Judge
    damaged: bool = False  # frames or commands of it were lost with a damaged chunk
    telemetry: list[dict] | None = None  # its /telemetry, when the reader was asked for it
    chunks: tuple[int, int] = (0, 0)  # file offsets of the first and last chunk of its frames
    stopped: bool = False  # no end recorded, in a log closed whole: the run was stopped in it

    def __len__(self) -> int:
        return len(self.judged.t)

    @property
    def steps(self) -> list[Step]:
        """The judged frames one by one (for views that show a frame at a time)."""
        a, j, n = self.arrays, self.judged, len(self)
        return [
            Step(
                logged_frame(self.frames[k]),
                int(j.segments[k]),
                float(j.t[k]),
                float(j.error[k]),
                bool(j.seen[k]),
                a.sensors[k],
                a.markers[k],
                float(a.left[k]) if k < len(a.left) else None,
                float(a.right[k]) if k < len(a.right) else None,
                float(j.reward[k]),
            )
            for k in range(n)
        ]

    @property
    def state(self) -> EpisodeState:
        return self.judge.state

    @property
    def total_reward(self) -> float:
        return self.judge.total_reward

    @property
    def aborted(self) -> bool:
        return self.stopped or (self.recorded is not None and self.recorded["end"] == ABORTED)

    @property
    def end(self) -> str:
        if self.recorded is not None and self.recorded["end"] in OUTSIDE_ENDS:
            return self.recorded["end"]  # the link or a person, not the rules, ended it
        return ABORTED if self.stopped else self.judge.end

    def verdict(self) -> EpisodeResult:
        """The episode's result recomputed; under the operator judge the
        segments are the person's, as recorded (nothing else knows them)."""
        result = self.judge.result(self.start["direction"], end=self.end)
        if self.judge.rules.judge == "operator" and self.recorded is not None:
            result = operator_verdict(
                result, int(self.recorded["segments"]), self.judge.rules.segments
            )
        return result


def episode_arrays(frames: list[dict], commands: list[dict], count: int) -> FrameArrays:
    """/sensor and /command messages of one episode as the judge's arrays."""
    bits = np.array([f["sensors"] for f in frames], np.uint64)
    marks = np.array([f["markers"] for f in frames], np.int64)
    truths = [f["truth"] for f in frames]
    has = np.array([t is not None for t in truths], bool)
    progress = np.array([t["progress_m"] if t is not None else 0.0 for t in truths], float)
    off = np.array([t["off_track_m"] if t is not None else 0.0 for t in truths], float)
    return FrameArrays(
        ((bits[:, None] >> SENSOR_BITS[None, :count]) & np.uint64(1)).astype(bool),
        np.stack([(marks & MARKER_LEFT) != 0, (marks & MARKER_RIGHT) != 0], axis=1),
        np.array([f["t_s"] for f in frames], float),
        progress,
        off,
        has,
        np.array([c["left"] for c in commands], float),
        np.array([c["right"] for c in commands], float),
    )


@dataclass
class _Gathering:
    """An episode whose messages are still being read."""

    start: dict | None = None
    end: dict | None = None
    frames: list = field(default_factory=list)
    commands: list = field(default_factory=list)
    telemetry: list = field(default_factory=list)
    first_ns: int = 1 << 63
    last_ns: int = 0
    after_ns: int | None = None  # the next episode's first frame: its span's bound without an end
    chunks: tuple[int, int] | None = None  # file offsets of the chunks its frames are in
    done: bool = False  # another episode's frames have begun since its own
    prior_ns: int = 0  # the last log time read before it began: without its start
    # event read, its span reaches back to there

    def saw(self, t_ns: int) -> None:
        self.first_ns, self.last_ns = min(self.first_ns, t_ns), max(self.last_ns, t_ns)


class EventsOnly:
    """The end events of episodes logged without frames (training): counted,
    the first and last few kept for a summary, all spooled to a temporary
    file when `keep_all` (for --json), never held in memory."""

    SHOWN = 6

    def __init__(self, keep_all: bool = False) -> None:
        self.count = 0
        self.first: list[dict] = []
        self.last: deque = deque(maxlen=self.SHOWN)
        self._spool = tempfile.TemporaryFile() if keep_all else None

    def add(self, event: dict) -> None:
        self.count += 1
        if len(self.first) < self.SHOWN:
            self.first.append(event)
        else:
            self.last.append(event)
        if self._spool is not None:
            self._spool.write(orjson.dumps(event) + b"\n")

    def shown(self) -> list[dict]:
        """The first and the last few, in order."""
        return self.first + list(self.last)

    def all(self) -> Iterator[dict]:
        """Every one, in the order met (needs keep_all)."""
        self._spool.seek(0)
        for line in self._spool:
            yield orjson.loads(line)


class EpisodeReader:
    """The episodes of a log, each replayed through the rules as soon as all of
    it has been read: one chunk and the episodes being gathered are in memory,
    whatever the log's size.

    A bench records one episode's frames at a time (a robot drives one
    episode at a time; the trainer hands over a captured episode whole), so
    an episode's frames are complete once another episode's begin. Its end
    event may come before its frames (older logs: the bench wrote events
    first) or after them (training writes the events of many episodes in a
    block, and the best episode's frames at the end of the run), so an
    episode is replayed when both are in. End events of episodes with no
    frames (training) go to `events_only`; up to WAITING of them wait for
    frames that may follow. With `telemetry`, each episode's /telemetry (the
    controller's view of each command: a learner's action) comes too."""

    TOPICS = {"/episode", "/sensor", "/command"}
    WAITING = 100_000

    def __init__(
        self,
        source: LogStream | LogContents,
        keep_events: bool = False,
        telemetry: bool = False,
        side: tuple[str, ...] = (),
    ) -> None:
        self.source = source
        self.topics = self.TOPICS | ({"/telemetry"} if telemetry else set())
        self.side: dict[str, list[dict]] = {t: [] for t in side}  # other topics' messages, kept
        self._offset = 0
        self.events_only = EventsOnly(keep_events)
        self._rules: tuple[EpisodeRules, ArrayGeometry] | None = None
        self._open: dict[tuple[int, int], _Gathering] = {}
        self._waiting: OrderedDict[tuple[int, int], dict] = OrderedDict()  # ends without frames yet
        self._waiting_at: dict[
            tuple[int, int], tuple[int, int]
        ] = {}  # their (prior, own) log times
        self._held: dict[int, dict] = {}  # per run, the best-scoring end let go of (see _let_go)
        self._current: tuple[int, int] | None = None
        self._latest_ns = 0  # the newest log time of the episodes' messages read
        self.seen = SeenEpisodes()
        self._partly: list[tuple[tuple[int, int], str, int, int]] = []
        self.lost: list[LostEpisode] = []  # final after iterating: what damaged chunks took
        self.unexplained: list = []  # damaged chunks that took no episode (LostChunk)
        if isinstance(source, LogStream) and source.metadata:
            self.rules()  # a complete file: refuse a log without rules now

    def rules(self) -> tuple[EpisodeRules, ArrayGeometry]:
        if self._rules is None:
            self._rules = rules_of(self.source)
        return self._rules

    def __iter__(self) -> Iterator[ReplayedEpisode]:
        for found in self._chunks():
            self._take(found)
            yield from self._ready(final=False)
        yield from self._ready(final=True)
        if self._rules is None:
            self.rules()  # no episode needed them: a log without rules says so
        for key, event in self._waiting.items():
            prior, t = self._waiting_at.pop(key)
            # an end event alone, in a run whose episodes log their frames
            # (and start events): where a damaged chunk lies before it, back
            # to the message read before it, its start and frames were there
            if key[0] in self.seen.starts and self.source.lost_between(prior, t, self.topics):
                self._partly.append((key, "its frames lost", prior, t))
            else:
                self.events_only.add(event)
        for event in self._held.values():
            self.events_only.add(event)
        self._waiting.clear()
        self._held.clear()
        batch_training = self.source.metadata.get("run", {}).get("command") == "train"
        self.lost, self.unexplained = lost_episodes(
            self.seen, _lost_chunks(self.source), self._partly, not batch_training
        )

    def damage(self) -> list[str]:
        """After iterating: each episode the damaged chunks took, and each
        damaged chunk that took none, one line each."""
        span = self.source.span
        several_runs = len({e.run for e in self.lost} | set(self.seen.ranges)) > 1
        return [describe(e, span, several_runs) for e in self.lost] + [
            unexplained_text(c, span) for c in self.unexplained
        ]

    def _chunks(self) -> Iterator[dict[str, tuple[list[int], list[dict]]]]:
        """Each chunk's messages of TOPICS: their log times and payloads."""
        source = self.source
        if isinstance(source, LogContents):
            for topic, kept in self.side.items():
                kept.extend(source.topic(topic))
            yield {
                t: ([p[0] for p in pairs], [p[1] for p in pairs])
                for t in self.topics
                if (pairs := source.messages.get(t))
            }
            return
        for found in source.chunks(self.topics | self.side.keys()):
            self._offset = source.chunk_offset
            for topic, kept in self.side.items():
                if topic in found:
                    kept.extend(source.decode(topic, found.pop(topic)))
            yield {t: source.decode_timed(t, m) for t, m in found.items()}

    def _gathering(self, key: tuple[int, int]) -> _Gathering:
        g = self._open.get(key)
        if g is None:
            g = self._open[key] = _Gathering(prior_ns=self._latest_ns)
        return g

    def _take(self, found: dict[str, tuple[list[int], list[dict]]]) -> None:
        for topic in ("/sensor", "/command", "/telemetry"):
            times, payloads = found.get(topic, ((), ()))
            for key, a, b in _runs(payloads):
                if topic == "/sensor" and key != self._current:
                    if self._current in self._open:
                        before = self._open[self._current]
                        before.done, before.after_ns = True, times[a]
                    self._current = key
                g = self._gathering(key)
                if topic == "/sensor":
                    g.chunks = (g.chunks or (self._offset,))[:1] + (self._offset,)
                gathered = {"/sensor": g.frames, "/command": g.commands, "/telemetry": g.telemetry}
                gathered[topic].extend(payloads[a:b])
                g.saw(min(times[a:b]))
                g.saw(max(times[a:b]))
                self.seen.saw(*key, g.first_ns, g.last_ns)
                self._latest_ns = max(self._latest_ns, g.last_ns)
        times, events = found.get("/episode", ((), ()))
        for t, e in zip(times, events):
            key = (e["run"], e["episode"])
            self.seen.saw(*key, t, t)
            prior, self._latest_ns = self._latest_ns, max(self._latest_ns, t)
            if e["event"] == "start":
                self.seen.starts.add(key[0])
                g = self._gathering(key)
                g.start = e
                g.saw(t)
            elif e["event"] == "end":
                g = self._open.get(key)
                if g is not None:
                    g.end = e
                    g.saw(t)
                else:
                    self._waiting[key] = e
                    self._waiting_at[key] = (prior, t)
                    if len(self._waiting) > self.WAITING:
                        gone, event = self._waiting.popitem(last=False)
                        del self._waiting_at[gone]
                        self._let_go(gone, event)

    def _let_go(self, key: tuple[int, int], event: dict) -> None:
        """An end that waited too long for frames goes to events_only, but for
        each run the first end with the highest score so far is held back:
        the trainer logs the frames of each agent's best episode (the first
        with the highest score) at the end of the run."""
        held = self._held.get(key[0])
        if held is None or event["score"] > held["score"]:
            self._held[key[0]] = event
            event = held
        if event is not None:
            self.events_only.add(event)

    def _end_of(self, key: tuple[int, int], g: _Gathering) -> dict | None:
        if g.end is None:
            g.end = self._waiting.pop(key, None)
            self._waiting_at.pop(key, None)
        if g.end is None and self._held.get(key[0], {}).get("episode") == key[1]:
            g.end = self._held.pop(key[0])
        return g.end

    def _ready(self, final: bool) -> Iterator[ReplayedEpisode]:
        for key in [k for k, g in self._open.items() if g.frames and (g.done or final)]:
            g = self._open[key]
            if self._end_of(key, g) is None and not final:
                continue
            del self._open[key]
            yield self._replayed(key, g)
        if final:  # starts (and ends) of episodes whose frames never came
            for key, g in self._open.items():
                last = g.last_ns if g.end is not None else END_OF_TIME
                if g.start is not None and self.source.lost_between(g.first_ns, last, self.topics):
                    self._partly.append((key, "its frames lost", g.first_ns, last))
                elif g.end is not None:
                    self.events_only.add(g.end)
            self._open.clear()

    def _replayed(self, key: tuple[int, int], g: _Gathering) -> ReplayedEpisode:
        last = g.last_ns if g.end is not None else (g.after_ns or END_OF_TIME)
        first = g.first_ns if g.start is not None else min(g.prior_ns, g.first_ns)
        damaged = self.source.lost_between(first, last, self.topics)
        if damaged:
            self._partly.append((key, "some of its frames lost", first, last))
        return replayed(
            key,
            g.start,
            g.end,
            g.frames,
            g.commands,
            *self.rules(),
            damaged=damaged,
            stopped=g.end is None and self.source.complete and not damaged,
            telemetry=g.telemetry if "/telemetry" in self.topics else None,
            chunks=g.chunks or (0, 0),
        )


def _lost_chunks(source: LogStream | LogContents) -> list:
    """The damaged chunks; a LogContents edited by hand may give spans alone."""
    if source.lost_chunks or not source.lost:
        return source.lost_chunks
    return [LostChunk(a, b) for a, b in source.lost]


def replayed(
    key: tuple[int, int],
    start: dict | None,
    end: dict | None,
    frames: list[dict],
    commands: list[dict],
    rules: EpisodeRules,
    geometry: ArrayGeometry,
    **more,
) -> ReplayedEpisode:
    """One episode's logged frames and commands, judged."""
    start = start or {
        "run": key[0],
        "episode": key[1],
        "try": None,
        "direction": "?",
        "reverse": False,
    }
    arrays = episode_arrays(frames, commands, len(geometry.lateral_m))
    judge = Judge(rules, geometry)
    judged = judge.run_frames(arrays, bool(start.get("reverse", False)))
    return ReplayedEpisode(key, start, end, frames[: len(judged.t)], arrays, judged, judge, **more)


def frames_again(
    log: LogStream, key: tuple[int, int], chunks: tuple[int, int]
) -> tuple[list[dict], list[dict]]:
    """An episode's frames and commands read again from its chunks (the
    `chunks` of its ReplayedEpisode, after the log was read through once)."""
    frames, commands = [], []
    for found in log.again(chunks, {"/sensor", "/command"}):
        for topic, kept in (("/sensor", frames), ("/command", commands)):
            if topic in found:
                kept.extend(
                    p for p in log.decode(topic, found[topic]) if (p["run"], p["episode"]) == key
                )
    return frames, commands


def _runs(payloads: list[dict]) -> Iterator[tuple[tuple[int, int], int, int]]:
    """The runs of consecutive messages of one episode: (key, first, end)."""
    if not payloads:
        return
    runs = np.array([p["run"] for p in payloads], np.int64)
    episodes = np.array([p["episode"] for p in payloads], np.int64)
    cuts = np.flatnonzero((runs[1:] != runs[:-1]) | (episodes[1:] != episodes[:-1])) + 1
    bounds = [0, *cuts.tolist(), len(payloads)]
    for a, b in zip(bounds[:-1], bounds[1:]):
        yield (int(runs[a]), int(episodes[a])), a, b


def check_episode(ep: ReplayedEpisode) -> EpisodeCheck:
    r = ep.verdict()
    return EpisodeCheck(
        ep.key[0],
        ep.key[1],
        ep.start["try"],
        ep.start["direction"],
        ep.recorded,
        len(ep),
        r.segments,
        r.time_s,
        r.score,
        r.total_reward,
        r.end,
        ep.damaged,
        ep.aborted,
    )


def logged_frame(f: dict) -> SensorFrame:
    """A /sensor message as the frame it records."""
    truth = f["truth"]
    return SensorFrame(
        f["seq"],
        f["t_s"],
        f["sensors"],
        f["markers"],
        None if truth is None else GroundTruth(**truth),
    )
