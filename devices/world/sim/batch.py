"""A batch of N simulated robots on one track, stepped together.

The shape follows Gymnasium's vector environments: `reset(which, reverse)`
places robots at the start line, `step(duty_left, duty_right)` advances every
robot by one sampling period and returns what their sensors read. The same
class with N = 1 is the in-process simulator device. The per-robot work is
the compiled code of devices/world/sim/physics.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from devices.world.profiles import GRAVITY_M_S2, RobotProfile
from devices.world.sim import physics
from devices.world.sim.dynamics import motor_coefficients
from devices.world.sim.kinematics import MODEL_IDS
from devices.world.sim.rng import seed_states
from devices.world.tracks import Track
from devices.world.tracks.raster import planes_for, raster_for

START_PAST_LINE_M = 0.010  # the array starts this far past the start marker's far edge


@dataclass
class BatchReading:
    """What N robots read after a step."""

    sensors: np.ndarray  # (N, count) bool, column i = sensor i (0 = leftmost)
    markers: np.ndarray  # (N, 2) bool: left and right marker sensors
    t_s: np.ndarray  # (N,) device time since each robot's episode start
    # Ground truth, which only a simulator knows:
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    progress_m: np.ndarray  # the array's arc length along the track, unwrapped
    off_track_m: np.ndarray  # distance of the array's centre from the centreline


SUBSTEP_S = 0.010  # the dynamics' longest step: one per 10 ms sample (docs/model.md)


def start_array_s(track: Track) -> float:
    """Arc length of the array's centre at the start, where progress begins:
    just past the start marker."""
    return track.markers.length_m / 2 + START_PAST_LINE_M


def start_pose_s(profile: RobotProfile, track: Track) -> float:
    """Arc length of M at the start, the array's length ahead of it behind."""
    return start_array_s(track) - profile.array_ahead_of_com_m


def _starts(profile: RobotProfile, track: Track, spacing: float) -> tuple[np.ndarray, ...]:
    """M's pose at the start, forward and reversed: squared up to the start
    line, as an operator places a robot, even where the track behind it curves."""
    s0 = start_pose_s(profile, track)
    x, y, heading, index = np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2, np.int64)
    for rev in (0, 1):
        p = track.centreline(bool(rev)).pose_at(0.0)
        x[rev] = p.x - s0 * np.sin(p.heading)
        y[rev] = p.y + s0 * np.cos(p.heading)
        heading[rev] = p.heading
        index[rev] = int(round(start_array_s(track) / spacing))  # progress is the array's
    return x, y, heading, index


def support_params(profile: RobotProfile) -> dict[str, float]:
    """The normal loads' constants (dynamics.normal_loads) and the skid's."""
    weight = profile.mass_kg * GRAVITY_M_S2
    mh = profile.mass_kg * profile.com_height_m
    has_support = profile.support != "none"
    return dict(
        tyre_mu=profile.mu,
        weight=weight,
        support_load=weight * profile.support_share,
        pitch_transfer=mh / profile.support_ahead_of_axle_m if has_support else 0.0,
        roll_transfer=mh / profile.width_m,
        skid_mu=profile.skid_mu if has_support else 0.0,
        skid_ahead=profile.support_ahead_of_axle_m - profile.com_ahead_of_axle_m
        if has_support
        else 0.0,
    )


def latency_in_periods(profile: RobotProfile) -> tuple[int, float]:
    """The loop's latency as whole sampling periods and the fraction of one left."""
    periods = profile.latency_s / profile.ts_s
    whole = int(np.floor(periods + 1e-9))  # 20 ms at 10 ms is 2 periods, not 1.999...
    return whole, max(periods - whole, 0.0)


