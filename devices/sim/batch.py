"""A batch of N simulated robots on one track, stepped together as arrays.

The shape follows Gymnasium's vector environments: `reset(which, reverse)`
places robots at the start line, `step(duty_left, duty_right)` advances every
robot by one sampling period and returns what their sensors read. The same
class with N = 1 is the in-process simulator device.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from devices.robot import RobotProfile
from devices.sim.kinematics import MODELS, Geometry
from devices.tracks import Track
from devices.tracks.raster import LINE, MARKER, raster_for

START_PAST_LINE_M = 0.010     # the array starts this far past the start marker's far edge


@dataclass
class BatchReading:
    """What N robots read after a step. Arrays are views valid until the next step."""

    sensors: np.ndarray       # (N, count) bool, column i = sensor i (0 = leftmost)
    markers: np.ndarray       # (N, 2) bool: left and right marker sensors
    t_s: np.ndarray           # (N,) device time since each robot's episode start
    # Ground truth, which only a simulator knows:
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    progress_m: np.ndarray    # arc length driven along the track, unwrapped
    off_track_m: np.ndarray   # distance of M from the centreline


class BatchSim:
    def __init__(self, profile: RobotProfile, track: Track, n: int = 1,
                 seed: int | np.random.Generator | None = 0, model: str | None = None) -> None:
        self.profile, self.track, self.n = profile, track, n
        self.step_fn = MODELS[model or profile.kinematics]
        self.geometry = Geometry(profile.width_m, profile.com_ahead_of_axle_m, profile.wheel_radius_m)
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self.raster = raster_for(track)
        lines = (track.centreline(False), track.centreline(True))
        self.spacing = lines[0].spacing_m
        self.samples = len(lines[0].s)
        self.period = self.samples - 1 if track.closed else 0   # last sample repeats the first
        self.centre_xy = np.stack([c.xy for c in lines])        # (2, K, 2)
        # Search for M's nearest centreline sample within twice the furthest it
        # can move in one period (straight ahead, or swung round by a spin).
        reach = profile.max_speed_m_s * (1 + 2 * profile.com_ahead_of_axle_m / profile.width_m)
        window = int(np.ceil(2 * reach * profile.ts_s / self.spacing)) + 2
        self._offsets = np.arange(-window, window + 1)
        lateral = np.array(profile.sensor_lateral_m() + [profile.marker_sensor_offset_m,
                                                         -profile.marker_sensor_offset_m])
        self._lateral = lateral[None, :]
        self._ahead = profile.array_ahead_of_com_m
        self._count = profile.sensor_count
        self._wmax = profile.max_wheel_speed_rad_s
        self._lag_gain = (1.0 if profile.motor_lag_s == 0
                          else float(-np.expm1(-profile.ts_s / profile.motor_lag_s)))
        z = np.zeros(n)
        self.x, self.y, self.heading = z.copy(), z.copy(), z.copy()
        self.w_left, self.w_right, self.t = z.copy(), z.copy(), z.copy()
        self.reverse = np.zeros(n, bool)
        self.index = np.zeros(n, np.int64)           # unwrapped centreline sample index
        self.reset(np.ones(n, bool), self.reverse)

    # -- episode control ---------------------------------------------------
    def start_pose_s(self) -> float:
        """Arc length of M at the start: the array just past the start marker."""
        array_s = self.track.markers.length_m / 2 + START_PAST_LINE_M
        return array_s - self._ahead

    def reset(self, which: np.ndarray, reverse: np.ndarray) -> BatchReading:
        """Place the robots in `which` at the start, driving forward or reversed."""
        which = np.asarray(which, bool)
        s0 = self.start_pose_s()
        for i in np.nonzero(which)[0]:
            rev = bool(reverse[i])
            # squared up to the start line, as an operator places a robot, even
            # where the track behind the line curves
            p = self.track.centreline(rev).pose_at(0.0)
            self.x[i] = p.x - s0 * np.sin(p.heading)
            self.y[i] = p.y + s0 * np.cos(p.heading)
            self.heading[i] = p.heading
            self.reverse[i] = rev
            self.index[i] = int(round(s0 / self.spacing)) if self.track.closed else max(
                int(round(s0 / self.spacing)), 0)
        self.w_left[which] = 0.0
        self.w_right[which] = 0.0
        self.t[which] = 0.0
        return self.read()

    # -- one sampling period -----------------------------------------------
    def step(self, duty_left: np.ndarray, duty_right: np.ndarray) -> BatchReading:
        p = self.profile
        target_l = np.clip(duty_left, -1.0, 1.0) * self._wmax
        target_r = np.clip(duty_right, -1.0, 1.0) * self._wmax
        self.w_left += self._lag_gain * (target_l - self.w_left)
        self.w_right += self._lag_gain * (target_r - self.w_right)
        w_l, w_r = self.w_left, self.w_right
        if p.wheel_slip > 0:
            slip = np.clip(1.0 - np.abs(self.rng.normal(0.0, p.wheel_slip, (2, self.n))), 0.0, 1.0)
            w_l, w_r = w_l * slip[0], w_r * slip[1]
        self.x, self.y, self.heading = self.step_fn(self.x, self.y, self.heading, w_l, w_r,
                                                    self.geometry, p.ts_s)
        self.t += p.ts_s
        self._track_progress()
        return self.read()

    def _track_progress(self) -> None:
        cand = self.index[:, None] + self._offsets[None, :]
        wrapped = np.mod(cand, self.period) if self.period else np.clip(cand, 0, self.samples - 1)
        pts = self.centre_xy[self.reverse.astype(np.intp)[:, None], wrapped]     # (N, W, 2)
        d2 = (pts[..., 0] - self.x[:, None]) ** 2 + (pts[..., 1] - self.y[:, None]) ** 2
        best = np.argmin(d2, axis=1)
        rows = np.arange(self.n)
        self.index = cand[rows, best]
        self._off_track = np.sqrt(d2[rows, best])

    def read(self) -> BatchReading:
        hx, hy = -np.sin(self.heading), np.cos(self.heading)
        cx = self.x + self._ahead * hx
        cy = self.y + self._ahead * hy
        # left unit vector is (-hy, hx)
        px = cx[:, None] - hy[:, None] * self._lateral
        py = cy[:, None] + hx[:, None] * self._lateral
        bits = self.raster.read(px, py)
        sensors = (bits[:, :self._count] & LINE).astype(bool)
        if self.profile.sensor_flip > 0:
            sensors ^= self.rng.random(sensors.shape) < self.profile.sensor_flip
        markers = (bits[:, self._count:] & MARKER).astype(bool)
        if not hasattr(self, "_off_track"):
            self._track_progress()
        return BatchReading(sensors, markers, self.t.copy(), self.x.copy(), self.y.copy(),
                            self.heading.copy(), self.index * self.spacing, self._off_track.copy())
