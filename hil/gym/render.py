"""RGB frames of the line follower (render_mode="rgb_array", docs/gym.md):
the track's line, the robot's pose and its sensor array, in numpy alone.

The line is drawn once per environment, at a fixed scale that fits the
track's bounding box in the frame; each frame copies that picture and marks
the robot on it: its centre of mass M as a disc, a spoke from M to the array
(the way it drives), and each sensor as a dot, green where it sees the line.
A few hundred pixels a frame, so a video costs little more than the steps.
"""

from __future__ import annotations

import math

import numpy as np

from devices.world.tracks.geometry import Track, heading_vector, left_vector
from hil.rules import ArrayGeometry

SIZE = 240  # pixels, square
PAD = 12  # pixels between the track's bounding box and the frame's edge
FLOOR = (40, 40, 40)  # a Robotrace floor is black, its line white
LINE = (235, 235, 235)
BODY = (220, 50, 50)
SENSOR_OFF = (70, 110, 230)
SENSOR_ON = (40, 220, 80)
BODY_RADIUS_PX = 4


def _disc(radius: int) -> tuple[np.ndarray, np.ndarray]:
    """The pixel offsets (rows, cols) of a filled disc."""
    r = np.arange(-radius, radius + 1)
    dr, dc = np.meshgrid(r, r, indexing="ij")
    inside = dr**2 + dc**2 <= radius**2 + radius  # rounded outward: radius 1 is 3x3
    return dr[inside], dc[inside]


class TrackPicture:
    """The track drawn at `size` x `size` pixels; `frame(pose, sensors)` adds the robot."""

    def __init__(self, track: Track, geometry: ArrayGeometry, size: int = SIZE) -> None:
        self.size = size
        self.geometry = geometry
        paths = [(track.centreline(False).xy, track.centreline(False).s)]
        for start, length in track.run_outs():  # an open course's line goes on beyond its ends
            paths.append(
                (_straight(start.x, start.y, start.heading, length), np.array([0.0, length]))
            )
        every = np.concatenate([xy for xy, _ in paths])
        lo, hi = every.min(axis=0), every.max(axis=0)
        self.centre = (lo + hi) / 2
        span = float(max(hi - lo))
        self.scale = (size - 2 * PAD) / span if span > 0 else 1.0  # pixels per metre
        picture = np.empty((size, size, 3), np.uint8)
        picture[:] = FLOOR
        half_width = max(1, round(track.line_width_m * self.scale / 2))
        for xy, s in paths:
            # samples half a pixel apart, so the drawn line has no gaps at any scale
            fine = np.linspace(s[0], s[-1], max(2, math.ceil((s[-1] - s[0]) * self.scale * 2) + 1))
            points = np.stack([np.interp(fine, s, xy[:, 0]), np.interp(fine, s, xy[:, 1])], 1)
            self._stamp(picture, points, half_width, LINE)
        self.background = picture

    def pixel(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Rows and columns of points (m): +x to the right, +y up."""
        col = np.floor(self.size / 2 + (np.asarray(x) - self.centre[0]) * self.scale)
        row = np.floor(self.size / 2 - (np.asarray(y) - self.centre[1]) * self.scale)
        return row.astype(np.int64), col.astype(np.int64)

    def sensor_points(self, x: float, y: float, heading: float) -> np.ndarray:
        """(count, 2) positions (m) of the sensors of a robot at M = (x, y)."""
        hx, hy = heading_vector(heading)
        lx, ly = left_vector(heading)
        ahead, lateral = self.geometry.ahead_m, self.geometry.lateral_m
        return np.stack([x + ahead * hx + lateral * lx, y + ahead * hy + lateral * ly], axis=1)

    def frame(
        self, pose: tuple[float, float, float] | None = None, sensors: np.ndarray | None = None
    ) -> np.ndarray:
        """A (size, size, 3) uint8 picture; `pose` (x, y, heading) of M, None
        for the track alone; `sensors` the (count,) bits the robot reads."""
        picture = self.background.copy()
        if pose is None:
            return picture
        x, y, heading = (float(v) for v in pose)
        points = self.sensor_points(x, y, heading)
        array_centre = points.mean(axis=0)
        spoke = np.linspace((x, y), array_centre, 16)
        self._stamp(picture, spoke, 0, BODY)
        self._stamp(picture, np.array([[x, y]]), BODY_RADIUS_PX, BODY)
        lit = np.zeros(len(points), bool) if sensors is None else np.asarray(sensors, bool)
        self._stamp(picture, points[~lit], 0, SENSOR_OFF)
        self._stamp(picture, points[lit], 0, SENSOR_ON)
        return picture

    def _stamp(self, picture: np.ndarray, points: np.ndarray, radius: int, colour) -> None:
        """Paint a disc of `radius` pixels at each point (m); what falls outside is cut."""
        if len(points) == 0:
            return
        rows, cols = self.pixel(points[:, 0], points[:, 1])
        dr, dc = _disc(radius)
        rows, cols = (rows[:, None] + dr).ravel(), (cols[:, None] + dc).ravel()
        inside = (rows >= 0) & (rows < self.size) & (cols >= 0) & (cols < self.size)
        picture[rows[inside], cols[inside]] = colour


def _straight(x: float, y: float, heading: float, length: float) -> np.ndarray:
    hx, hy = heading_vector(heading)
    return np.array([[x, y], [x + length * hx, y + length * hy]])
