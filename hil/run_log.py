"""What a bench run records: the glue between the episode loop and the MCAP
recorder (channels in docs/logs.md)."""
from __future__ import annotations

import time
from dataclasses import asdict
from datetime import datetime
from pathlib import Path

import numpy as np

from hil import __version__
from hil.rules import END_NAMES
from logs.recorder import Recorder, frame_transform, log_line, track_scene

DEFAULT_FOLDER = Path("logs")


def default_log_path(command: str, what: str) -> Path:
    """logs/YYYYMMDD-HHMMSS-COMMAND-WHAT.mcap, never an existing file."""
    DEFAULT_FOLDER.mkdir(exist_ok=True)
    stem = f"{datetime.now():%Y%m%d-%H%M%S}-{command}-{what}".replace("/", "_").replace(":", "_")
    path = DEFAULT_FOLDER / f"{stem}.mcap"
    k = 1
    while path.exists():
        k += 1
        path = DEFAULT_FOLDER / f"{stem}-{k}.mcap"
    return path


def record_setting(rec: Recorder, profile, track, rules=None, geometry=None,
                   scene: bool = True) -> None:
    """The metadata every log carries (robot, track; the rules and the array
    geometry when episodes are judged), and the track as a Foxglove scene."""
    rec.metadata("robot", {k: v for k, v in asdict(profile).items()})
    rec.metadata("track", {"name": track.name, "segments": len(track.segments),
                           "length_m": track.length_m, "closed": track.closed,
                           "source": track.source})
    if rules is not None:
        rec.metadata("rules", {**asdict(rules), "lateral_m": geometry.lateral_m.tolist(),
                               "ahead_m": geometry.ahead_m})
    if scene:
        pts = [tuple(p) for p in track.centreline(False).xy[::4].tolist()]
        rec.write("/track", track_scene(time.time_ns(), track.name, pts, track.line_width_m,
                                        track.closed))


class RunLog:
    """One run's recording: metadata, then episodes frame by frame."""

    def __init__(self, recorder: Recorder, run: int = 1) -> None:
        self.rec = recorder
        self.run = run
        self.episode = 0

    def begin(self, profile, track, rules, geometry, controller: dict, device: str,
              seed: int, agent_file: Path | None = None) -> None:
        self.rec.metadata("run", {"run": self.run, "hil_version": __version__, "device": device,
                                  "seed": seed, "started": datetime.now().isoformat()})
        record_setting(self.rec, profile, track, rules, geometry)
        self.rec.metadata("controller", controller)
        if agent_file is not None:
            self.rec.attach(agent_file.name, agent_file.read_bytes())

    def episode_start(self, try_no: int | None, reverse: bool, seed: int, direction: str) -> None:
        self.episode += 1
        self.rec.write("/episode", {"run": self.run, "episode": self.episode, "try": try_no,
                                    "event": "start", "direction": direction, "reverse": reverse,
                                    "seed": seed, "segments": None, "time_s": None, "score": None,
                                    "end": None, "steps": None, "total_reward": None, "detail": ""})
        self.rec.write("/log", log_line(time.time_ns(), f"episode {self.episode} (try {try_no})"
                                                        f" starts, {direction}"))

    def frame(self, frame, command, state, reward: float, first: bool = False,
              telemetry=None) -> None:
        """`telemetry()`, if given, adds the controller's state, action and
        Q-value to the /telemetry message."""
        now = time.time_ns()
        base = {"run": self.run, "episode": self.episode}
        truth = None
        if frame.truth is not None:
            t = frame.truth
            truth = {"x": t.x, "y": t.y, "heading": t.heading, "progress_m": t.progress_m,
                     "off_track_m": t.off_track_m}
            self.rec.write("/tf", frame_transform(now, t.x, t.y, t.heading), now)
        self.rec.write("/sensor", {**base, "seq": frame.seq, "t_s": frame.t_s,
                                   "sensors": frame.sensors, "markers": frame.markers,
                                   "truth": truth}, now)
        if command is not None:
            self.rec.write("/command", {**base, "seq": command.seq, "left": command.left,
                                        "right": command.right}, now)
        if not first:
            extra = {"state": None, "action": None, "explored": False, "exploration": None,
                     "q_value": None}
            if telemetry is not None:
                extra.update(telemetry())
            self.rec.write("/telemetry", {**base, "error": float(state.error[0]),
                                          "seen": bool(state.seen[0]), "reward": reward,
                                          "segments": int(state.segments[0]),
                                          "t_s": float(state.t[0]), **extra}, now)

    def episode_end(self, try_no: int | None, result, reverse: bool, seed: int,
                    link: dict | None = None) -> None:
        self.rec.write("/episode", {"run": self.run, "episode": self.episode, "try": try_no,
                                    "event": "end", "direction": result.direction,
                                    "reverse": reverse, "seed": seed,
                                    "segments": result.segments, "time_s": result.time_s,
                                    "score": result.score, "end": result.end,
                                    "steps": result.steps, "total_reward": result.total_reward,
                                    "detail": result.detail})
        level = 2 if result.end == "complete" else 3
        self.rec.write("/log", log_line(time.time_ns(), f"episode {self.episode}: {result.end},"
                                        f" {result.segments} segments, {result.time_s:.2f} s,"
                                        f" score {result.score:.2f}", level))
        if link is not None:
            self.rec.write("/link", {"run": self.run, **link})
        self.rec.flush()

    def wire(self, direction: str, data: bytes, can_id: int | None = None) -> None:
        self.rec.wire(direction, data, can_id)


