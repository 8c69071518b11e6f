"""The paper's rules, once: the error, reward (25), score (28) and the end of
an episode. They are scalar functions compiled with numba; the one-robot
device loop, the batched simulator loop and the trainer's kernel all call
them, so there is one definition of each.

Definitions the paper leaves loose are fixed in docs/episode.md.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numba import njit

from devices.world.sim.per_step import per_step

# End reasons, as small integers in arrays and as names in results.
(
    RUNNING,
    COMPLETE,
    LINE_LOST,
    WRONG_WAY,
    TIMEOUT,
    LINK_LOST,
    OFF_COURSE,
    STALLED,
    DEVICE_FAULT,
    PROTOCOL_ERROR,
) = range(10)
END_NAMES = {
    COMPLETE: "complete",
    LINE_LOST: "line-lost",
    WRONG_WAY: "wrong-way",
    TIMEOUT: "timeout",
    LINK_LOST: "link-lost",
    OFF_COURSE: "off-course",
    STALLED: "stalled",
    DEVICE_FAULT: "device-fault",
    PROTOCOL_ERROR: "protocol-error",
}
# The ends a device makes, outside the rules: the link went quiet, the robot
# reported a fault of its own (an ERROR), or it broke the protocol.
DEVICE_ENDS = tuple(END_NAMES[code] for code in (LINK_LOST, DEVICE_FAULT, PROTOCOL_ERROR))
# A person stopped the try (Ctrl-C, SIGTERM, the TUI's stop or e-stop): no rule
# ended it, and the frame in flight when it stopped may be judged and not logged.
ABORTED = "aborted"
# The ends that are the robot's own doing, where its state has no future (a
# learning transition into them does not bootstrap); the others only cut the
# episode short: the time limit, a stall, the link.
TERMINAL = (COMPLETE, LINE_LOST, WRONG_WAY, OFF_COURSE)
TERMINAL_ENDS = tuple(END_NAMES[code] for code in TERMINAL)

# Who credits the segments (docs/episode.md): the robot's true progress along
# the course (devices that send ground truth), the marker sensors' count, or a
# person at the end of each try.
JUDGES = ("truth", "markers", "operator")
TRUTH_JUDGE = JUDGES.index("truth")  # as the compiled rules hold the judge: its index


@njit(cache=True, inline="always")
def is_terminal(end: int) -> bool:
    return end == COMPLETE or end == LINE_LOST or end == WRONG_WAY or end == OFF_COURSE


class ArrayGeometry(NamedTuple):
    """What the host needs to turn a sensor row into the error angle."""

    lateral_m: np.ndarray  # (count,) lateral position of each sensor, + to the left
    ahead_m: float  # distance from the centre of mass M to the array

    @classmethod
    def of(cls, profile) -> ArrayGeometry:
        return cls(
            np.asarray(profile.sensor_lateral_m(), float), float(profile.array_ahead_of_com_m)
        )

    @property
    def e_max(self) -> float:
        """The largest error there is: the line under an end sensor (rad)."""
        return math.atan2(float(np.abs(self.lateral_m).max()), self.ahead_m)

    @property
    def half_span_m(self) -> float:
        """How far the array's centre can be from a point of the line a sensor sees."""
        return float(np.abs(self.lateral_m).max())


@njit(cache=True, inline="always")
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


@njit(cache=True, inline="always")
def reward_value(
    e_before: float, e_after: float, duty_left: float, duty_right: float, off_centre_s: float
) -> float:
    """Eq (25): r = delta_e + (w_l + w_r) / (2 w_m) - delta_t * e.

    delta_e = |e_before| - |e_after| (positive when the error shrinks); the
    speed term uses the commanded duties, (y_l + y_r) / 2; delta_t is how long
    the error has been non-zero without a break, and e enters as |e|.
    """
    return (
        abs(e_before) - abs(e_after) + 0.5 * (duty_left + duty_right) - off_centre_s * abs(e_after)
    )


@njit(cache=True, inline="always")
def score_value(segments: float, t_rec: float) -> float:
    """Eq (28): S = 10 n - t_rec / n, with S = -t_rec when n = 0."""
    return 10.0 * segments - t_rec / max(segments, 1.0)


