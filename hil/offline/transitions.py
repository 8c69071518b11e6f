"""Transitions rebuilt from logs: what offline retraining and export use.

Every logged episode is replayed through the rules (hil.offline.replay); transition k
goes from frame k, through the command that followed it, to frame k+1, with
the reward of eq (25) recomputed from the frames. Logs are read one after
the other and episode by episode (`LogEpisodes`), so a night of logs goes
through in the memory of one episode.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hil.errors import UsageError
from hil.offline.replay import MALFORMED, EpisodeReader, ReplayedEpisode, malformed
from hil.progress import ReadingProgress
from hil.rules import TERMINAL_ENDS
from logs.reader import LogError, LogStream

NO_ACTION = -1  # a frame whose controller logged no discrete action


@dataclass
class EpisodeTransitions:
    """One episode's transitions."""

    source: str  # "LOG#run/episode"
    end: str
    observations: np.ndarray  # (n, count + 4): sensors, 2 markers, error, seen
    next_observations: np.ndarray
    actions: np.ndarray  # (n, 2): left and right duty
    rewards: np.ndarray  # (n,)
    terminations: np.ndarray  # (n,) bool: the episode ended by the rules here
    truncations: np.ndarray  # (n,) bool: cut here (time limit, link, log end)
    action_index: np.ndarray  # (n, 2): the learner's action per motor, NO_ACTION if not logged
    episode: ReplayedEpisode

    def __len__(self) -> int:
        return len(self.rewards)


def observations(ep: ReplayedEpisode) -> np.ndarray:
    """Each judged frame as (sensors, markers, error, seen), float32."""
    a, j, n = ep.arrays, ep.judged, len(ep)
    return np.concatenate(
        [a.sensors[:n], a.markers[:n], j.error[:, None], j.seen[:, None]], axis=1
    ).astype(np.float32)


def of_episode(
    ep: ReplayedEpisode, source: str, telemetry: list[dict] | None = None
) -> EpisodeTransitions | None:
    """The episode's transitions; None for one that cannot give true ones (a
    single frame, or frames lost to a damaged chunk: a gap would make false
    transitions)."""
    n = len(ep) - 1
    if n < 1 or ep.damaged:
        return None
    obs = observations(ep)
    terminal = ep.end in TERMINAL_ENDS
    last = np.zeros(n, bool)
    last[-1] = True
    return EpisodeTransitions(
        source,
        ep.end,
        obs[:-1],
        obs[1:],
        np.stack([ep.arrays.left[:n], ep.arrays.right[:n]], axis=1).astype(np.float32),
        ep.judged.reward[1 : n + 1].copy(),
        last & terminal,
        last & (not terminal),
        action_indexes(telemetry, n),
        ep,
    )


def action_indexes(telemetry: list[dict] | None, n: int) -> np.ndarray:
    """The learner's action of each of the n commands, from /telemetry (one
    message per command, in order); NO_ACTION where none was logged."""
    out = np.full((n, 2), NO_ACTION, np.int64)
    for k, t in enumerate((telemetry or [])[:n]):
        action = t.get("action")
        if isinstance(action, list) and len(action) == 2:
            out[k] = action
        elif isinstance(action, int):
            out[k] = action, action
    return out


def log_paths(given: list[str]) -> list[Path]:
    """The logs named: files as given, a folder as its .mcap files (sorted);
    each once."""
    out: list[Path] = []
    seen: set[Path] = set()
    for name in given:
        path = Path(name)
        found = sorted(path.glob("*.mcap")) if path.is_dir() else [path]
        if path.is_dir() and not found:
            raise UsageError(f"{path}: a folder with no .mcap logs in it")
        for p in found:
            resolved = p.resolve()
            if resolved in seen:
                raise UsageError(f"{p}: given twice; its episodes would count twice")
            seen.add(resolved)
            out.append(p)
    return out


