"""The clock a link stack runs on: the wall clock for a real wire, or a
virtual one for a robot in this process (the mock), where time passes only
when someone waits or bytes cross the line, so a scenario's timing is the
same on every run and takes no wall time."""

from __future__ import annotations

import time
from collections.abc import Callable

Now = Callable[[], float]  # seconds, monotonic
Sleep = Callable[[float], None]

WALL_NOW: Now = time.monotonic
WALL_SLEEP: Sleep = time.sleep


class VirtualClock:
    """now() is what sleep() and advance() have added up to."""

    def __init__(self, start: float = 0.0) -> None:
        self.t = start

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.t += max(0.0, seconds)

    advance = sleep