def score(segments, t_rec) -> np.ndarray:
    n, t = np.broadcast_arrays(np.asarray(segments, float), np.asarray(t_rec, float))
    return np.array([score_value(a, b) for a, b in zip(n.ravel(), t.ravel())]).reshape(n.shape)


OFF_COURSE_MARGIN_M = 0.05  # beyond the farthest the array can be from a line it sees
STALL_AFTER_S = 2.0  # no STALL_PROGRESS_M of forward progress for this long
STALL_PROGRESS_M = 0.10


class EpisodeRules(NamedTuple):
    """The rules of one run (docs/episode.md), one structure for the Python
    side and the compiled rules alike, in the types those take. Build it with
    `make` from the values a person or a log's JSON gives (the judge by name,
    the boundaries as sequences; `as_dict` is that JSON), or with `for_run`;
    the field-by-field constructor is the compiled side's. A value of 0
    switches the off-course and stall ends off, as in logs written before
    they existed."""

    segments: int  # segments to complete the track
    time_limit_s: float
    max_speed_m_s: float  # the robot's speed at full duty, for marker debouncing
    line_lost_after_s: float  # no sensor on the line for this long
    wrong_way_m: float  # fallen this far behind the furthest progress
    marker_spacing_m: float  # commanded forward travel between two counted markers
    judge_code: int  # index of JUDGES: who credits the segments
    # the end of each segment from the start line, (2, segments): driving forward,
    # reversed; (2, 0) without course geometry (then markers are all there is)
    boundaries_m: np.ndarray
    off_course_m: float  # the array this far from its tracked point of the line ends it
    stall_after_s: float  # no stall_progress_m of forward progress for this long ends it
    stall_progress_m: float
    # how far the marker sensors' view of a boundary's marker trails the array's
    # passing of that boundary: to tell a missed marker from one not reached yet
    marker_lag_m: float

    @classmethod
    def make(
        cls,
        segments: int,
        time_limit_s: float,
        max_speed_m_s: float,
        line_lost_after_s: float = 0.05,
        wrong_way_m: float = 0.10,
        marker_spacing_m: float = 0.05,
        judge: str = "markers",
        boundaries_m=((), ()),
        off_course_m: float = 0.0,
        stall_after_s: float = 0.0,
        stall_progress_m: float = STALL_PROGRESS_M,
        marker_lag_m: float = 0.0,
    ) -> EpisodeRules:
        if judge not in JUDGES:
            raise ValueError(f"unknown judge '{judge}' (expected one of {', '.join(JUDGES)})")
        forward, backward = (tuple(float(b) for b in way) for way in boundaries_m)
        if len(forward) != segments or len(backward) != segments:
            forward = backward = ()  # no course geometry: markers are all there is
        ends = np.array([forward, backward], float).reshape(2, len(forward))
        ends.flags.writeable = False
        # fixed types: each distinct type of a field would compile the kernels again
        return cls(
            int(segments),
            float(time_limit_s),
            float(max_speed_m_s),
            float(line_lost_after_s),
            float(wrong_way_m),
            float(marker_spacing_m),
            JUDGES.index(judge),
            ends,
            float(off_course_m),
            float(stall_after_s),
            float(stall_progress_m),
            float(marker_lag_m),
        )

    @classmethod
    def for_run(cls, track, profile, judge: str = "truth", **overrides) -> EpisodeRules:
        """The rules for `profile` on `track`, credited by `judge`."""
        half_span = ArrayGeometry.of(profile).half_span_m
        return cls.make(
            segments=len(track.segments),
            time_limit_s=track.time_limit_s,
            max_speed_m_s=profile.max_speed_m_s,
            judge=judge,
            boundaries_m=(track.boundaries_m(False), track.boundaries_m(True)),
            off_course_m=half_span + 0.5 * track.line_width_m + OFF_COURSE_MARGIN_M,
            stall_after_s=STALL_AFTER_S,
            # a marker sensor meets a marker half its length before its boundary
            marker_lag_m=(
                profile.array_ahead_of_com_m
                - profile.marker_ahead_of_com_m
                - 0.5 * track.markers.length_m
            ),
            **overrides,
        )

    @property
    def judge(self) -> str:
        return JUDGES[self.judge_code]

    @property
    def credits_truth(self) -> bool:
        """The true progress credits the segments, in the frames that carry it."""
        return bool(credits_truth(self))

    def as_dict(self) -> dict:
        """The rules as `make` takes them back (a log's metadata, JSON)."""
        out = {}
        for name, value in zip(self._fields, self):
            if name == "judge_code":
                name, value = "judge", self.judge
            elif name == "boundaries_m":
                value = value.tolist()
            out[name] = value
        return out

    def judged_by(self, judge: str) -> EpisodeRules:
        return EpisodeRules.make(**{**self.as_dict(), "judge": judge})

    # by value: the tuple's own == would compare the boundary arrays elementwise
    def __eq__(self, other) -> bool:
        return isinstance(other, EpisodeRules) and self.as_dict() == other.as_dict()

    def __ne__(self, other) -> bool:
        return not self == other

    def __hash__(self) -> int:
        return hash(repr(self))

    def __repr__(self) -> str:
        return (
            "EpisodeRules.make(" + ", ".join(f"{k}={v!r}" for k, v in self.as_dict().items()) + ")"
        )