@dataclass
class LogSummary:
    """What one log gave."""

    path: Path
    episodes: int = 0  # episodes with transitions
    transitions: int = 0
    problem: str = ""
    lost: list[str] = field(default_factory=list)  # the episodes damage took, one line each
    bad: str = ""  # why the log could not be used (whole, or from some point)


def _used_before(summary: LogSummary) -> str:
    return (
        f"; its {summary.episodes} episodes before that point were used" if summary.episodes else ""
    )


@dataclass
class LogEpisodes:
    """The transitions of several logs, episode by episode, log after log,
    with progress on stderr; `logs` says what each gave. A log that cannot be
    read (not MCAP, another program's, no rules, messages not in hil's
    shape, another sensor array) is named in its summary's `bad` and the next
    one read; with `strict` its error is raised instead."""

    paths: list[Path]
    quiet: bool = False
    telemetry: bool = False  # read the learners' actions too (/telemetry)
    strict: bool = False
    logs: list[LogSummary] = field(default_factory=list)
    e_max: float | None = None  # the error with the line under an end sensor
    count: int | None = None  # sensors
    ts_s: float | None = None  # the robot's period, from the first log
    robot: str = ""
    track: str = ""
    judge: str | None = None  # the rules' judge (truth, markers, operator), from the first log

    def __iter__(self) -> Iterator[EpisodeTransitions]:
        with ReadingProgress(
            sum(p.stat().st_size for p in self.paths if p.is_file()), self.quiet
        ) as progress:
            yield from self._logs(progress)
        if not any(s.transitions for s in self.logs):
            bad = "".join(f"; {s.bad}" for s in self.bad())
            raise LogError(f"no transitions: the logs hold no episode with two frames or more{bad}")

    def _logs(self, progress: ReadingProgress) -> Iterator[EpisodeTransitions]:
        for path in self.paths:
            summary = LogSummary(path)
            self.logs.append(summary)
            try:
                yield from self._log(path, summary, progress)
            except LogError as exc:
                if self.strict:
                    raise
                summary.bad = str(exc) + _used_before(summary)
            except MALFORMED as exc:
                if self.strict:
                    raise
                summary.bad = malformed(path, exc) + _used_before(summary)
            progress.next_file(path.stat().st_size if path.is_file() else 0)

    def _log(
        self, path: Path, summary: LogSummary, progress: ReadingProgress
    ) -> Iterator[EpisodeTransitions]:
        stream = LogStream(path)
        reader = EpisodeReader(stream, telemetry=self.telemetry)
        for ep in reader:
            self._same_array(path, reader.rules()[1], stream.metadata)
            t = of_episode(ep, f"{path.name}#{ep.key[0]}/{ep.key[1]}", ep.telemetry)
            if t is not None:
                summary.episodes += 1
                summary.transitions += len(t)
                yield t
            progress.show(
                path.name,
                stream.position,
                sum(stream.counts.values()),
                sum(s.episodes for s in self.logs),
            )
        summary.problem, summary.lost = stream.problem, reader.damage()

    def bad(self) -> list[LogSummary]:
        """The logs that could not be used (whole, or from some point on)."""
        return [s for s in self.logs if s.bad]

    def _same_array(self, path: Path, geometry, metadata: dict) -> None:
        count = len(geometry.lateral_m)
        if self.count is None:
            self.count, self.e_max = count, geometry.e_max
            robot = metadata.get("robot", {})
            self.ts_s = float(robot["ts_s"]) if "ts_s" in robot else None
            self.robot, self.track = (
                robot.get("name", ""),
                metadata.get("track", {}).get("name", ""),
            )
            self.judge = metadata.get("rules", {}).get("judge")
        elif count != self.count:
            raise LogError(
                f"{path}: a robot with {count} sensors, the logs before it"
                f" {self.count}: one dataset holds one sensor array"
            )

    def problems(self) -> dict[str, str]:
        """What each log lost (cut short, damaged chunks), by path."""
        return {str(s.path): s.problem for s in self.logs if s.problem}
