"""The paper's rules, once, over arrays: the error, reward (25), score (28)
and the end of an episode. The one-robot device loop and the batched
simulator both call these, so there is one definition of each.

Definitions the paper leaves loose are fixed in docs/episode.md.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# End reasons, as small integers in arrays and as names in results.
RUNNING, COMPLETE, LINE_LOST, WRONG_WAY, TIMEOUT, LINK_LOST = range(6)
END_NAMES = {COMPLETE: "complete", LINE_LOST: "line-lost", WRONG_WAY: "wrong-way",
             TIMEOUT: "timeout", LINK_LOST: "link-lost"}


@dataclass(frozen=True)
class ArrayGeometry:
    """What the host needs to turn a sensor row into the error angle."""

    lateral_m: np.ndarray     # (count,) lateral position of each sensor, + to the left
    ahead_m: float            # distance from the centre of mass M to the array

    @classmethod
    def of(cls, profile) -> "ArrayGeometry":
        return cls(np.asarray(profile.sensor_lateral_m()), profile.array_ahead_of_com_m)


def line_error(sensors: np.ndarray, geometry: ArrayGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Error e (rad) of Fig. 2 for each row of a (N, count) sensor array.

    The line is where the mean of the active sensors lies; e is the angle at M
    between that point and the array's centre, positive when the line is to the
    left. Rows with no active sensor have seen = False and e = 0.
    """
    count = sensors.sum(axis=1)
    seen = count > 0
    mean = (sensors @ geometry.lateral_m) / np.maximum(count, 1)
    return np.arctan2(mean, geometry.ahead_m), seen


def reward(e_before: np.ndarray, e_after: np.ndarray, duty_left: np.ndarray,
           duty_right: np.ndarray, off_centre_s: np.ndarray) -> np.ndarray:
    """Eq (25): r = delta_e + (w_l + w_r) / (2 w_m) - delta_t * e.

    delta_e = |e_before| - |e_after| (positive when the error shrinks); the
    speed term uses the commanded duties, (y_l + y_r) / 2; delta_t is how long
    the error has been non-zero without a break, and e enters as |e|.
    """
    return (np.abs(e_before) - np.abs(e_after) + 0.5 * (duty_left + duty_right)
            - off_centre_s * np.abs(e_after))


def score(segments: np.ndarray, t_rec: np.ndarray) -> np.ndarray:
    """Eq (28): S = 10 n - t_rec / n, with S = -t_rec when n = 0."""
    n = np.asarray(segments, float)
    return 10.0 * n - np.asarray(t_rec, float) / np.maximum(n, 1.0)


@dataclass(frozen=True)
class EpisodeRules:
    segments: int                 # segments to complete the track
    time_limit_s: float
    max_speed_m_s: float          # the robot's speed at full duty, for marker debouncing
    line_lost_after_s: float = 0.05   # no sensor on the line for this long
    wrong_way_m: float = 0.10     # fallen this far behind the furthest progress
    marker_spacing_m: float = 0.05    # commanded forward travel between two counted markers

    @classmethod
    def for_run(cls, track, profile, **overrides) -> "EpisodeRules":
        return cls(segments=len(track.segments), time_limit_s=track.time_limit_s,
                   max_speed_m_s=profile.max_speed_m_s, **overrides)


class EpisodeState:
    """Per-robot episode bookkeeping for N robots, updated once per frame."""

    def __init__(self, rules: EpisodeRules, geometry: ArrayGeometry, n: int) -> None:
        self.rules, self.geometry, self.n = rules, geometry, n
        self.error = np.zeros(n)          # held: the last error seen while on the line
        self.seen = np.ones(n, bool)
        self.segments = np.zeros(n, np.int64)
        self.t0 = np.zeros(n)
        self.t = np.zeros(n)
        self.off_centre_s = np.zeros(n)
        self.last_seen_t = np.zeros(n)
        self.best_progress = np.zeros(n)
        self.on_marker = np.zeros(n, bool)
        self.travel_m = np.zeros(n)       # commanded forward travel since the last counted marker
        self.end = np.zeros(n, np.int8)

    def begin(self, which: np.ndarray, sensors: np.ndarray, markers: np.ndarray,
              t_s: np.ndarray, progress_m: np.ndarray | None = None) -> None:
        """Start the episodes of robots `which` from their first frame."""
        e, seen = line_error(sensors[which], self.geometry)
        self.error[which] = e
        self.seen[which] = seen
        self.segments[which] = 0
        self.t0[which] = t_s[which]
        self.t[which] = 0.0
        self.off_centre_s[which] = 0.0
        self.last_seen_t[which] = 0.0
        self.best_progress[which] = progress_m[which] if progress_m is not None else 0.0
        self.on_marker[which] = markers[which].any(axis=1)
        self.travel_m[which] = 0.0
        self.end[which] = RUNNING

    def update(self, sensors: np.ndarray, markers: np.ndarray, t_s: np.ndarray,
               duty_left: np.ndarray, duty_right: np.ndarray,
               progress_m: np.ndarray | None = None) -> np.ndarray:
        """Fold in the frame that followed a command; return each robot's reward.

        Robots whose episode had already ended are left as they were (their
        reward is 0); check `end` for the ones that ended on this frame.
        """
        live = self.end == RUNNING
        r = self.rules
        t = t_s - self.t0
        dt = t - self.t
        e_new, seen = line_error(sensors, self.geometry)
        e_new = np.where(seen, e_new, self.error)
        off = np.where(e_new != 0, self.off_centre_s + dt, 0.0)
        rew = np.where(live, reward(self.error, e_new, duty_left, duty_right, off), 0.0)
        # A marker counts on its rising edge, and only after the commanded
        # motion has carried the robot forward since the last one counted, so
        # a robot that wiggles or spins over one marker does not count it twice.
        travel = self.travel_m + 0.5 * (duty_left + duty_right) * r.max_speed_m_s * dt
        marker = markers.any(axis=1)
        passed = live & marker & ~self.on_marker & (travel >= r.marker_spacing_m)
        self.segments += passed
        self.travel_m = np.where(passed, 0.0, np.where(live, travel, self.travel_m))
        self.on_marker = np.where(live, marker, self.on_marker)
        self.last_seen_t = np.where(live & seen, t, self.last_seen_t)
        self.error = np.where(live, e_new, self.error)
        self.seen = np.where(live, seen, self.seen)
        self.off_centre_s = np.where(live, off, self.off_centre_s)
        self.t = np.where(live, t, self.t)
        end = np.zeros(self.n, np.int8)
        end[t >= r.time_limit_s] = TIMEOUT
        end[t - self.last_seen_t >= r.line_lost_after_s - 1e-9] = LINE_LOST
        if progress_m is not None:
            self.best_progress = np.where(live, np.maximum(self.best_progress, progress_m),
                                          self.best_progress)
            end[progress_m < self.best_progress - r.wrong_way_m] = WRONG_WAY
        end[self.segments >= r.segments] = COMPLETE
        self.end = np.where(live, end, self.end).astype(np.int8)
        return rew

    def scores(self) -> np.ndarray:
        return score(self.segments, self.t)