@njit(cache=True, inline="always")
def credits_truth(r: EpisodeRules) -> bool:
    return r.judge_code == TRUTH_JUDGE and r.boundaries_m.shape[1] > 0


class JudgeState(NamedTuple):
    """Per-robot episode bookkeeping, one entry per robot."""

    error: np.ndarray  # held: the last error seen while on the line
    seen: np.ndarray
    segments: np.ndarray
    t0: np.ndarray
    t: np.ndarray
    off_centre_s: np.ndarray
    last_seen_t: np.ndarray
    best_progress: np.ndarray
    on_marker: np.ndarray  # (N, 2): each marker bit on the last frame
    travel_m: np.ndarray  # commanded forward travel since the last counted marker
    end: np.ndarray
    reverse: np.ndarray  # int8: driving the course reversed
    truth_segments: np.ndarray  # segment ends the true progress has passed
    marker_segments: np.ndarray  # markers counted
    commanded_m: np.ndarray  # commanded forward travel since the start (stall without truth)
    stall_t: np.ndarray  # when progress last grew by stall_progress_m
    stall_from_m: np.ndarray  # the progress then


def judge_state(n: int) -> JudgeState:
    z = np.zeros(n)
    count = np.zeros(n, np.int64)
    return JudgeState(
        z.copy(),
        np.ones(n, bool),
        count.copy(),
        z.copy(),
        z.copy(),
        z.copy(),
        z.copy(),
        z.copy(),
        np.zeros((n, 2), bool),
        z.copy(),
        np.zeros(n, np.int8),
        np.zeros(n, np.int8),
        count.copy(),
        count.copy(),
        z.copy(),
        z.copy(),
        z.copy(),
    )


class Judging(NamedTuple):
    """What judging N robots takes, together (the trainer's and EpisodeState's
    context). The per-frame functions below take its three parts: they run
    every step, and a nested tuple passed there costs the trainer about a
    tenth of its speed."""

    rules: EpisodeRules
    geometry: ArrayGeometry
    state: JudgeState


@per_step
def begin_robot(
    r: EpisodeRules,
    g: ArrayGeometry,
    j: JudgeState,
    i: int,
    sensors: np.ndarray,
    markers: np.ndarray,
    t_s: float,
    progress: float,
    reverse: bool,
) -> None:
    """Start robot i's episode from its first frame."""
    j.error[i], j.seen[i] = error_of_row(sensors, i, g.lateral_m, g.ahead_m)
    j.segments[i] = 0
    j.truth_segments[i] = 0
    j.marker_segments[i] = 0
    j.reverse[i] = reverse
    j.commanded_m[i] = 0.0
    j.stall_t[i] = 0.0
    j.stall_from_m[i] = progress if r.judge_code == TRUTH_JUDGE else 0.0  # see by_truth
    j.t0[i] = t_s
    j.t[i] = 0.0
    j.off_centre_s[i] = 0.0
    j.last_seen_t[i] = 0.0
    j.best_progress[i] = progress
    j.on_marker[i, 0] = markers[i, 0]
    j.on_marker[i, 1] = markers[i, 1]
    j.travel_m[i] = 0.0
    j.end[i] = RUNNING


