"""How far simulated tries are from the logged ones, in units of the logged
tries' own scatter: the vector the fit makes small."""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from hil.calibration.course_stats import CourseStats
from hil.calibration.logged import LoggedTry

MISS_S = 1.0  # a boundary the simulated try never reached: 1 s after it ended
SEGMENT_WEIGHT = 2.0  # each segment more or fewer than the log credited, in scatter units
TIME_FLOOR_S = 0.02  # two frames: markers are seen a frame late or early
ERROR_FLOOR_RAD = 0.005  # the array's resolution near the centre (5 mm at ~10 cm ahead of M)


def _pooled_sd(values: dict[tuple, list[float]]) -> float | None:
    """The within-group standard deviation, pooled over groups of two or more."""
    ss, dof = 0.0, 0
    for v in values.values():
        if len(v) >= 2:
            ss += float(np.sum((np.asarray(v) - np.mean(v)) ** 2))
            dof += len(v) - 1
    return float(np.sqrt(ss / dof)) if dof else None


class Scatter:
    """The logged statistics' noise, from tries that repeat one another (one
    controller, one direction), pooled over the course's segments."""

    def __init__(self, tries: list[LoggedTry]) -> None:
        times, errors, abs_errors = defaultdict(list), defaultdict(list), defaultdict(list)
        for t in tries:
            s = t.stats
            durations = np.diff(s.boundaries, prepend=0.0)
            for j in range(s.segments):
                times[(t.group, j)].append(durations[j])
                errors[(t.group, j)].append(s.mean_error[j])
                abs_errors[(t.group, j)].append(s.mean_abs_error[j])
        sd = [_pooled_sd(d) for d in (times, errors, abs_errors)]
        self.replicated = sd[0] is not None
        self.time_s = max(TIME_FLOOR_S, sd[0] or 0.0)
        self.error = max(ERROR_FLOOR_RAD, sd[1] or 0.0)
        self.abs_error = max(ERROR_FLOOR_RAD, sd[2] or 0.0)


def try_residuals(
    logged: CourseStats, simulated: list[CourseStats], scatter: Scatter, total_segments: int
) -> np.ndarray:
    """One logged try against its simulated replicas: the time, the mean
    and the mean |error| of each segment the log credited, and the
    count of segments (fixed length for one log: the fit needs that)."""
    n = logged.segments
    t_sim = (
        np.array(
            [
                [s.boundaries[j] if j < s.segments else s.duration_s + MISS_S for j in range(n)]
                for s in simulated
            ]
        ).mean(axis=0)
        if n
        else np.zeros(0)
    )
    e_sim, a_sim = np.array(logged.mean_error), np.array(logged.mean_abs_error)
    for j in range(n):
        reached = [s for s in simulated if s.segments > j]
        if reached:  # one that did not is counted by its boundary time above
            e_sim[j] = np.mean([s.mean_error[j] for s in reached])
            a_sim[j] = np.mean([s.mean_abs_error[j] for s in reached])
    count = np.mean([min(s.segments, total_segments) for s in simulated])
    # segment by segment (differences of the boundary times), not the times
    # themselves: a time carries every earlier segment's error, so the times'
    # residuals would be correlated and count an early error many times
    return np.concatenate(
        [
            (np.diff(t_sim, prepend=0.0) - np.diff(logged.boundaries, prepend=0.0))
            / scatter.time_s,
            (e_sim - logged.mean_error) / scatter.error,
            (a_sim - logged.mean_abs_error) / scatter.abs_error,
            [(count - n) * SEGMENT_WEIGHT],
        ]
    )
