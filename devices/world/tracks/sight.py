"""What the marker sensors can see: each marker alone, once, at its own boundary.

A robot following the line carries a marker sensor on each side of it at a
lateral offset d; each sensor sweeps the curve parallel to the line at d. A
marker is read correctly only if, on those two curves, it is under the
sensor on its own side at its own boundary and nowhere else, never together
with another marker, and with a gap to the next marker; and if it stays
clear of every part of the line. The check is made for sensors anywhere in
d +- SENSOR_WANDER_M (a robot tracking the line to within one sensor pitch).
"""

from __future__ import annotations

import math

import numpy as np

from devices.world.tracks.course_rules import refuse
from devices.world.tracks.dense import DenseLine, dense_line
from devices.world.tracks.geometry import MarkerPlace, Track, heading_vector, left_vector
from devices.world.tracks.spatial import near_pairs

# The built-in robot profiles' sensors.marker_offset_mm (paper, paper-real); a
# test keeps the two in step. check_marker_sight takes any other offset.
MARKER_SENSOR_OFFSET_M = 0.070
SENSOR_WANDER_M = 0.005
MIN_MARKER_GAP_M = 0.010  # along a sensor's path, between two markers
MIN_LINE_CLEARANCE_M = 0.005  # from a marker to the edge of any part of the line
STEP_M = 0.001


def check_marker_sight(
    track: Track, sensor_offset_m: float = MARKER_SENSOR_OFFSET_M
) -> tuple[str, ...]:
    """Refuse a track on which a marker sensor at `sensor_offset_m` from the
    line misses a marker, or where a marker comes near the line or another.
    Return, as warnings (field first, then what is wrong), the places where
    a sensor could see a marker together with another or away from its own
    boundary: there the marker sensors cannot tell markers apart, which a
    course that obeys the Robotrace rules may do (inside a 10 cm arc), and
    only the markers judge needs them to."""
    line = dense_line(track, STEP_M)
    places = track.marker_places()
    found: dict[tuple, str] = {}  # one warning a place, at the first offset that finds it
    for d in (
        sensor_offset_m - SENSOR_WANDER_M,
        sensor_offset_m,
        sensor_offset_m + SENSOR_WANDER_M,
    ):
        own = set()
        for side in (1.0, -1.0):
            own |= _check_path(track, line, places, side, d, found)
        for m, place in enumerate(places):
            if m not in own:
                mk = track.markers
                raise refuse(
                    track.source,
                    "markers.offset_mm",
                    f"a marker sensor {d * 1000:.0f} mm from the line misses"
                    f" {place.describe(len(track.segments))}, which spans"
                    f" {(mk.offset_m - mk.width_m / 2) * 1000:.0f} to"
                    f" {(mk.offset_m + mk.width_m / 2) * 1000:.0f} mm from the line;"
                    f" expected markers under the robot's marker sensors"
                    f" ({sensor_offset_m * 1000:g} +- {SENSOR_WANDER_M * 1000:g} mm)",
                )
    _check_overlap(track, places)
    _check_clearance(track, line, places)
    return tuple(found.values())


def first_place(warnings: tuple[str, ...]) -> str:
    """The first of check_marker_sight's warnings, and how many more there are."""
    more = f" (and {len(warnings) - 1} more)" if len(warnings) > 1 else ""
    return f"{warnings[0]}{more}"


def _check_overlap(track: Track, places: list[MarkerPlace]) -> None:
    """Two markers must not touch, whatever passes over them (separating axes:
    convex shapes are disjoint if and only if one of their edge normals separates them)."""
    centre, along, across = _corners(track, places)
    half = np.array([track.markers.length_m / 2, track.markers.width_m / 2])
    i, j = near_pairs(centre, centre, 2 * float(np.hypot(*half)))
    n = len(track.segments)
    for a, b in zip(i.tolist(), j.tolist()):
        if a >= b:
            continue
        axes = (along[a], across[a], along[b], across[b])
        gap = max(
            abs(float(np.dot(centre[b] - centre[a], ax)))
            - _extent(half, along[a], across[a], ax)
            - _extent(half, along[b], across[b], ax)
            for ax in axes
        )
        if gap <= 0:
            raise refuse(
                track.source,
                f"segment[{min(places[a].boundary, n - 1)}]",
                f"{places[a].describe(n)} and {places[b].describe(n)} overlap; expected"
                f" markers apart from one another (make the segment longer or the markers"
                f" smaller)",
            )


