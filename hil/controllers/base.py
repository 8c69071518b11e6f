"""What a controller must do, for a batch of N robots (what it sees is
hil.observation's `Observation`)."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from hil.observation import Observation


class Controller(Protocol):
    """Maps observations to duties. Arrays in, arrays out, N robots at once."""

    name: str

    def reset(self, which: np.ndarray) -> None:
        """Forget the history of robots `which` (a new episode starts)."""

    def act(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        """Left and right duty in [-1, 1] for each robot."""
