"""The simulator's per-robot step, compiled: motors, kinematics or dynamics, progress, sensors.

`SimParams` holds what does not change during a run; the per-robot state lives
in arrays owned by `BatchSim`. The trainer's kernel calls `place_robot`,
`step_robot` and `read_robot` directly, so batched training and the devices
share this code.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from devices.world.sim.dynamics import body_step
from devices.world.sim.kinematics import motion
from devices.world.sim.per_step import per_step
from devices.world.sim.rng import normal, uniform


class SimParams(NamedTuple):
    model: int
    track_m: float
    com_ahead_m: float
    wheel_radius_m: float
    ts: float
    w_max: float  # wheel speed at full duty, rad/s
    lag_gain: float  # 1 - exp(-Ts / tau); 1 for an ideal motor
    slip: float
    flip: float
    ahead: float  # array ahead of M
    marker_ahead: float  # marker sensors ahead of M
    lateral: np.ndarray  # (count + 2,) sensors then the two marker sensors, + left
    count: int
    line_bits: (
        np.ndarray
    )  # the raster's bit-planes (tracks/raster.py BitPlanes): (rows, cols / 8) uint8
    marker_bits: np.ndarray
    cols: int
    x0: float
    y0: float
    cell: float
    centre_xy: np.ndarray  # (2, K, 2): forward and reverse centrelines
    centre_tangent: np.ndarray  # (2, K, 2): the unit tangent at each of their samples
    period: int  # closed loop: K - 1; open track: 0
    window: int  # centreline samples searched each side per step
    spacing: float  # between centreline samples, m
    start_x: float
    start_y: float
    start_heading: float
    start_index: int
    rstart_x: float
    rstart_y: float
    rstart_heading: float
    rstart_index: int
    # the duty's path to the motors (both models)
    dead_band: float  # |duty| below this drives nothing
    gain_left: float  # 1 + mismatch / 2
    gain_right: float  # 1 - mismatch / 2
    # the loop's latency past the sample-and-hold: a command acts `delay_samples`
    # whole periods late, and `delay_frac` of a period later still (docs/model.md)
    delay_samples: int
    delay_frac: float
    # rigid-body dynamics (devices/world/sim/dynamics.py); dynamic = 0 keeps the kinematics
    dynamic: int
    dc: int  # 1: DC motors; 0: ideal speed sources
    substeps: int
    inv_mass: float
    inv_inertia: float  # 1 / yaw inertia about M
    tyre_mu: float  # the tyres' friction (inf: rigid wheels, no tyre model)
    weight: float  # m g
    support_load: float  # m g d / d_s, on the front support at rest (0: none)
    pitch_transfer: float  # m h / d_s: support load moved to the wheels per m/s^2 forward
    roll_transfer: float  # m h / a: right wheel's load moved to the left per m/s^2 rightward
    skid_mu: float  # the skid's sliding friction (0: a caster, or no support)
    skid_ahead: float  # the support's contact ahead of M
    stall_torque: float  # at the wheel, full duty
    emf_per_w: float  # (1 - i_0 / i_s) / w0: the current's fall per rad/s, in i_s
    current_cap: float  # i_limit / i_s
    # a wheel's (decay, mobility) over one substep, dynamics.motor_coefficients:
    free_decay: float  # below the current cap (damping tau_s / w0)
    free_mobility: float
    capped_decay: float  # at the cap (damping: the no-load loss)
    capped_mobility: float


class SimState(NamedTuple):
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    w_left: np.ndarray
    w_right: np.ndarray
    t: np.ndarray
    reverse: np.ndarray  # int8: 1 drives the track reversed
    index: np.ndarray  # int64: unwrapped centreline sample nearest the array's centre
    progress: np.ndarray  # the array centre's arc length, unwrapped: index and the rest
    off_track: np.ndarray  # distance of the array's centre from the line there
    rng: np.ndarray  # uint64 per-robot stream
    vx: np.ndarray  # world velocity of M (dynamics only)
    vy: np.ndarray
    omega: np.ndarray  # yaw rate (dynamics only)
    ax: np.ndarray  # M's acceleration at the last kick, robot axes (dynamics only):
    ay: np.ndarray  # + right and + forward; it sets the load transfer
    drive_line: np.ndarray  # (N, delay_samples + 2, 2): the drives sent, a ring per robot
    line_at: np.ndarray  # int64 (N,): the periods stepped since the start, the ring's head


@per_step
def place_robot(p: SimParams, s: SimState, i: int, reverse: int) -> None:
    """Put robot i at rest on the start line, driving forward (0) or reversed (1)."""
    if reverse:
        s.x[i], s.y[i], s.heading[i], s.index[i] = (
            p.rstart_x,
            p.rstart_y,
            p.rstart_heading,
            p.rstart_index,
        )
    else:
        s.x[i], s.y[i], s.heading[i], s.index[i] = (
            p.start_x,
            p.start_y,
            p.start_heading,
            p.start_index,
        )
    s.reverse[i] = reverse
    s.w_left[i] = 0.0
    s.w_right[i] = 0.0
    s.vx[i] = 0.0
    s.vy[i] = 0.0
    s.omega[i] = 0.0
    s.ax[i] = 0.0
    s.ay[i] = 0.0
    s.t[i] = 0.0
    s.drive_line[i] = 0.0  # before the start the robot was sent nothing
    s.line_at[i] = 0
    track_progress(p, s, i)


@per_step
def _drive(p: SimParams, duty: float, gain: float) -> float:
    """What reaches a motor: clipped, nothing inside the dead band, times its gain."""
    d = min(max(duty, -1.0), 1.0)
    if abs(d) < p.dead_band:
        return 0.0
    return d * gain


@per_step
def _delayed(p: SimParams, s: SimState, i: int, dl: float, dr: float) -> tuple[float, float]:
    """The drives that act this period, the loop's latency after they were sent:
    the one sent delay_samples periods ago, for the last (1 - delay_frac) of the
    period, after the one before it, for the first delay_frac (what a motor
    averages over a period, as it averages its PWM)."""
    line = s.drive_line
    size = line.shape[1]
    k = s.line_at[i]
    line[i, k % size, 0] = dl
    line[i, k % size, 1] = dr
    s.line_at[i] = k + 1
    now, before = (k - p.delay_samples) % size, (k - p.delay_samples - 1) % size
    f = p.delay_frac
    return (
        (1.0 - f) * line[i, now, 0] + f * line[i, before, 0],
        (1.0 - f) * line[i, now, 1] + f * line[i, before, 1],
    )


@per_step
def step_robot(p: SimParams, s: SimState, i: int, duty_left: float, duty_right: float) -> None:
    """Advance robot i by one sampling period."""
    dl = _drive(p, duty_left, p.gain_left)
    dr = _drive(p, duty_right, p.gain_right)
    if p.delay_samples > 0 or p.delay_frac > 0.0:
        dl, dr = _delayed(p, s, i, dl, dr)
    if p.dc == 0:
        s.w_left[i] += p.lag_gain * (dl * p.w_max - s.w_left[i])
        s.w_right[i] += p.lag_gain * (dr * p.w_max - s.w_right[i])
    if p.dynamic:
        _dynamics(p, s, i, dl, dr)
    else:
        wl, wr = s.w_left[i], s.w_right[i]
        if p.slip > 0:
            wl *= min(max(1.0 - abs(normal(s.rng, i) * p.slip), 0.0), 1.0)
            wr *= min(max(1.0 - abs(normal(s.rng, i) * p.slip), 0.0), 1.0)
        s.x[i], s.y[i], s.heading[i] = motion(
            p.model,
            s.x[i],
            s.y[i],
            s.heading[i],
            wl,
            wr,
            p.track_m,
            p.com_ahead_m,
            p.wheel_radius_m,
            p.ts,
        )
    s.t[i] += p.ts
    track_progress(p, s, i)


@njit(cache=True, inline="always")
def _dynamics(p: SimParams, s: SimState, i: int, dl: float, dr: float) -> None:
    """One period of rigid-body motion (devices/world/sim/dynamics.py)."""
    grip_l = grip_r = 1.0
    if p.slip > 0:  # the grip of each wheel varies per sample (dust, seams)
        # 1 - |n| slip, clipped, for each wheel: the two normals of one
        # Box-Muller pair, which are independent (one logarithm for both)
        radius = p.slip * math.sqrt(-2.0 * math.log(1.0 - uniform(s.rng, i)))
        angle = 2.0 * math.pi * uniform(s.rng, i)
        grip_l = max(1.0 - radius * abs(math.cos(angle)), 0.0)
        grip_r = max(1.0 - radius * abs(math.sin(angle)), 0.0)
    (
        s.x[i],
        s.y[i],
        s.heading[i],
        s.vx[i],
        s.vy[i],
        s.omega[i],
        s.w_left[i],
        s.w_right[i],
        s.ax[i],
        s.ay[i],
    ) = body_step(
        s.x[i],
        s.y[i],
        s.heading[i],
        s.vx[i],
        s.vy[i],
        s.omega[i],
        s.w_left[i],
        s.w_right[i],
        s.ax[i],
        s.ay[i],
        dl,
        dr,
        grip_l,
        grip_r,
        p.ts,
        p.substeps,
        p.wheel_radius_m,
        p.com_ahead_m,
        p.track_m,
        p.inv_mass,
        p.inv_inertia,
        (
            p.dc,
            p.stall_torque,
            p.emf_per_w,
            p.current_cap,
            p.free_decay,
            p.free_mobility,
            p.capped_decay,
            p.capped_mobility,
        ),
        (
            p.tyre_mu,
            p.weight,
            p.support_load,
            p.pitch_transfer,
            p.roll_transfer,
            p.skid_mu,
            p.skid_ahead,
        ),
    )


@njit(cache=True, inline="always")
def track_progress(p: SimParams, s: SimState, i: int) -> None:
    """Move robot i's centreline index to the sample nearest its sensor
    array's centre, searching only near the last one (continuity: a crossing
    or a close pass of another part of the line cannot pull it over).

    The array, not M, is what follows the line: M cuts every curve, and on a
    curve as tight as its distance behind the array it sits at the centre of
    curvature, equally near every point of the arc."""
    k_max = p.centre_xy.shape[1] - 1
    ax = s.x[i] - p.ahead * math.sin(s.heading[i])
    ay = s.y[i] + p.ahead * math.cos(s.heading[i])
    r = s.reverse[i]  # indexed, not sliced: a view's reference count costs more than the search
    first = s.index[i] - p.window
    best, best_d2 = s.index[i], 1e300
    if p.period > 0:  # a loop: the samples wrap, the index does not
        w = first % p.period
        for k in range(first, first + 2 * p.window + 1):
            dx, dy = p.centre_xy[r, w, 0] - ax, p.centre_xy[r, w, 1] - ay
            d2 = dx * dx + dy * dy
            if d2 < best_d2:
                best, best_d2 = k, d2
            w += 1
            if w == p.period:
                w = 0
    else:  # open track: the ends are where they are
        for k in range(max(first, 0), min(first + 2 * p.window, k_max) + 1):
            dx, dy = p.centre_xy[r, k, 0] - ax, p.centre_xy[r, k, 1] - ay
            d2 = dx * dx + dy * dy
            if d2 < best_d2:
                best, best_d2 = k, d2
    s.index[i] = best
    # between samples: the array's offset along the line's tangent there, so
    # progress is continuous (the goal is passed when it is, not up to half a
    # sample early); past an open track's ends it runs on along the tangent.
    # The tangent is the path's own at the sample, not the chord between its
    # neighbours, which at a segment's end (a gate) is turned by a quarter of
    # the sample's arc angle: an array 3 cm off the line would pass a 10 cm
    # corner's end 0.4 mm early.
    wb = best % p.period if p.period > 0 else best
    along = (ax - p.centre_xy[r, wb, 0]) * p.centre_tangent[r, wb, 0] + (
        ay - p.centre_xy[r, wb, 1]
    ) * p.centre_tangent[r, wb, 1]
    inside = 0 < best < k_max or p.period > 0
    if inside or (best == 0 and along > 0) or (best == k_max and along < 0):
        along = min(max(along, -0.5 * p.spacing), 0.5 * p.spacing)
    s.progress[i] = best * p.spacing + along
    s.off_track[i] = math.sqrt(best_d2)


@per_step
def read_robot(p: SimParams, s: SimState, i: int, sensors: np.ndarray, markers: np.ndarray) -> None:
    """Fill row i of sensors (N, count) and markers (N, 2) from the raster."""
    hx, hy = -math.sin(s.heading[i]), math.cos(s.heading[i])
    cx, cy = s.x[i] + p.ahead * hx, s.y[i] + p.ahead * hy
    rows = p.line_bits.shape[0]
    for j in range(p.lateral.size):
        if j == p.count:  # the marker sensors' row
            cx, cy = s.x[i] + p.marker_ahead * hx, s.y[i] + p.marker_ahead * hy
        px = cx - hy * p.lateral[j]  # the left unit vector is (-hy, hx)
        py = cy + hx * p.lateral[j]
        col = int(math.floor((px - p.x0) / p.cell))
        row = int(math.floor((py - p.y0) / p.cell))
        inside = 0 <= col < p.cols and 0 <= row < rows
        if j < p.count:
            on = inside and (p.line_bits[row, col >> 3] >> (col & 7)) & 1 != 0
            if p.flip > 0 and uniform(s.rng, i) < p.flip:
                on = not on
            sensors[i, j] = on
        else:
            markers[i, j - p.count] = (
                inside and (p.marker_bits[row, col >> 3] >> (col & 7)) & 1 != 0
            )


@per_step
def step_all(
    p: SimParams,
    s: SimState,
    duty_left: np.ndarray,
    duty_right: np.ndarray,
    sensors: np.ndarray,
    markers: np.ndarray,
) -> None:
    for i in range(s.x.size):
        step_robot(p, s, i, duty_left[i], duty_right[i])
        read_robot(p, s, i, sensors, markers)


@per_step
def read_all(p: SimParams, s: SimState, sensors: np.ndarray, markers: np.ndarray) -> None:
    for i in range(s.x.size):
        read_robot(p, s, i, sensors, markers)
