"""What a controller sees and what it must do, for a batch of N robots."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class Observation:
    """One frame for N robots, as a controller may use it."""

    sensors: np.ndarray  # (N, count) bool, sensor 0 leftmost
    markers: np.ndarray  # (N, 2) bool, left and right marker sensors
    error: np.ndarray  # (N,) error angle e (rad), held at its last value while lost
    seen: np.ndarray  # (N,) bool: some sensor is on the line


class Controller(Protocol):
    """Maps observations to duties. Arrays in, arrays out, N robots at once."""

    name: str

    def reset(self, which: np.ndarray) -> None:
        """Forget the history of robots `which` (a new episode starts)."""

    def act(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        """Left and right duty in [-1, 1] for each robot."""