def link_summary(device) -> dict | None:
    stats = getattr(getattr(device, "link", None), "stats", None)
    loop = getattr(device, "loop", None)
    if stats is None:
        return None
    s = {k: int(v) for k, v in stats.as_dict().items() if k in (
        "frames", "crc_errors", "cobs_errors", "malformed", "overruns", "gaps", "duplicates")}
    summary = loop.summary() if loop is not None else {}
    rtt50, rtt99 = summary.get("rtt_p50_ms"), summary.get("rtt_p99_ms")
    s["resends"] = int(getattr(loop, "resends", 0))
    s["rtt_p50_ms"] = None if rtt50 is None or np.isnan(rtt50) else float(rtt50)
    s["rtt_p99_ms"] = None if rtt99 is None or np.isnan(rtt99) else float(rtt99)
    return s


class TrainingLog:
    """What `hil train` records: every episode of every agent as an event with
    its statistics, streamed as training goes, and the frames of a sample of
    episodes (hil.learning.trainer.Capture rows)."""

    def __init__(self, recorder: Recorder) -> None:
        self.rec = recorder

    def begin(self, profile, track, rules, geometry, configs: list[dict], seeds: list[int],
              episodes: int) -> None:
        self.rec.metadata("run", {"run": 1, "hil_version": __version__, "command": "train",
                                  "seeds": seeds, "episodes": episodes,
                                  "started": datetime.now().isoformat()})
        record_setting(self.rec, profile, track, rules, geometry)
        self.rec.metadata("controller", {"agents": configs})

    def episodes(self, agent: int, seed: int, log, first: int, last: int, labels) -> None:
        """Episodes first..last-1 of one agent (an EpisodeLog)."""
        for k in range(first, last):
            self.rec.write("/episode", {
                "run": agent + 1, "episode": k + 1, "try": None, "event": "end",
                "direction": labels[int(log.reverse[k])], "reverse": bool(log.reverse[k]),
                "seed": seed, "segments": int(log.segments[k]), "time_s": float(log.time_s[k]),
                "score": float(log.score[k]), "end": END_NAMES[int(log.end[k])],
                "steps": int(log.steps[k]), "total_reward": float(log.reward[k]),
                "detail": f"explored {log.explored[k]:.4f}, exploration {log.exploration[k]:.6g}"})

    def frames(self, agent: int, seed: int, episode: int, rows: np.ndarray, reverse: bool,
               direction: str, why: str) -> None:
        """One captured training episode, frame by frame, in the shapes of an
        evaluation run's channels (so `hil replay` re-checks it)."""
        from hil.learning import trainer as tr
        run = agent + 1
        self.rec.write("/episode", {"run": run, "episode": episode, "try": None, "event": "start",
                                    "direction": direction, "reverse": reverse, "seed": seed,
                                    "segments": None, "time_s": None, "score": None, "end": None,
                                    "steps": None, "total_reward": None, "detail": why})
        base = {"run": run, "episode": episode}
        for k, row in enumerate(rows):
            now = time.time_ns()
            truth = {"x": float(row[tr.F_X]), "y": float(row[tr.F_Y]),
                     "heading": float(row[tr.F_HEADING]), "progress_m": float(row[tr.F_PROGRESS]),
                     "off_track_m": float(row[tr.F_OFF])}
            self.rec.write("/tf", frame_transform(now, truth["x"], truth["y"], truth["heading"]), now)
            self.rec.write("/sensor", {**base, "seq": k, "t_s": float(row[tr.F_T]),
                                       "sensors": int(row[tr.F_SENSORS]),
                                       "markers": int(row[tr.F_MARKERS]), "truth": truth}, now)
            if k == 0:
                continue
            self.rec.write("/command", {**base, "seq": k, "left": float(row[tr.F_LEFT]),
                                        "right": float(row[tr.F_RIGHT])}, now)
            action = [int(row[tr.F_A0]), int(row[tr.F_A1])]
            self.rec.write("/telemetry", {**base, "error": float(row[tr.F_ERROR]),
                                          "seen": None, "reward": float(row[tr.F_REWARD]),
                                          "segments": None, "t_s": float(row[tr.F_T]),
                                          "state": int(row[tr.F_STATE]), "action": action,
                                          "explored": bool(row[tr.F_EXPLORED]),
                                          "exploration": None, "q_value": None}, now)
