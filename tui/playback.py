"""Playing a log back: the frames of a log as a timeline the views can show,
with pause, step, seek and speed. The frames and commands are the log's;
the segments, time and reward shown with each are the judge's, recomputed
from them by the same driver as `hil replay` (hil.offline.replay, hil.judge).

A log is read through once to index its episodes (their verdicts, their
frame counts and the chunks their frames are in); an episode's frames are
read again when the playback reaches it, so a log of any size plays in the
memory of a few episodes."""

from __future__ import annotations

import bisect
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

from devices.device import MotorCommand, SensorFrame
from hil.offline.replay import EpisodeReader, ReplayedEpisode, frames_again, replayed
from logs.reader import LogStream


@dataclass
class Moment:
    frame: SensorFrame
    command: MotorCommand | None
    episode: int  # counted from 1 through the log
    segments: int
    t: float
    reward: float


def moments(episode: ReplayedEpisode, number: int) -> list[Moment]:
    """An episode's judged frames in order, each with the command that led to it."""
    out, previous = [], None
    for k, step in enumerate(episode.steps):
        command = None
        if previous is not None and previous.left is not None:
            command = MotorCommand(k, previous.left, previous.right)
        out.append(Moment(step.frame, command, number, step.segments, step.t_s, step.reward))
        previous = step
    return out


@dataclass
class _Indexed:
    key: tuple[int, int]
    start: dict
    end: dict | None
    chunks: tuple[int, int]
    frames: int


class Timeline:
    """Every judged frame of a log in order, as a sequence of Moments; only
    the episodes near the one being shown are held."""

    CACHED = 3

    def __init__(self, path: str | Path, progress=None) -> None:
        """`progress(position, size)` is called as the log is read through."""
        self.log = LogStream(path)
        reader = EpisodeReader(self.log, side=("/link",))
        self.episodes: list[_Indexed] = []
        self._starts: list[int] = []  # the index of each episode's first moment
        self._held: OrderedDict[int, list[Moment]] = OrderedDict()
        total = 0
        for ep in reader:
            number = len(self.episodes)
            self.episodes.append(_Indexed(ep.key, ep.start, ep.recorded, ep.chunks, len(ep)))
            self._starts.append(total)
            total += len(ep)
            if number < self.CACHED:
                self._keep(number, moments(ep, number + 1))
            if progress is not None:
                progress(self.log.position, self.log.size)
        self._rules = reader.rules() if self.episodes else None
        self.total = total
        self.links = reader.side["/link"]  # one per evaluated episode, as logged
        self.metadata = self.log.metadata
        self.path = self.log.path

    def __len__(self) -> int:
        return self.total

    def __getitem__(self, i: int) -> Moment:
        if not 0 <= i < self.total:
            raise IndexError(i)
        number = bisect.bisect_right(self._starts, i) - 1
        return self._episode(number)[i - self._starts[number]]

    def _episode(self, number: int) -> list[Moment]:
        held = self._held.get(number)
        if held is None:
            e = self.episodes[number]
            frames, commands = frames_again(self.log, e.key, e.chunks)
            ep = replayed(e.key, e.start, e.end, frames, commands, *self._rules)
            held = self._keep(number, moments(ep, number + 1))
        self._held.move_to_end(number)
        return held

    def _keep(self, number: int, shown: list[Moment]) -> list[Moment]:
        self._held[number] = shown
        while len(self._held) > self.CACHED:
            self._held.popitem(last=False)
        return shown


class Player:
    """A position in a timeline, moved by a clock, steps and seeks."""

    def __init__(self, moments: list[Moment], ts_s: float) -> None:
        self.moments, self.ts = moments, ts_s
        self.position = 0
        self.speed = 1.0
        self.paused = False
        self._carry = 0.0

    @property
    def current(self) -> Moment | None:
        return self.moments[self.position] if self.moments else None

    def tick(self, wall_s: float) -> None:
        if self.paused or not self.moments:
            return
        self._carry += wall_s * self.speed / self.ts
        steps = int(self._carry)
        self._carry -= steps
        self.position = min(self.position + steps, len(self.moments) - 1)

    def step(self, frames: int = 1) -> None:
        self.paused = True
        self.position = min(max(self.position + frames, 0), max(len(self.moments) - 1, 0))

    def seek(self, seconds: float) -> None:
        self.position = min(
            max(self.position + round(seconds / self.ts), 0), max(len(self.moments) - 1, 0)
        )

    def faster(self) -> None:
        self.speed = min(self.speed * 2, 64.0)

    def slower(self) -> None:
        self.speed = max(self.speed / 2, 1 / 16)
