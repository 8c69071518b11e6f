"""The tries of a real robot's logs that hil calibrate can use: P or PD
tries, each with its controller's gains, direction and course statistics."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from devices.world.tracks import Track, resolve_track
from hil.calibration.course_stats import CourseStats, course_stats
from hil.offline.replay import EpisodeReader
from hil.rules import ArrayGeometry, EpisodeRules
from logs.reader import LogError, LogStream

# what a try's end must be for its frames to show the robot (not the link)
USABLE_ENDS = ("complete", "line-lost", "off-course", "wrong-way", "timeout", "stalled")


@dataclass(frozen=True)
class Gains:
    controller: str  # "p" or "pd"
    base: float
    kp: float
    kd: float


@dataclass(frozen=True)
class LoggedTry:
    log: Path
    key: tuple[int, int]  # (run, episode) in its log
    gains: Gains
    reverse: bool
    stats: CourseStats

    @property
    def group(self) -> tuple:
        """Tries that are replicates of one another: one controller, one way round."""
        return (self.gains, self.reverse)


@dataclass(frozen=True)
class LoggedRuns:
    tries: list[LoggedTry]
    rules: EpisodeRules
    geometry: ArrayGeometry
    track: Track
    skipped: list[str]  # tries not used, and why


def gains_of(path: Path, meta: dict) -> Gains:
    controller = meta.get("controller")
    if controller not in ("p", "pd"):
        raise LogError(
            f"{path}: its tries were driven by {controller or 'no named controller'};"
            f" hil calibrate simulates the logged controller, and does so for P and"
            f" PD (log a few P or PD runs on the robot: docs/calibration.md)"
        )
    try:
        return Gains(controller, float(meta["base"]), float(meta["kp"]), float(meta.get("kd", 0.0)))
    except (KeyError, TypeError, ValueError):
        raise LogError(
            f"{path}: its controller's gains are not recorded as hil records them"
            f" (base, kp, kd): {meta}"
        ) from None


def read_tries(paths: list[Path], track: Track | None = None) -> LoggedRuns:
    """Every usable try of the logs, which must share their rules and course."""
    tries, skipped = [], []
    rules = geometry = None
    for path in paths:
        log = LogStream(path)
        reader = EpisodeReader(log)
        log_rules, log_geometry = reader.rules()
        if log_rules.judge != "markers":
            # the simulated tries are judged by the markers, as a robot's are; a
            # run judged otherwise ended where its judge said, not the markers
            raise LogError(
                f"{path}: its tries were judged by the {log_rules.judge} judge;"
                f" hil calibrate compares tries judged by the markers, as a robot"
                f" without ground truth is (hil eval --judge markers)"
            )
        meta = log.metadata
        gains = gains_of(path, meta.get("controller", {}))
        name = meta.get("track", {}).get("name")
        if track is None:
            if not name:
                raise LogError(f"{path}: names no track; pass --track")
            try:
                track = resolve_track(name)
            except ValueError as exc:
                raise LogError(
                    f"{path}: its track {name!r} is not a built-in one ({exc});"
                    f" pass --track FILE, the course the robot drove"
                ) from None
        elif name and name != track.name:
            raise LogError(
                f"{path}: a run on track {name}, and the others are on {track.name}:"
                f" calibrate from runs on one course at a time"
            )
        if rules is None:
            rules, geometry = log_rules, log_geometry
        elif log_rules.as_dict() != rules.as_dict():
            raise LogError(
                f"{path}: judged by other rules than {paths[0]}: calibrate from runs"
                f" with the same rules (one robot, one course)"
            )
        for ep in reader:
            label = f"{path.name} run {ep.key[0]} episode {ep.key[1]}"
            if ep.damaged or ep.aborted or ep.end not in USABLE_ENDS or len(ep) < 2:
                skipped.append(f"{label}: {'damaged' if ep.damaged else ep.end}")
                continue
            j = ep.judged
            stats = course_stats(j.segments, j.t, j.error, j.seen, ep.end == "complete")
            tries.append(
                LoggedTry(path, ep.key, gains, bool(ep.start.get("reverse", False)), stats)
            )
    if not tries:
        raise LogError(
            f"no usable P or PD tries in {', '.join(map(str, paths))}"
            f" ({'; '.join(skipped) or 'no episodes'})"
        )
    return LoggedRuns(tries, rules, geometry, track, skipped)
