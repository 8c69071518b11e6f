"""The line may come close to itself only at a declared crossing."""

from __future__ import annotations

import numpy as np

from devices.world.tracks.course_rules import ARRAY_WIDTH_M, SAME_PART_M, refuse
from devices.world.tracks.dense import DenseLine, dense_line
from devices.world.tracks.geometry import Track, sample_path
from devices.world.tracks.spatial import near_pairs

STEP_M = 0.010
CHUNK = 4096  # samples compared at a time, to bound memory on long tracks
# around a declared crossing, both legs may pass this close to each other
# (along each leg from the crossing point: where two straight legs at 90
# degrees are closer than the array's width)
CROSSING_ZONE_M = ARRAY_WIDTH_M


def check_proximity(track: Track) -> None:
    """Refuse any place other than a declared crossing where two parts of the
    line are closer than the sensor array's width, naming both segments."""
    line = dense_line(track, STEP_M)
    best = None  # (gap, i, j) of the closest forbidden pair
    for lo in range(0, line.s.size, CHUNK):
        i, j = near_pairs(line.xy, line.xy[lo : lo + CHUNK], ARRAY_WIDTH_M)
        j = j + lo
        keep = (i < j) & (line.along(i, j) > SAME_PART_M) & ~_at_crossing(track, line, i, j)
        if keep.any():
            i, j = i[keep], j[keep]
            gap = np.hypot(*(line.xy[i] - line.xy[j]).T)
            k = int(np.argmin(gap))
            if best is None or gap[k] < best[0]:
                best = (float(gap[k]), int(i[k]), int(j[k]))
    if best is None:
        return
    gap, i, j = best
    gap = _refined_gap(track, line, i, j, gap)
    first, second = sorted((int(line.segment[i]), int(line.segment[j])))
    real = [k for k in (first, second) if 0 <= k < line.segment_count]
    x, y = (line.xy[i] + line.xy[j]) / 2
    raise refuse(
        track.source,
        f"segment[{real[0]}]" if real else "segment",
        f"{line.name(first)} passes {gap * 1000:.0f} mm from {line.name(second)}"
        f" (near x={x:.3f} m, y={y:.3f} m); expected parts of the line to stay at least"
        f" {ARRAY_WIDTH_M * 1000:g} mm apart (the width of the sensor array) except at a"
        f" declared [[crossing]] (Robotrace rule 2-4 allows the line to cross itself,"
        f" nothing else)",
    )


def _refined_gap(track: Track, line: DenseLine, i: int, j: int, gap: float) -> float:
    """The closest approach near samples i and j, to a tenth of a millimetre
    (the samples are STEP_M apart, so two lines on top of one another can
    read 5 mm apart)."""
    if not (
        0 <= line.segment[i] < line.segment_count and 0 <= line.segment[j] < line.segment_count
    ):
        return gap
    fine = np.linspace(-STEP_M, STEP_M, 201)
    si = np.clip(line.s[i] + fine, 0.0, line.length_m)
    sj = np.clip(line.s[j] + fine, 0.0, line.length_m)
    pi, _ = sample_path(list(track.segments), track.start, si)
    pj, _ = sample_path(list(track.segments), track.start, sj)
    d = np.hypot(pi[:, None, 0] - pj[None, :, 0], pi[:, None, 1] - pj[None, :, 1])
    return min(gap, float(d.min()))


def _at_crossing(track: Track, line: DenseLine, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Pairs with one sample on each leg of a declared crossing, near it."""
    exempt = np.zeros(i.size, bool)
    for c in track.crossings:
        near_i = [np.abs(_along_to(line, i, s)) <= CROSSING_ZONE_M for s in c.s_m]
        near_j = [np.abs(_along_to(line, j, s)) <= CROSSING_ZONE_M for s in c.s_m]
        exempt |= (near_i[0] & near_j[1]) | (near_i[1] & near_j[0])
    return exempt


def _along_to(line: DenseLine, idx: np.ndarray, s: float) -> np.ndarray:
    """Signed forward arc length from s to each sample (the short way round a loop)."""
    d = line.s[idx] - s
    if line.closed:
        d = (d + line.length_m / 2) % line.length_m - line.length_m / 2
    return d
