"""The log time of a run's messages: one cursor that never goes back, so a
file's messages are in log-time order in the order they are recorded.

Two clocks (docs/logs.md, "Log time"):
- `wall`: the host's wall clock when the message is recorded; a robot on its
  own clock (a real robot, a real-time emulator) lives on that clock too.
- `simulated`: the robot's clock. A simulated or lockstep robot's time only
  advances as the bench steps it, far faster than the wall clock, so each
  episode gets a window of its own, laid end to end from the run's start: a
  frame at device time t_s is logged t_s after the window's first frame, and
  the next window opens GAP_NS after the last message of this one (as ROS
  plays a simulation on /clock rather than on the wall clock). Between
  frames the clock stands still: whatever is recorded there (wire bytes,
  events) carries the newest frame's time.

The clock's owner (logs.recorder.Recorder) reads and moves it under its lock,
together with putting the message aside, so that two threads cannot record
in an order other than their times'.
"""

from __future__ import annotations

import math
import time

import numpy as np

NS = 1_000_000_000
GAP_NS = NS // 2  # between two episodes' windows on the simulated clock
CLOCKS = ("wall", "simulated")


class LogClock:
    def __init__(self) -> None:
        self.kind = "wall"
        self.t = time.time_ns()  # the newest log time handed out
        self.windows = 0
        self._origin: tuple[int, float] | None = (
            None  # (log time, device time) of the window's first frame
        )

    def use(self, kind: str) -> None:
        """Switch to `kind` ("wall" or "simulated"): from now on, never before."""
        if kind not in CLOCKS:
            raise ValueError(f"log clock {kind!r}: expected one of {', '.join(CLOCKS)}")
        self.now()
        self.kind = kind

    def now(self) -> int:
        """The log time of a message recorded now."""
        if self.kind == "wall":
            t = time.time_ns()
            if t > self.t:  # the wall clock stepped back (NTP): stand still instead
                self.t = t
        return self.t

    def window(self) -> int:
        """Open an episode's window; its start time. On the simulated clock the
        window begins GAP_NS after the previous one's last message."""
        if self.kind == "simulated" and self.windows:
            self.t += GAP_NS
        self.windows += 1
        self._origin = None
        return self.now()

    def robot(self, t_s: float) -> int:
        """The log time of a frame at device time `t_s` (wall: now). A device
        time that goes back, or is not a number, stays at the newest time."""
        if self.kind == "wall":
            return self.now()
        if not math.isfinite(t_s):
            return self.t
        if self._origin is None:
            self._origin = (self.t, t_s)
        base, t0 = self._origin
        t = base + round((t_s - t0) * NS)
        if t > self.t:
            self.t = t
        return self.t

    def robot_span(self, t_s: np.ndarray) -> np.ndarray:
        """robot() of a whole episode's device times at once (a window of its
        own must be open); the log times, int64."""
        if self.kind == "wall":
            return np.full(len(t_s), self.now(), np.int64)
        if len(t_s) == 0:
            return np.zeros(0, np.int64)
        t = episode_times(self.t, t_s)
        self._origin = (self.t, float(t_s[0]))
        self.t = int(t[-1])
        return t


def episode_times(start_ns: int, t_s: np.ndarray) -> np.ndarray:
    """The log times of an episode's frames from device times `t_s`, the first
    at `start_ns`: never decreasing, and a NaN held at the time before it."""
    offsets = np.round((np.asarray(t_s, np.float64) - t_s[0]) * NS)
    offsets = np.where(np.isfinite(offsets), offsets, 0.0)
    return start_ns + np.maximum.accumulate(offsets.astype(np.int64))
