"""Re-computing every episode of a log from its frames and commands alone."""
from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from devices.device import SensorFrame
from hil.rules import END_NAMES, RUNNING, ArrayGeometry, EpisodeRules, EpisodeState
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

    @property
    def matches(self) -> bool | None:
        if self.recorded is None:
            return None
        r = self.recorded
        return bool(r["segments"] == self.segments and r["end"] == self.end
                    and np.isclose(r["score"], self.score, rtol=0, atol=1e-9)
                    and np.isclose(r["total_reward"], self.total_reward, rtol=1e-12, atol=1e-9))

    def as_dict(self) -> dict:
        return {"run": self.run, "episode": self.episode, "try": self.try_no,
                "direction": self.direction, "frames": self.frames, "segments": self.segments,
                "time_s": self.time_s, "score": self.score, "total_reward": self.total_reward,
                "end": self.end, "recorded": self.recorded, "matches": self.matches}


def rules_of(log: LogContents) -> tuple[EpisodeRules, ArrayGeometry]:
    meta = log.metadata.get("rules")
    if meta is None:
        raise LogError(f"{log.path}: no 'rules' metadata: not a log of a bench run")
    values = {k: json.loads(v) for k, v in meta.items()}
    geometry = ArrayGeometry(np.array(values.pop("lateral_m"), float), float(values.pop("ahead_m")))
    return EpisodeRules(**values), geometry


def check_episodes(log: LogContents) -> list[EpisodeCheck]:
    rules, geometry = rules_of(log)
    count = len(geometry.lateral_m)
    starts = {(e["run"], e["episode"]): e for e in log.topic("/episode") if e["event"] == "start"}
    ends = {(e["run"], e["episode"]): e for e in log.topic("/episode") if e["event"] == "end"}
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
        state = EpisodeState(rules, geometry, 1)
        total = 0.0
        for k, f in enumerate(fs):
            sensors, markers, t, progress = _arrays(f, count)
            if k == 0:
                state.begin(np.ones(1, bool), sensors, markers, t, progress)
                continue
            if k - 1 >= len(cs) or state.end[0] != RUNNING:
                break
            c = cs[k - 1]
            total += float(state.update(sensors, markers, t, np.array([c["left"]]),
                                        np.array([c["right"]]), progress)[0])
        end = END_NAMES.get(int(state.end[0]), "running")
        recorded = ends.get(key)
        if recorded is not None and recorded["end"] == "link-lost":
            end = "link-lost"     # the link, not the rules, ended it
        out.append(EpisodeCheck(key[0], key[1], start["try"], start["direction"], recorded,
                                len(fs), int(state.segments[0]), float(state.t[0]),
                                float(state.scores()[0]), total, end))
    return out


def _arrays(f: dict, count: int):
    frame = SensorFrame(f["seq"], f["t_s"], f["sensors"], f["markers"])
    sensors = frame.sensor_array(count)[None, :]
    markers = np.array([[bool(f["markers"] & 1), bool(f["markers"] & 2)]])
    progress = None if f["truth"] is None else np.array([f["truth"]["progress_m"]])
    return sensors, markers, np.array([f["t_s"]]), progress
