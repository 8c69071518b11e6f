"""What a controller sees of one frame, for a batch of N robots: the judge
makes it from a device's frame and the controllers act on it, so it stands
below both."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Observation:
    """One frame for N robots, as a controller may use it."""

    sensors: np.ndarray  # (N, count) bool, sensor 0 leftmost
    markers: np.ndarray  # (N, 2) bool, left and right marker sensors
    error: np.ndarray  # (N,) error angle e (rad), held at its last value while lost
    seen: np.ndarray  # (N,) bool: some sensor is on the line
