"""Declared crossings (a figure-8 passes over itself), checked against rule 2-4."""

from __future__ import annotations

from devices.world.tracks.course_rules import (
    CROSSING_ANGLE_DEG,
    CROSSING_STRAIGHT_M,
    CROSSING_TOLERANCE_DEG,
    acute_angle_deg,
    crossing_angle_ok,
    refuse,
)
from devices.world.tracks.geometry import RUN_OUT_M, Crossing, Track, heading_vector


def locate_crossing(track: Track, index: int, a: int, b: int) -> Crossing:
    """The crossing of straights segment[a] and segment[b], or a ConfigError
    naming `crossing[index]` when they do not cross as the rules require."""
    field = f"crossing[{index}]"
    n = len(track.segments)
    for k in (a, b):
        if not 0 <= k < n:
            raise refuse(
                track.source, f"{field}.segments", f"expected segment indices 0..{n - 1}, got {k}"
            )
        if track.segments[k].kind != "straight":
            raise refuse(
                track.source,
                f"{field}.segments",
                f"segment[{k}] is an arc; expected both legs of a crossing to be"
                f" straights (rule 2-4)",
            )
    if a == b:
        raise refuse(
            track.source, f"{field}.segments", f"expected two different segments, got {a} twice"
        )
    poses = track.boundary_poses()
    pa, pb = poses[a], poses[b]
    ha, hb = heading_vector(pa.heading), heading_vector(pb.heading)
    cross = ha[0] * hb[1] - ha[1] * hb[0]
    la, lb = track.segments[a].length_m, track.segments[b].length_m
    if abs(cross) < 1e-9:
        t = u = -1.0  # parallel legs never cross
    else:
        dx, dy = pb.x - pa.x, pb.y - pa.y
        t = (dx * hb[1] - dy * hb[0]) / cross
        u = (dx * ha[1] - dy * ha[0]) / cross
    eps = 1e-9
    if not (-eps <= t <= la + eps and -eps <= u <= lb + eps):
        raise refuse(
            track.source,
            field,
            f"segment[{a}] and segment[{b}] do not cross;"
            f" expected the two straights of a declared crossing to intersect",
        )
    angle = acute_angle_deg(pa.heading, pb.heading)
    if not crossing_angle_ok(angle):
        raise refuse(
            track.source,
            field,
            f"segment[{a}] and segment[{b}] cross at {angle:.1f} degrees; expected"
            f" {CROSSING_ANGLE_DEG:g} +- {CROSSING_TOLERANCE_DEG:g} degrees (Robotrace rule 2-4)",
        )
    for k, along in ((a, t), (b, u)):
        before, after = _straight_around(track, k, along)
        for amount, where in ((before, "before"), (after, "after")):
            if amount < CROSSING_STRAIGHT_M - 1e-9:
                raise refuse(
                    track.source,
                    field,
                    f"segment[{k}] has only {amount:.3f} m of straight line {where} the"
                    f" crossing; expected at least {CROSSING_STRAIGHT_M:g} m on each side"
                    f" of it on both legs (Robotrace rule 2-4)",
                )
    starts = [0.0]
    for seg in track.segments:
        starts.append(starts[-1] + seg.length_m)
    x, y = pa.x + t * ha[0], pa.y + t * ha[1]
    return Crossing((a, b), (starts[a] + t, starts[b] + u), x, y, angle)


def _straight_around(track: Track, k: int, along: float) -> tuple[float, float]:
    """Straight line before and after the point `along` metres into straight
    segment[k]: through neighbouring straights (around a closed loop), and
    into an open course's run-out at either end."""
    return along + _straight_beyond(track, k, -1), track.segments[
        k
    ].length_m - along + _straight_beyond(track, k, 1)


def _straight_beyond(track: Track, k: int, step: int) -> float:
    """Length of the straights next to segment[k] in direction `step` (+1 or -1)."""
    segs, n = track.segments, len(track.segments)
    j, run = k + step, 0.0
    while True:
        if not track.closed and not 0 <= j < n:
            return run + RUN_OUT_M
        j %= n
        if j == k or segs[j].kind != "straight":
            return run
        run += segs[j].length_m
        j += step
