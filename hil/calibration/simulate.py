"""The logged tries driven again in the simulator, on a candidate profile.

Each try is driven closed loop by its own controller (the logged gains) from
the start line, the way it was driven on the robot, and judged by the log's
rules without ground truth, as the robot's frames were. Open-loop replay of
the logged commands would leave the line within a second, since nothing
re-anchors a simulated pose to a real robot's unknown one; the closed loop
keeps both on the line, so their statistics are comparable segment by
segment (docs/calibration.md).
"""

from __future__ import annotations

import numpy as np

from devices.world.profiles import RobotProfile
from devices.world.sim.batch import BatchSim
from devices.world.tracks import Track
from hil.calibration.course_stats import CourseStats, course_stats
from hil.calibration.logged import LoggedTry
from hil.controllers.pd import PDController
from hil.eval.batch_episode import run_batch
from hil.rules import COMPLETE, RUNNING, EpisodeRules, EpisodeState


class _Recorder:
    """The judge's arrays after every frame, for every robot."""

    def __init__(self) -> None:
        self.rows: list[tuple[np.ndarray, ...]] = []

    def __call__(self, state: EpisodeState) -> None:
        self.rows.append(
            (
                state.segments.copy(),
                state.t.copy(),
                state.error.copy(),
                state.seen.copy(),
                state.end.copy(),
            )
        )

    def all_stats(self) -> list[CourseStats]:
        segments, t, error, seen, ends = (np.stack(a) for a in zip(*self.rows))  # (frames, n)
        out = []
        for i in range(segments.shape[1]):
            done = np.flatnonzero(ends[:, i] != RUNNING)
            last = int(done[0]) + 1 if done.size else len(ends)  # the frame that ended it
            out.append(
                course_stats(
                    segments[:last, i],
                    t[:last, i],
                    error[:last, i],
                    seen[:last, i],
                    int(ends[-1, i]) == COMPLETE,
                )
            )
        return out


def simulate_tries(
    profile: RobotProfile,
    track: Track,
    rules: EpisodeRules,
    tries: list[LoggedTry],
    replicas: int,
    seed: int = 0,
) -> list[list[CourseStats]]:
    """Each try's statistics on `profile`, `replicas` times with the noise
    streams of seeds seed.. (the same for every candidate profile, so that
    the fit compares profiles, not noise draws)."""
    n = len(tries) * replicas
    who = np.repeat(np.arange(len(tries)), replicas)
    gains = [tries[k].gains for k in who]
    pd = PDController(
        "calibration",
        [g.base for g in gains],
        [g.kp for g in gains],
        [g.kd for g in gains],
        profile.ts_s,
        n,
    )
    sim = BatchSim(profile, track, n=n, seed=seed)
    record = _Recorder()
    run_batch(sim, pd, rules, np.array([tries[k].reverse for k in who]), watch=record, truth=False)
    out = record.all_stats()
    return [out[k * replicas : (k + 1) * replicas] for k in range(len(tries))]