def sim_params(profile: RobotProfile, track: Track, model: str | None = None) -> physics.SimParams:
    raster, planes = raster_for(track), planes_for(track)
    lines = (track.centreline(False), track.centreline(True))
    spacing = lines[0].spacing_m
    samples = len(lines[0].s)
    # Search for the array's nearest centreline sample within twice the furthest it
    # can move in one period (straight ahead, or swung round by a spin).
    reach = profile.max_speed_m_s * (1 + 2 * profile.sensors_ahead_of_axle_m / profile.width_m)
    window = int(np.ceil(2 * reach * profile.ts_s / spacing)) + 2
    lateral = profile.sensor_lateral_m() + [
        profile.marker_sensor_offset_m,
        -profile.marker_sensor_offset_m,
    ]
    dc = profile.motor_model == "dc"
    lag_gain = (
        1.0 if profile.motor_lag_s == 0 else float(-np.expm1(-profile.ts_s / profile.motor_lag_s))
    )
    stall_current = profile.stall_current_a if dc else 1.0
    idle = profile.no_load_current_a / stall_current
    w_max = profile.max_wheel_speed_rad_s
    substeps = max(1, int(np.ceil(profile.ts_s / SUBSTEP_S - 1e-9)))
    h, inertia = profile.ts_s / substeps, profile.wheel_inertia_kg_m2
    free = capped = (1.0, 0.0)
    if dc:
        free = motor_coefficients(inertia, profile.stall_torque_nm / w_max, h)
        capped = motor_coefficients(inertia, profile.stall_torque_nm * idle / w_max, h)
    start_x, start_y, start_heading, start_index = _starts(profile, track, spacing)
    delay_samples, delay_frac = latency_in_periods(profile)
    return physics.SimParams(
        model=MODEL_IDS[model or profile.kinematics],
        track_m=profile.width_m,
        com_ahead_m=profile.com_ahead_of_axle_m,
        wheel_radius_m=profile.wheel_radius_m,
        ts=profile.ts_s,
        w_max=w_max,
        lag_gain=lag_gain,
        slip=profile.wheel_slip,
        flip=profile.sensor_flip,
        ahead=profile.array_ahead_of_com_m,
        marker_ahead=profile.marker_ahead_of_com_m,
        lateral=np.array(lateral),
        count=profile.sensor_count,
        line_bits=planes.line,
        marker_bits=planes.marker,
        cols=planes.cols,
        x0=raster.x0,
        y0=raster.y0,
        cell=raster.cell_m,
        centre_xy=np.ascontiguousarray(np.stack([c.xy for c in lines])),
        centre_tangent=np.ascontiguousarray(
            np.stack([np.stack([-np.sin(c.heading), np.cos(c.heading)], 1) for c in lines])
        ),
        period=samples - 1 if track.closed else 0,
        window=window,
        spacing=spacing,
        start_x=start_x[0],
        start_y=start_y[0],
        start_heading=start_heading[0],
        start_index=int(start_index[0]),
        rstart_x=start_x[1],
        rstart_y=start_y[1],
        rstart_heading=start_heading[1],
        rstart_index=int(start_index[1]),
        dead_band=profile.dead_band,
        gain_left=1.0 + profile.gain_mismatch / 2,
        gain_right=1.0 - profile.gain_mismatch / 2,
        delay_samples=delay_samples,
        delay_frac=delay_frac,
        dynamic=int(profile.dynamic),
        dc=int(dc),
        substeps=substeps,
        inv_mass=1.0 / profile.mass_kg if profile.dynamic else 0.0,
        inv_inertia=1.0 / profile.yaw_inertia_kg_m2 if profile.dynamic else 0.0,
        **support_params(profile),
        stall_torque=profile.stall_torque_nm,
        emf_per_w=(1.0 - idle) / w_max,
        current_cap=profile.current_limit_a / stall_current,
        free_decay=free[0],
        free_mobility=free[1],
        capped_decay=capped[0],
        capped_mobility=capped[1],
    )


class BatchSim:
    def __init__(
        self,
        profile: RobotProfile,
        track: Track,
        n: int = 1,
        seed: int = 0,
        model: str | None = None,
    ) -> None:
        self.profile, self.track, self.n = profile, track, n
        self.params = sim_params(profile, track, model)
        self.spacing = track.centreline(False).spacing_m
        z = np.zeros(n)
        self.state = physics.SimState(
            x=z.copy(),
            y=z.copy(),
            heading=z.copy(),
            w_left=z.copy(),
            w_right=z.copy(),
            t=z.copy(),
            reverse=np.zeros(n, np.int8),
            index=np.zeros(n, np.int64),
            progress=z.copy(),
            off_track=z.copy(),
            rng=seed_states(seed, n),
            vx=z.copy(),
            vy=z.copy(),
            omega=z.copy(),
            ax=z.copy(),
            ay=z.copy(),
            drive_line=np.zeros((n, self.params.delay_samples + 2, 2)),
            line_at=np.zeros(n, np.int64),
        )
        self._sensors = np.zeros((n, profile.sensor_count), bool)
        self._markers = np.zeros((n, 2), bool)
        self.reset(np.ones(n, bool), np.zeros(n, bool))

    # Per-robot state, by name (views into self.state).
    x = property(lambda self: self.state.x)
    y = property(lambda self: self.state.y)
    heading = property(lambda self: self.state.heading)
    w_left = property(lambda self: self.state.w_left)
    w_right = property(lambda self: self.state.w_right)

    def reseed(self, i: int, seed: int) -> None:
        """Give robot i a fresh noise stream (the one-robot device, per episode)."""
        self.state.rng[i] = seed_states(seed, 1)[0]

    def start_pose_s(self) -> float:
        """Arc length of M at the start: the array just past the start marker."""
        return start_pose_s(self.profile, self.track)

    def reset(self, which: np.ndarray, reverse: np.ndarray) -> BatchReading:
        """Place the robots in `which` at the start, driving forward or reversed."""
        for i in np.nonzero(np.asarray(which, bool))[0]:
            physics.place_robot(self.params, self.state, int(i), int(bool(reverse[i])))
        return self.read()

    def step(self, duty_left: np.ndarray, duty_right: np.ndarray) -> BatchReading:
        physics.step_all(
            self.params,
            self.state,
            np.asarray(duty_left, float),
            np.asarray(duty_right, float),
            self._sensors,
            self._markers,
        )
        return self._reading()

    def read(self) -> BatchReading:
        physics.read_all(self.params, self.state, self._sensors, self._markers)
        return self._reading()

    def _reading(self) -> BatchReading:
        s = self.state
        return BatchReading(
            self._sensors.copy(),
            self._markers.copy(),
            s.t.copy(),
            s.x.copy(),
            s.y.copy(),
            s.heading.copy(),
            s.progress.copy(),
            s.off_track.copy(),
        )
