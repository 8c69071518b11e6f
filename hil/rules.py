"""The paper's rules, once: the error, reward (25), score (28) and the end of
an episode. They are scalar functions compiled with numba; the one-robot
device loop, the batched simulator loop and the trainer's kernel all call
them, so there is one definition of each.

Definitions the paper leaves loose are fixed in docs/episode.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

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
        return cls(np.asarray(profile.sensor_lateral_m(), float), profile.array_ahead_of_com_m)


@njit(cache=True)
def error_of_row(sensors: np.ndarray, i: int, lateral: np.ndarray, ahead: float):
    """Error e (rad) of Fig. 2 for row i of a (N, count) sensor array, and
    whether any sensor is on the line.

    The line is where the mean of the active sensors lies; e is the angle at M
    between that point and the array's centre, positive when the line is to
    the left. A row with no active sensor gives (0, False).
    """
    total, count = 0.0, 0
    for j in range(lateral.size):
        if sensors[i, j]:
            total += lateral[j]
            count += 1
    if count == 0:
        return 0.0, False
    return math.atan2(total / count, ahead), True


@njit(cache=True)
def reward_value(e_before: float, e_after: float, duty_left: float, duty_right: float,
                 off_centre_s: float) -> float:
    """Eq (25): r = delta_e + (w_l + w_r) / (2 w_m) - delta_t * e.

    delta_e = |e_before| - |e_after| (positive when the error shrinks); the
    speed term uses the commanded duties, (y_l + y_r) / 2; delta_t is how long
    the error has been non-zero without a break, and e enters as |e|.
    """
    return (abs(e_before) - abs(e_after) + 0.5 * (duty_left + duty_right)
            - off_centre_s * abs(e_after))


@njit(cache=True)
def score_value(segments: float, t_rec: float) -> float:
    """Eq (28): S = 10 n - t_rec / n, with S = -t_rec when n = 0."""
    return 10.0 * segments - t_rec / max(segments, 1.0)


@njit(cache=True)
def _errors(sensors, lateral, ahead, e, seen):
    for i in range(sensors.shape[0]):
        e[i], seen[i] = error_of_row(sensors, i, lateral, ahead)


def line_error(sensors: np.ndarray, geometry: ArrayGeometry) -> tuple[np.ndarray, np.ndarray]:
    """`error_of_row` for every row of a (N, count) boolean array."""
    n = sensors.shape[0]
    e, seen = np.zeros(n), np.zeros(n, bool)
    _errors(np.ascontiguousarray(sensors, bool), geometry.lateral_m, geometry.ahead_m, e, seen)
    return e, seen


def reward(e_before, e_after, duty_left, duty_right, off_centre_s) -> np.ndarray:
    args = np.broadcast_arrays(*(np.asarray(v, float) for v in
                                 (e_before, e_after, duty_left, duty_right, off_centre_s)))
    return np.array([reward_value(*row) for row in zip(*(a.ravel() for a in args))]).reshape(
        args[0].shape)


def score(segments, t_rec) -> np.ndarray:
    n, t = np.broadcast_arrays(np.asarray(segments, float), np.asarray(t_rec, float))
    return np.array([score_value(a, b) for a, b in zip(n.ravel(), t.ravel())]).reshape(n.shape)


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


class RuleParams(NamedTuple):
    segments: int
    time_limit_s: float
    max_speed_m_s: float
    line_lost_after_s: float
    wrong_way_m: float
    marker_spacing_m: float
    lateral: np.ndarray
    ahead: float


class JudgeState(NamedTuple):
    """Per-robot episode bookkeeping, one entry per robot."""

    error: np.ndarray          # held: the last error seen while on the line
    seen: np.ndarray
    segments: np.ndarray
    t0: np.ndarray
    t: np.ndarray
    off_centre_s: np.ndarray
    last_seen_t: np.ndarray
    best_progress: np.ndarray
    on_marker: np.ndarray      # (N, 2): each marker bit on the last frame
    travel_m: np.ndarray       # commanded forward travel since the last counted marker
    end: np.ndarray


def rule_params(rules: EpisodeRules, geometry: ArrayGeometry) -> RuleParams:
    return RuleParams(rules.segments, rules.time_limit_s, rules.max_speed_m_s,
                      rules.line_lost_after_s, rules.wrong_way_m, rules.marker_spacing_m,
                      geometry.lateral_m, geometry.ahead_m)


def judge_state(n: int) -> JudgeState:
    z = np.zeros(n)
    return JudgeState(z.copy(), np.ones(n, bool), np.zeros(n, np.int64), z.copy(), z.copy(),
                      z.copy(), z.copy(), z.copy(), np.zeros((n, 2), bool), z.copy(),
                      np.zeros(n, np.int8))


@njit(cache=True)
def begin_robot(r: RuleParams, j: JudgeState, i: int, sensors: np.ndarray, markers: np.ndarray,
                t_s: float, progress: float) -> None:
    """Start robot i's episode from its first frame."""
    j.error[i], j.seen[i] = error_of_row(sensors, i, r.lateral, r.ahead)
    j.segments[i] = 0
    j.t0[i] = t_s
    j.t[i] = 0.0
    j.off_centre_s[i] = 0.0
    j.last_seen_t[i] = 0.0
    j.best_progress[i] = progress
    j.on_marker[i, 0] = markers[i, 0]
    j.on_marker[i, 1] = markers[i, 1]
    j.travel_m[i] = 0.0
    j.end[i] = RUNNING


