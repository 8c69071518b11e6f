"""The line sampled densely for the load-time checks, run-outs included."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from devices.world.tracks.geometry import Segment, Track, sample_path


@dataclass(frozen=True, eq=False)
class DenseLine:
    """Samples of the painted line driving forward. `segment` is the segment
    index of each sample: -1 for an open course's run-out before the start
    line, len(segments) for the one after the goal; `s` is the forward arc
    length (negative on the first run-out, beyond the goal on the second).
    On a closed loop the samples cover [0, length) once."""

    s: np.ndarray
    xy: np.ndarray
    heading: np.ndarray
    segment: np.ndarray
    length_m: float
    closed: bool
    segment_count: int

    def name(self, k: int) -> str:
        if k < 0:
            return "the run-out before the start line"
        if k >= self.segment_count:
            return "the run-out after the goal line"
        return f"segment[{k}]"

    def along(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """Distance along the line between samples i and j (the short way round a loop)."""
        d = np.abs(self.s[i] - self.s[j])
        return np.minimum(d, self.length_m - d) if self.closed else d


def dense_line(track: Track, step_m: float) -> DenseLine:
    segments = list(track.segments)
    length = track.length_m
    count = max(2, int(np.ceil(length / step_m)))
    s = np.linspace(0.0, length, count, endpoint=not track.closed)
    xy, heading = sample_path(segments, track.start, s)
    ends = np.cumsum([seg.length_m for seg in segments])
    segment = np.minimum(np.searchsorted(ends, s, side="right"), len(segments) - 1)
    if not track.closed:
        parts_s, parts_xy, parts_h, parts_k = [s], [xy], [heading], [segment]
        for (pose, run), sign, k in zip(track.run_outs(), (-1.0, 1.0), (-1, len(segments))):
            u = np.arange(1, int(np.ceil(run / step_m)) + 1) * step_m
            pxy, _ = Segment("straight", run).points(pose, u)
            base = 0.0 if sign < 0 else length
            parts_s.append(base + sign * u)
            parts_xy.append(pxy)
            parts_h.append(np.full(u.size, pose.heading if sign > 0 else track.start.heading))
            parts_k.append(np.full(u.size, k))
        s, xy = np.concatenate(parts_s), np.concatenate(parts_xy)
        heading, segment = np.concatenate(parts_h), np.concatenate(parts_k)
        order = np.argsort(s, kind="stable")
        s, xy, heading, segment = s[order], xy[order], heading[order], segment[order]
    return DenseLine(s, xy, heading, segment, length, track.closed, len(segments))
