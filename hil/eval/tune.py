"""Grid search of P/PD gains on the batched simulator: one robot per
(gains, direction) pair, all driven in a single batch."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from devices.world.profiles import RobotProfile
from devices.world.sim.batch import BatchSim
from devices.world.tracks import Track
from hil.controllers.pd import PDController
from hil.eval.batch_episode import run_batch
from hil.rules import END_NAMES, EpisodeRules

BASES = tuple(np.round(np.arange(0.3, 1.001, 0.1), 2))
KPS = (0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0)
KDS = (0.0, 0.005, 0.01, 0.02, 0.04)


@dataclass(frozen=True)
class Candidate:
    base: float
    kp: float
    kd: float
    worst_score: float  # the lower of the two directions' scores
    scores: tuple[float, float]
    ends: tuple[str, str]

    def as_dict(self) -> dict:
        return {
            "base": self.base,
            "kp": self.kp,
            "kd": self.kd,
            "worst_score": self.worst_score,
            "scores": list(self.scores),
            "ends": list(self.ends),
        }


def grid(controller: str) -> list[tuple[float, float, float]]:
    kds = (0.0,) if controller == "p" else KDS
    return [(float(b), float(p), float(d)) for b, p, d in itertools.product(BASES, KPS, kds)]


def tune(
    profile: RobotProfile, track: Track, controller: str, seed: int = 0, progress=None
) -> list[Candidate]:
    """Every grid point in both directions; best first (by worst-direction score)."""
    points = grid(controller)
    gains = np.repeat(np.array(points), 2, axis=0)
    reverse = np.tile([False, True], len(points))
    n = len(gains)
    sim = BatchSim(profile, track, n=n, seed=seed)
    ctl = PDController(controller, gains[:, 0], gains[:, 1], gains[:, 2], profile.ts_s, n)
    res = run_batch(sim, ctl, EpisodeRules.for_run(track, profile), reverse, progress)
    scores = res.score.reshape(-1, 2)
    ends = res.end.reshape(-1, 2)
    out = [
        Candidate(
            b,
            p,
            d,
            float(scores[i].min()),
            (float(scores[i, 0]), float(scores[i, 1])),
            (END_NAMES[int(ends[i, 0])], END_NAMES[int(ends[i, 1])]),
        )
        for i, (b, p, d) in enumerate(points)
    ]
    return sorted(out, key=lambda c: (-c.worst_score, c.kd, c.kp, -c.base))