def _extent(half: np.ndarray, along: np.ndarray, across: np.ndarray, axis: np.ndarray) -> float:
    """Half the length of a marker's shadow on `axis`."""
    return half[0] * abs(float(np.dot(along, axis))) + half[1] * abs(float(np.dot(across, axis)))


def _corners(track: Track, places: list[MarkerPlace]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    centre = np.array([p.centre(track.markers) for p in places])
    along = np.array([heading_vector(p.pose.heading) for p in places])
    across = np.array([left_vector(p.pose.heading) for p in places])
    return centre, along, across


def _inside(track, centre, along, across, pts, i, j) -> np.ndarray:
    """For candidate pairs (point i, marker j): is the point on the marker?"""
    rel = pts[i] - centre[j]
    a = np.abs((rel * along[j]).sum(1))
    c = np.abs((rel * across[j]).sum(1))
    return (a <= track.markers.length_m / 2) & (c <= track.markers.width_m / 2)


def _check_path(
    track: Track,
    line: DenseLine,
    places: list[MarkerPlace],
    side: float,
    d: float,
    found: dict[tuple, str],
) -> set[int]:
    """Check the markers seen along one sensor's path; return those it sees
    at their own boundary, or cannot tell from another (each such place
    put in `found`, keyed by side and markers)."""
    n = len(track.segments)
    lateral = np.stack([-np.cos(line.heading), -np.sin(line.heading)], 1)
    path = line.xy + side * d * lateral
    centre, along, across = _corners(track, places)
    reach = math.hypot(track.markers.length_m, track.markers.width_m) / 2
    i, j = near_pairs(path, centre, reach)
    hit = _inside(track, centre, along, across, path, i, j)
    i, j = i[hit], j[hit]
    owner = np.full(path.shape[0], -1)
    confused: set[int] = set()
    twice = np.bincount(i, minlength=path.shape[0]) > 1
    under: dict[int, set[int]] = {}  # sample -> the markers under the sensor there
    for k, m in zip(i[twice[i]].tolist(), j[twice[i]].tolist()):
        under.setdefault(k, set()).add(m)
    for k, markers in under.items():  # two markers under the sensor at once
        both = tuple(sorted(markers)[:2])
        if (side, both) not in found:
            found[side, both] = _merge(
                track, line, places, side, d, both, int(line.segment[k]), 0.0
            )
        confused.update(markers)
    owner[i] = j
    runs = _runs(owner, line.closed)
    if not runs:
        return confused
    step = np.hypot(*np.diff(path, axis=0).T)
    walked = np.concatenate([[0.0], np.cumsum(step)])
    total = walked[-1] + (float(np.hypot(*(path[0] - path[-1]))) if line.closed else 0.0)
    seen = set()
    boundary_s = np.concatenate([[0.0], np.cumsum([s.length_m for s in track.segments])])
    for lo, hi, m in runs:
        place = places[m]
        b = boundary_s[place.boundary]
        if place.side == side and _run_covers(line, lo, hi, b):
            seen.add(m)
        elif m not in confused:
            mid = lo if hi < lo else (lo + hi) // 2
            k = int(line.segment[mid])
            confused.add(m)
            found.setdefault(
                (side, (m,)),
                (
                    f"segment[{min(max(k, 0), n - 1)}]: the {_side_name(side)} marker sensor"
                    f" ({d * 1000:.0f} mm from the line) passes over {place.describe(n)} while on"
                    f" {line.name(k)}, away from that marker's boundary"
                ),
            )
    for r in range(len(runs) if line.closed else len(runs) - 1):
        lo, hi, m = runs[r]
        lo2, hi2, m2 = runs[(r + 1) % len(runs)]
        if len(runs) == 1:
            break
        gap = walked[lo2] - walked[hi]
        if gap < 0:
            gap += total
        if gap < MIN_MARKER_GAP_M:
            mid = hi if lo2 < hi else (hi + lo2) // 2
            pair = tuple(sorted((m, m2)))
            if (side, pair) not in found:
                found[side, pair] = _merge(
                    track, line, places, side, d, pair, int(line.segment[mid]), gap
                )
            confused.update(pair)
    return seen | confused


def _merge(track, line, places, side, d, pair, k, gap) -> str:
    n = len(track.segments)
    a, b = (places[m].describe(n) for m in pair)
    apart = "overlapping" if gap <= 0 else f"{gap * 1000:.0f} mm apart"
    return (
        f"segment[{min(max(k, 0), n - 1)}]: {a} and {b} would be seen as one marker by the"
        f" {_side_name(side)} marker sensor ({d * 1000:.0f} mm from the line) on"
        f" {line.name(k)}: {apart} along its path, less than"
        f" {MIN_MARKER_GAP_M * 1000:g} mm"
    )


def _side_name(side: float) -> str:
    return "left" if side > 0 else "right"


def _runs(owner: np.ndarray, closed: bool) -> list[tuple[int, int, int]]:
    """Maximal runs (first, last, marker) of equal non-negative owner; on a
    closed loop a run may wrap from the end to the start (then last < first)."""
    on = owner >= 0
    edges = np.flatnonzero(np.diff(np.concatenate([[-2], owner, [-2]])) != 0)
    runs = [(int(a), int(b) - 1, int(owner[a])) for a, b in zip(edges[:-1], edges[1:]) if on[a]]
    if (
        closed
        and len(runs) > 1
        and runs[0][0] == 0
        and runs[-1][1] == owner.size - 1
        and runs[0][2] == runs[-1][2]
    ):
        first, last = runs.pop(0), runs.pop()
        runs.append((last[0], first[1], first[2]))
    return runs


def _run_covers(line: DenseLine, lo: int, hi: int, s: float) -> bool:
    """Does the run of samples lo..hi include arc length s (within a sample)?"""
    tol = 1.5 * STEP_M
    if hi >= lo:
        return line.s[lo] - tol <= s <= line.s[hi] + tol
    wrapped = s if s >= line.s[lo] - tol else s + line.length_m
    return line.s[lo] - tol <= wrapped <= line.s[hi] + line.length_m + tol


def _check_clearance(track: Track, line: DenseLine, places: list[MarkerPlace]) -> None:
    centre, along, across = _corners(track, places)
    mk, half_line = track.markers, track.line_width_m / 2
    reach = math.hypot(mk.length_m, mk.width_m) / 2 + half_line + MIN_LINE_CLEARANCE_M
    i, j = near_pairs(line.xy, centre, reach)
    rel = line.xy[i] - centre[j]
    out_a = np.maximum(np.abs((rel * along[j]).sum(1)) - mk.length_m / 2, 0.0)
    out_c = np.maximum(np.abs((rel * across[j]).sum(1)) - mk.width_m / 2, 0.0)
    clear = np.hypot(out_a, out_c) - half_line
    bad = clear < MIN_LINE_CLEARANCE_M - 1e-9
    if not bad.any():
        return
    k = int(np.flatnonzero(bad)[np.argmin(clear[bad])])
    seg = int(line.segment[i[k]])
    n = len(track.segments)
    raise refuse(
        track.source,
        f"segment[{min(max(seg, 0), n - 1)}]",
        f"{places[j[k]].describe(n)} lies {max(clear[k], 0) * 1000:.0f} mm from the edge of"
        f" the line of {line.name(seg)}; expected every marker at least"
        f" {MIN_LINE_CLEARANCE_M * 1000:g} mm clear of the line, so that only the marker"
        f" sensors see it",
    )