@per_step
def update_robot(
    r: EpisodeRules,
    g: ArrayGeometry,
    j: JudgeState,
    i: int,
    sensors: np.ndarray,
    markers: np.ndarray,
    t_s: float,
    duty_left: float,
    duty_right: float,
    progress: float,
    off_track: float,
    has_progress: bool,
) -> float:
    """Fold in the frame that followed a command; return the reward.

    `progress` and `off_track` are the ground truth (the sensor array's arc
    length along the course as driven, unwrapped and tracked by continuity;
    the array centre's distance from that point of the line), when
    `has_progress`. A robot whose episode had
    already ended is left as it was (reward 0).
    """
    if j.end[i] != RUNNING:
        return 0.0
    t = t_s - j.t0[i]
    dt = t - j.t[i]
    e_new, seen = error_of_row(sensors, i, g.lateral_m, g.ahead_m)
    if not seen:
        e_new = j.error[i]
    off = j.off_centre_s[i] + dt if e_new != 0.0 else 0.0
    rew = reward_value(j.error[i], e_new, duty_left, duty_right, off)
    # A marker counts on its rising edge, and only after the commanded motion
    # has carried the robot forward since the last one counted, so a robot
    # that wiggles or spins over one marker does not count it twice.
    forward = 0.5 * (duty_left + duty_right) * r.max_speed_m_s * dt
    travel = j.travel_m[i] + forward
    rising = (markers[i, 0] and not j.on_marker[i, 0]) or (markers[i, 1] and not j.on_marker[i, 1])
    if rising and travel >= r.marker_spacing_m:
        j.marker_segments[i] += 1
        travel = 0.0
    j.travel_m[i] = travel
    j.commanded_m[i] += forward
    j.on_marker[i, 0] = markers[i, 0]
    j.on_marker[i, 1] = markers[i, 1]
    if seen:
        j.last_seen_t[i] = t
    j.error[i] = e_new
    j.seen[i] = seen
    j.off_centre_s[i] = off
    j.t[i] = t
    if has_progress:
        j.best_progress[i] = max(j.best_progress[i], progress)
        # a segment is done when the array passes its end
        way = 1 if j.reverse[i] else 0  # indexed, not sliced: see track_progress
        k = j.truth_segments[i]
        while k < r.boundaries_m.shape[1] and r.boundaries_m[way, k] <= j.best_progress[i]:
            k += 1
        j.truth_segments[i] = k
    use_truth = has_progress and credits_truth(r)
    j.segments[i] = j.truth_segments[i] if use_truth else j.marker_segments[i]
    # under the markers or the operator judge the ends come from the frames
    # alone, as on a robot that sends no truth: the truth is only recorded
    by_truth = has_progress and r.judge_code == TRUTH_JUDGE
    end = RUNNING
    if t >= r.time_limit_s - 1e-9:  # summed periods fall a hair short
        end = TIMEOUT
    # a stall: no forward progress (true, or commanded without truth) for a while
    moved = j.best_progress[i] if by_truth else j.commanded_m[i]
    if moved - j.stall_from_m[i] >= r.stall_progress_m:
        j.stall_t[i], j.stall_from_m[i] = t, moved
    elif r.stall_after_s > 0 and t - j.stall_t[i] >= r.stall_after_s - 1e-9:
        end = STALLED
    if t - j.last_seen_t[i] >= r.line_lost_after_s - 1e-9:
        end = LINE_LOST
    if by_truth:
        if progress < j.best_progress[i] - r.wrong_way_m:
            end = WRONG_WAY
        if r.off_course_m > 0 and off_track > r.off_course_m:
            end = OFF_COURSE
    if j.segments[i] >= r.segments:
        end = COMPLETE
    j.end[i] = end
    return rew


