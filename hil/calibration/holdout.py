"""How well a profile predicts tries it was not fitted to."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from devices.world.profiles import RobotProfile
from hil.calibration.logged import read_tries
from hil.calibration.simulate import simulate_tries


def prediction_errors(
    profile: RobotProfile, logs: list[Path], replicas: int = 8
) -> tuple[float, float]:
    """The logged tries driven again on `profile`: the median relative error
    of the segments' times (over the segments both credited), and the share
    of tries whose outcome (a lap or not) the simulation gets right."""
    runs = read_tries(list(logs))
    errors, agree = [], []
    for t, sims in zip(
        runs.tries, simulate_tries(profile, runs.track, runs.rules, runs.tries, replicas)
    ):
        logged = np.diff(t.stats.boundaries, prepend=0.0)
        for s in sims:
            n = min(s.segments, t.stats.segments)
            errors.extend(np.abs(np.diff(s.boundaries, prepend=0.0)[:n] - logged[:n]) / logged[:n])
            agree.append(s.complete == t.stats.complete)
    return float(np.median(errors)) if errors else float("inf"), float(np.mean(agree))