@njit(cache=True)
def update_robot(r: RuleParams, j: JudgeState, i: int, sensors: np.ndarray, markers: np.ndarray,
                 t_s: float, duty_left: float, duty_right: float, progress: float,
                 has_progress: bool) -> float:
    """Fold in the frame that followed a command; return the reward.

    A robot whose episode had already ended is left as it was (reward 0).
    """
    if j.end[i] != RUNNING:
        return 0.0
    t = t_s - j.t0[i]
    dt = t - j.t[i]
    e_new, seen = error_of_row(sensors, i, r.lateral, r.ahead)
    if not seen:
        e_new = j.error[i]
    off = j.off_centre_s[i] + dt if e_new != 0.0 else 0.0
    rew = reward_value(j.error[i], e_new, duty_left, duty_right, off)
    # A marker counts on its rising edge, and only after the commanded motion
    # has carried the robot forward since the last one counted, so a robot
    # that wiggles or spins over one marker does not count it twice.
    travel = j.travel_m[i] + 0.5 * (duty_left + duty_right) * r.max_speed_m_s * dt
    rising = ((markers[i, 0] and not j.on_marker[i, 0])
              or (markers[i, 1] and not j.on_marker[i, 1]))
    if rising and travel >= r.marker_spacing_m:
        j.segments[i] += 1
        travel = 0.0
    j.travel_m[i] = travel
    j.on_marker[i, 0] = markers[i, 0]
    j.on_marker[i, 1] = markers[i, 1]
    if seen:
        j.last_seen_t[i] = t
    j.error[i] = e_new
    j.seen[i] = seen
    j.off_centre_s[i] = off
    j.t[i] = t
    end = RUNNING
    if t >= r.time_limit_s - 1e-9:          # summed periods fall a hair short
        end = TIMEOUT
    if t - j.last_seen_t[i] >= r.line_lost_after_s - 1e-9:
        end = LINE_LOST
    if has_progress:
        j.best_progress[i] = max(j.best_progress[i], progress)
        if progress < j.best_progress[i] - r.wrong_way_m:
            end = WRONG_WAY
    if j.segments[i] >= r.segments:
        end = COMPLETE
    j.end[i] = end
    return rew


@njit(cache=True)
def _begin_all(r, j, which, sensors, markers, t_s, progress):
    for i in range(which.size):
        if which[i]:
            begin_robot(r, j, i, sensors, markers, t_s[i], progress[i])


@njit(cache=True)
def _update_all(r, j, sensors, markers, t_s, duty_left, duty_right, progress, has_progress, out):
    for i in range(t_s.size):
        out[i] = update_robot(r, j, i, sensors, markers, t_s[i], duty_left[i], duty_right[i],
                              progress[i], has_progress)


class EpisodeState:
    """The rules applied to N robots' frames, one frame at a time."""

    def __init__(self, rules: EpisodeRules, geometry: ArrayGeometry, n: int) -> None:
        self.rules, self.geometry, self.n = rules, geometry, n
        self.params = rule_params(rules, geometry)
        self.judge = judge_state(n)

    def __getattr__(self, name: str):
        # error, seen, segments, t, off_centre_s, end, ...: the judge's arrays
        try:
            return getattr(self.__dict__["judge"], name)
        except (KeyError, AttributeError):
            raise AttributeError(name) from None

    def begin(self, which: np.ndarray, sensors: np.ndarray, markers: np.ndarray,
              t_s: np.ndarray, progress_m: np.ndarray | None = None) -> None:
        progress = np.zeros(self.n) if progress_m is None else np.asarray(progress_m, float)
        _begin_all(self.params, self.judge, np.asarray(which, bool), _rows(sensors), _rows(markers),
                   np.asarray(t_s, float), progress)

    def update(self, sensors: np.ndarray, markers: np.ndarray, t_s: np.ndarray,
               duty_left: np.ndarray, duty_right: np.ndarray,
               progress_m: np.ndarray | None = None) -> np.ndarray:
        """Fold in the frame that followed a command; return each robot's reward."""
        out = np.zeros(self.n)
        has = progress_m is not None
        progress = np.asarray(progress_m, float) if has else np.zeros(self.n)
        _update_all(self.params, self.judge, _rows(sensors), _rows(markers), np.asarray(t_s, float),
                    np.asarray(duty_left, float), np.asarray(duty_right, float), progress, has, out)
        return out

    def scores(self) -> np.ndarray:
        return score(self.judge.segments, self.judge.t)


def _rows(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, bool)