@per_step
def _begin_all(jd, which, sensors, markers, t_s, progress, reverse):
    r, g, j = jd
    for i in range(which.size):
        if which[i]:
            begin_robot(r, g, j, i, sensors, markers, t_s[i], progress[i], reverse[i])


@per_step
def update_all(
    jd, sensors, markers, t_s, duty_left, duty_right, progress, off_track, has_progress, out
):
    r, g, j = jd
    for i in range(t_s.size):
        out[i] = update_robot(
            r,
            g,
            j,
            i,
            sensors,
            markers,
            t_s[i],
            duty_left[i],
            duty_right[i],
            progress[i],
            off_track[i],
            has_progress,
        )


def compiled(kernel, args: tuple):
    """`kernel`'s compiled code for these arguments' types (once it has run
    on them), to be called without numba's dispatch: typing the nested tuples
    of a judging context at every call costs more than the judging itself
    (4.5 of 6.6 us on one robot). The caller passes arguments of these same
    types on every call; before the kernel has run on them, the kernel."""
    key = tuple(numba.typeof(a) for a in args)
    found = kernel.overloads.get(key)
    return found.entry_point if found is not None else kernel


class Direct:
    """A kernel called through numba's dispatch until it has run once, then
    through its compiled code for those types (`compiled`): for the per-frame
    kernels of one robot, whose contexts are tuples of many arrays."""

    def __init__(self, kernel) -> None:
        self.kernel = kernel
        self.fast = None

    def __call__(self, *args):
        if self.fast is not None:
            return self.fast(*args)
        out = self.kernel(*args)
        self.fast = compiled(self.kernel, args)
        return out


class EpisodeState:
    """The rules applied to N robots' frames, one frame at a time."""

    def __init__(self, rules: EpisodeRules, geometry: ArrayGeometry, n: int) -> None:
        self.rules, self.geometry, self.n = rules, geometry, n
        self.judging = Judging(rules, geometry, judge_state(n))
        self.judge = self.judging.state

    def __getattr__(self, name: str):
        # error, seen, segments, t, off_centre_s, end, ...: the judge's arrays
        try:
            return getattr(self.__dict__["judge"], name)
        except (KeyError, AttributeError):
            raise AttributeError(name) from None

    def begin(
        self,
        which: np.ndarray,
        sensors: np.ndarray,
        markers: np.ndarray,
        t_s: np.ndarray,
        progress_m: np.ndarray | None = None,
        reverse: np.ndarray | None = None,
    ) -> None:
        progress = np.zeros(self.n) if progress_m is None else np.asarray(progress_m, float)
        rev = np.zeros(self.n, bool) if reverse is None else np.asarray(reverse, bool)
        _begin_all(
            self.judging,
            np.asarray(which, bool),
            _rows(sensors),
            _rows(markers),
            np.asarray(t_s, float),
            progress,
            rev,
        )

    def update(
        self,
        sensors: np.ndarray,
        markers: np.ndarray,
        t_s: np.ndarray,
        duty_left: np.ndarray,
        duty_right: np.ndarray,
        progress_m: np.ndarray | None = None,
        off_track_m: np.ndarray | None = None,
    ) -> np.ndarray:
        """Fold in the frame that followed a command; return each robot's reward.
        The ground truth (progress, off track) is given together or not at all."""
        out = np.zeros(self.n)
        has = progress_m is not None
        progress = np.asarray(progress_m, float) if has else np.zeros(self.n)
        off = np.asarray(off_track_m, float) if off_track_m is not None else np.zeros(self.n)
        update_all(
            self.judging,
            _rows(sensors),
            _rows(markers),
            np.asarray(t_s, float),
            np.asarray(duty_left, float),
            np.asarray(duty_right, float),
            progress,
            off,
            has,
            out,
        )
        return out

    def scores(self) -> np.ndarray:
        return score(self.judge.segments, self.judge.t)


def _rows(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, bool)
