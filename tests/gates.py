"""A referee's light gates, for checking the judge against something it does
not share: a gate across the line at the end of every segment, and the
segments a run completed counted as the gates its sensor array crossed, in
driving order. Only the poses of the run and the track's segment ends go in
(no centreline projection, no progress tracking)."""

from __future__ import annotations

import math

GATE_HALF_WIDTH_M = 0.12  # a gate reaches this far each side of the line


def gates(track, reverse: bool) -> list[tuple[float, float, float, float]]:
    """(x, y, hx, hy) of the end of each segment in driving order: a point on
    the line and the driving direction's unit vector there."""
    poses = track.boundary_poses()
    if not reverse:
        return [(p.x, p.y, -math.sin(p.heading), math.cos(p.heading)) for p in poses[1:]]
    # reversed, the segments are met last to first, heading the other way
    return [(p.x, p.y, math.sin(p.heading), -math.cos(p.heading)) for p in poses[:-1][::-1]]


def gates_crossed(track, reverse: bool, poses, ahead_m: float) -> int:
    """How many gates the array (ahead_m in front of M) crossed in order,
    going forward through each: `poses` are (x, y, heading) of M, frame by
    frame."""
    todo = gates(track, reverse)
    done, before = 0, None  # before: the array's distance past the next gate, last frame
    for x, y, heading in poses:
        ax, ay = x - ahead_m * math.sin(heading), y + ahead_m * math.cos(heading)
        while done < len(todo):
            gx, gy, hx, hy = todo[done]
            along = (ax - gx) * hx + (ay - gy) * hy
            across = abs((ax - gx) * -hy + (ay - gy) * hx)
            if before is not None and before < 0 <= along and across < GATE_HALF_WIDTH_M:
                done, before = done + 1, None  # and try the next gate on this frame
                continue
            before = along
            break
    return done
