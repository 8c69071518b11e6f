"""Track geometry: segments of straights and arcs, walked into a centreline.

Angles follow the paper: a heading delta is measured from the +y axis,
counter-clockwise positive, so the forward unit vector is (-sin d, cos d).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

SAMPLE_SPACING_M = 0.005  # centreline sample spacing used for progress tracking
# an open course's line runs on straight this far beyond its start and goal
# lines (rules 2-6/2-7: straight line before and after them), so that a robot
# crossing the goal line is still on the line
RUN_OUT_M = 0.25


def heading_vector(delta: float) -> tuple[float, float]:
    return -math.sin(delta), math.cos(delta)


def left_vector(delta: float) -> tuple[float, float]:
    return -math.cos(delta), -math.sin(delta)


@dataclass(frozen=True)
class Pose:
    x: float
    y: float
    heading: float


@dataclass(frozen=True)
class Segment:
    """A straight (angle 0) or an arc (signed angle, positive turns left)."""

    kind: str  # "straight" or "arc"
    length_m: float  # arc length along the centreline
    radius_m: float = 0.0
    angle_rad: float = 0.0

    def pose_at(self, start: Pose, u: float) -> Pose:
        """The pose a distance u along this segment from its start pose."""
        xy, heading = self.points(start, np.array([float(u)]))
        return Pose(float(xy[0, 0]), float(xy[0, 1]), float(heading[0]))

    def points(self, start: Pose, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (K, 2) and headings (K,) at distances u along this segment."""
        if self.kind == "straight":
            hx, hy = heading_vector(start.heading)
            return np.stack([start.x + u * hx, start.y + u * hy], 1), np.full(
                u.shape, start.heading
            )
        sign = math.copysign(1.0, self.angle_rad)
        lx, ly = left_vector(start.heading)
        cx, cy = start.x + sign * self.radius_m * lx, start.y + sign * self.radius_m * ly
        heading = start.heading + sign * u / self.radius_m
        # centre minus sign * radius * left(heading), with left = (-cos, -sin)
        xy = np.stack(
            [
                cx + sign * self.radius_m * np.cos(heading),
                cy + sign * self.radius_m * np.sin(heading),
            ],
            1,
        )
        return xy, heading

    def reversed(self) -> Segment:
        return Segment(self.kind, self.length_m, self.radius_m, -self.angle_rad)


@dataclass(frozen=True)
class Markers:
    """Side markers at segment boundaries (Robotrace style; docs/tracks.md)."""

    offset_m: float = 0.060  # marker centre from the line centre
    width_m: float = 0.040  # across the track: from 40 mm to 80 mm beside the line
    length_m: float = 0.020  # along the track


@dataclass(frozen=True)
class MarkerPlace:
    """Where one marker sits: at boundary `boundary` (0 = the start line,
    k = the end of segment[k-1]), on the left (+1) or right (-1) of the line
    as driven forward."""

    pose: Pose
    side: float
    boundary: int
    kind: str  # "start", "goal" or "corner"

    def centre(self, markers: Markers) -> tuple[float, float]:
        lx, ly = left_vector(self.pose.heading)
        return (
            self.pose.x + self.side * markers.offset_m * lx,
            self.pose.y + self.side * markers.offset_m * ly,
        )

    def describe(self, segment_count: int) -> str:
        if self.kind == "start":
            return "the start marker (at the start of segment[0])"
        if self.kind == "goal":
            return f"the goal marker (at the end of segment[{segment_count - 1}])"
        return (
            f"the corner marker between segment[{self.boundary - 1}] and segment[{self.boundary}]"
        )


@dataclass(frozen=True)
class Crossing:
    """A declared place where the line crosses itself (a figure-8).

    `segments` are the two straights that cross, `s_m` the arc length of the
    crossing point along each of them, measured from the start line driving
    forward (the coordinate of `Track.centreline(False).s`). Driving in
    reverse, a point at forward arc length s is at `track.length_m - s`.
    """

    segments: tuple[int, int]
    s_m: tuple[float, float]
    x_m: float
    y_m: float
    angle_deg: float  # between the two legs, 0..90


