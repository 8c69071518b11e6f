"""What a try shows of the robot without ground truth: when the markers
credited each segment, and how far off the line the array ran in each.

The same function reads a logged try and a simulated one (both from the
judge's arrays, hil.rules), so the two are measured alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CourseStats:
    boundaries: np.ndarray  # (S,) s from the first frame to the frame that credited segment j
    mean_error: np.ndarray  # (S,) mean signed error (rad) in each credited segment, line seen
    mean_abs_error: np.ndarray  # (S,) mean |error| there
    segments: int
    complete: bool
    duration_s: float


def course_stats(
    segments: np.ndarray, t: np.ndarray, error: np.ndarray, seen: np.ndarray, complete: bool
) -> CourseStats:
    """`segments`, `t`, `error`, `seen`: the judge's arrays after each frame
    of one try (hil.judge.JudgedFrames)."""
    segments = np.asarray(segments, np.int64)
    t = np.asarray(t, float)
    n = int(segments[-1]) if segments.size else 0
    # the first frame at which the count reached j, for j = 1..n
    firsts = np.searchsorted(segments, np.arange(1, n + 1), side="left")
    boundaries = t[firsts] - t[0]
    mean, mean_abs = np.zeros(n), np.zeros(n)
    for j in range(n):
        inside = (segments == j) & np.asarray(seen, bool)
        if inside.any():
            e = np.asarray(error, float)[inside]
            mean[j], mean_abs[j] = e.mean(), np.abs(e).mean()
    return CourseStats(
        boundaries, mean, mean_abs, n, bool(complete), float(t[-1] - t[0]) if t.size else 0.0
    )
