"""The track painted onto a grid, so that reading 32 sensors is one lookup.

Bit 0 of a cell is the line, bit 1 a side marker. Cells are 1 mm (coarser
only for very large tracks), so a sensor's "on the line" test is exact to
half a millimetre, which is well inside the 19 mm line and the 5 mm pitch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from devices.world.tracks.geometry import Pose, Segment, Track, heading_vector, left_vector

LINE = 1
MARKER = 2
MARGIN_M = 0.5  # room around the track for a robot that wanders off
MAX_CELLS = 40_000_000  # beyond this the cell size doubles
# the coarsest cell a track may need: a quarter of the 19 mm line, so the
# array still reads it (a track up to about 25 m x 25 m)
MAX_CELL_M = 0.004


@dataclass(frozen=True, eq=False)
class Raster:
    bits: np.ndarray  # (rows, cols) uint8, row = y, col = x
    x0: float
    y0: float
    cell_m: float

    def read(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bits under each point; zero for points off the grid."""
        col = np.floor((x - self.x0) / self.cell_m).astype(np.intp)
        row = np.floor((y - self.y0) / self.cell_m).astype(np.intp)
        rows, cols = self.bits.shape
        inside = (col >= 0) & (col < cols) & (row >= 0) & (row < rows)
        np.clip(col, 0, cols - 1, out=col)
        np.clip(row, 0, rows - 1, out=row)
        return np.where(inside, self.bits[row, col], 0).astype(np.uint8)


@dataclass(frozen=True, eq=False)
class BitPlanes:
    """The raster's line and marker bits, eight cells to a byte (bit k of
    byte c is cell 8 c + k). What the simulator reads 34 times a step: an
    eighth of the byte-per-cell raster's memory (paper-train's line plane is
    1.5 MB, about what a core's cache holds here; its raster 12 MB)."""

    line: np.ndarray  # (rows, ceil(cols / 8)) uint8
    marker: np.ndarray
    cols: int


def packed(bits: np.ndarray) -> BitPlanes:
    def plane(mask: int) -> np.ndarray:
        return np.packbits((bits & mask) != 0, axis=1, bitorder="little")

    return BitPlanes(plane(LINE), plane(MARKER), bits.shape[1])


def extent(track: Track) -> tuple[np.ndarray, np.ndarray, float]:
    """The grid's corners (x, y) and its cell size for `track`."""
    ends = [
        [p.x + length * hx, p.y + length * hy]
        for p, length in track.run_outs()
        for hx, hy in [heading_vector(p.heading)]
    ]
    both = np.concatenate(
        [track.centreline(False).xy, track.centreline(True).xy, np.reshape(ends, (-1, 2))]
    )
    reach = MARGIN_M + track.markers.offset_m + track.markers.width_m
    lo = both.min(axis=0) - reach
    hi = both.max(axis=0) + reach
    cell = 0.001
    while ((hi - lo) / cell).prod() > MAX_CELLS:
        cell *= 2
    return lo, hi, cell


@lru_cache(maxsize=8)
def planes_for(track: Track) -> BitPlanes:
    return packed(raster_for(track).bits)


@lru_cache(maxsize=8)
def raster_for(track: Track) -> Raster:
    lo, hi, cell = extent(track)
    shape = (int(math.ceil((hi[1] - lo[1]) / cell)), int(math.ceil((hi[0] - lo[0]) / cell)))
    grid = Raster(np.zeros(shape, np.uint8), float(lo[0]), float(lo[1]), cell)
    poses = track.boundary_poses()
    # every segment is painted, so both legs of a crossing are on the grid
    for seg, start in zip(track.segments, poses):
        _paint_segment(grid, seg, start, track.line_width_m / 2)
    for start, length in track.run_outs():
        _paint_segment(grid, Segment("straight", length), start, track.line_width_m / 2)
    for place in track.marker_places():
        _paint_marker(grid, track, place.pose, place.side)
    return grid


def _window(grid: Raster, lo: np.ndarray, hi: np.ndarray):
    rows, cols = grid.bits.shape
    c0 = max(int((lo[0] - grid.x0) / grid.cell_m), 0)
    c1 = min(int((hi[0] - grid.x0) / grid.cell_m) + 2, cols)
    r0 = max(int((lo[1] - grid.y0) / grid.cell_m), 0)
    r1 = min(int((hi[1] - grid.y0) / grid.cell_m) + 2, rows)
    xs = grid.x0 + (np.arange(c0, c1) + 0.5) * grid.cell_m
    ys = grid.y0 + (np.arange(r0, r1) + 0.5) * grid.cell_m
    return (slice(r0, r1), slice(c0, c1)), xs[None, :], ys[:, None]


def _paint_segment(grid: Raster, seg: Segment, start: Pose, half_width: float) -> None:
    pts = np.array(
        [[p.x, p.y] for p in (seg.pose_at(start, u) for u in np.linspace(0, seg.length_m, 64))]
    )
    where, xs, ys = _window(grid, pts.min(0) - half_width, pts.max(0) + half_width)
    dx, dy = xs - start.x, ys - start.y
    if seg.kind == "straight":
        hx, hy = heading_vector(start.heading)
        lx, ly = left_vector(start.heading)
        along = dx * hx + dy * hy
        on = (along >= 0) & (along <= seg.length_m) & (np.abs(dx * lx + dy * ly) <= half_width)
    else:
        sign = math.copysign(1.0, seg.angle_rad)
        lx, ly = left_vector(start.heading)
        cx, cy = sign * seg.radius_m * lx, sign * seg.radius_m * ly  # centre, relative to start
        vx, vy = -cx, -cy  # centre -> start
        qx, qy = dx - cx, dy - cy  # centre -> cell
        radius = np.hypot(qx, qy)
        phi = np.mod(sign * np.arctan2(vx * qy - vy * qx, vx * qx + vy * qy), 2 * math.pi)
        span = abs(seg.angle_rad)
        within = (phi <= span + 1e-9) | (phi >= 2 * math.pi - 1e-9)
        on = within & (np.abs(radius - seg.radius_m) <= half_width)
    grid.bits[where] |= np.where(on, LINE, 0).astype(np.uint8)


def _paint_marker(grid: Raster, track: Track, pose: Pose, side: float) -> None:
    m = track.markers
    hx, hy = heading_vector(pose.heading)
    lx, ly = left_vector(pose.heading)
    cx, cy = pose.x + side * m.offset_m * lx, pose.y + side * m.offset_m * ly
    reach = math.hypot(m.width_m, m.length_m)
    where, xs, ys = _window(
        grid, np.array([cx - reach, cy - reach]), np.array([cx + reach, cy + reach])
    )
    dx, dy = xs - cx, ys - cy
    on = (np.abs(dx * hx + dy * hy) <= m.length_m / 2) & (
        np.abs(dx * lx + dy * ly) <= m.width_m / 2
    )
    grid.bits[where] |= np.where(on, MARKER, 0).astype(np.uint8)