@dataclass(frozen=True)
class Track:
    name: str
    description: str
    segments: tuple[Segment, ...]
    start: Pose
    closed: bool
    line_width_m: float = 0.019
    time_limit_s: float = 60.0
    markers: Markers = field(default_factory=Markers)
    source: str = "<built-in>"
    crossings: tuple[Crossing, ...] = ()
    # places where the marker sensors cannot tell markers apart (tracks/sight.py):
    # the markers judge refuses the track, the truth judge does not need them
    marker_warnings: tuple[str, ...] = ()

    @property
    def length_m(self) -> float:
        return sum(s.length_m for s in self.segments)

    @property
    def turning_rad(self) -> float:
        return sum(s.angle_rad for s in self.segments)

    def boundary_poses(self) -> list[Pose]:
        """Start pose, then the pose at the end of each segment."""
        poses = [self.start]
        for seg in self.segments:
            poses.append(seg.pose_at(poses[-1], seg.length_m))
        return poses

    def boundaries_m(self, reverse: bool) -> np.ndarray:
        """Arc length from the start line to the end of each segment, in driving order.

        The coordinate is that of `centreline(reverse).s`: 0 at the start line
        of the direction driven, increasing along it. The simulator reports a
        robot's progress on that same centreline (physics.track_progress: the
        arc length of the point nearest the robot's sensor array, followed by
        continuity; on a closed loop it is unwrapped, so lap k's boundaries
        are at `k * length_m + boundaries_m(reverse)`; the array starts just
        past the start line).

        The last entry is the goal: the lap length of a closed loop, the goal
        line of an open course (driven in reverse, an open course starts at
        its goal line and its goal is the forward start line).
        """
        lengths = [s.length_m for s in self.segments]
        if reverse:
            lengths.reverse()
        out = np.cumsum(lengths)
        out[-1] = self.centreline(reverse).length_m  # the same float as the centreline's end
        return out

    def marker_places(self) -> list[MarkerPlace]:
        """Robotrace layout, seen driving forward: start/goal markers on the right
        (rule 2-5), a corner marker on the left at every boundary between
        segments (rule 2-8). A closed loop's start line is its goal line."""
        poses = self.boundary_poses()
        places = [MarkerPlace(poses[0], -1.0, 0, "start")]
        places += [MarkerPlace(p, 1.0, k, "corner") for k, p in enumerate(poses[1:-1], start=1)]
        if not self.closed:
            places.append(MarkerPlace(poses[-1], -1.0, len(poses) - 1, "goal"))
        return places

    def run_outs(self) -> list[tuple[Pose, float]]:
        """The straight line painted beyond an open course's ends: (pose, length),
        each pose at the course's end facing away from it. None on a loop."""
        if self.closed:
            return []
        start, end = self.start, self.boundary_poses()[-1]
        return [(Pose(start.x, start.y, start.heading + math.pi), RUN_OUT_M), (end, RUN_OUT_M)]

    def direction_label(self, reverse: bool) -> str:
        """'ccw'/'cw' for a closed loop, 'forward'/'reverse' for an open one."""
        if not self.closed:
            return "reverse" if reverse else "forward"
        ccw = self.turning_rad > 0
        return "cw" if ccw == reverse else "ccw"

    def centreline(self, reverse: bool = False) -> Centreline:
        return self._centrelines[1 if reverse else 0]

    @cached_property
    def _centrelines(self) -> tuple[Centreline, Centreline]:
        return _walk(self, False), _walk(self, True)


@dataclass(frozen=True, eq=False)
class Centreline:
    """Dense samples of the path as driven in one direction, from the start line."""

    xy: np.ndarray  # (K, 2)
    heading: np.ndarray  # (K,)
    s: np.ndarray  # (K,) arc length from the start line
    length_m: float
    closed: bool

    @property
    def spacing_m(self) -> float:
        return float(self.s[1] - self.s[0])

    def pose_at(self, s: float) -> Pose:
        """Interpolated pose at arc length s (wrapped on a closed loop)."""
        if self.closed:
            s %= self.length_m
        s = min(max(s, 0.0), self.length_m)
        i = min(int(s / self.spacing_m), len(self.s) - 2)
        f = (s - self.s[i]) / self.spacing_m
        x, y = (1 - f) * self.xy[i] + f * self.xy[i + 1]
        dh = math.remainder(float(self.heading[i + 1] - self.heading[i]), 2 * math.pi)
        return Pose(float(x), float(y), float(self.heading[i]) + f * dh)


def sample_path(
    segments: list[Segment], start: Pose, s_all: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Positions (K, 2) and headings (K,) at arc lengths s_all (sorted, from 0)
    along `segments` walked from `start`."""
    xy = np.empty((s_all.size, 2))
    heading = np.empty(s_all.size)
    ends = np.cumsum([seg.length_m for seg in segments])
    seg_index = np.minimum(np.searchsorted(ends, s_all, side="right"), len(segments) - 1)
    pose, seg_start = start, 0.0
    for k, seg in enumerate(segments):
        idx = np.nonzero(seg_index == k)[0]
        xy[idx], heading[idx] = seg.points(pose, s_all[idx] - seg_start)
        pose = seg.pose_at(pose, seg.length_m)
        seg_start += seg.length_m
    return xy, heading


def _walk(track: Track, reverse: bool) -> Centreline:
    segments = list(track.segments)
    start = track.start
    if reverse:
        if track.closed:
            start = Pose(start.x, start.y, start.heading + math.pi)
        else:
            end = track.boundary_poses()[-1]
            start = Pose(end.x, end.y, end.heading + math.pi)
        segments = [s.reversed() for s in reversed(segments)]
    total = sum(s.length_m for s in segments)
    count = max(2, int(math.ceil(total / SAMPLE_SPACING_M)) + 1)
    s_all = np.linspace(0.0, total, count)
    xy, heading = sample_path(segments, start, s_all)
    return Centreline(xy, heading, s_all, total, track.closed)
