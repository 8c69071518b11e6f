"""Pictures made of text: the track and robot in braille dots, the sensor
array, duty bars. Pure functions of their inputs, so they are tested alone."""

from __future__ import annotations

import math

import numpy as np

BRAILLE = 0x2800
# dot bit for (column 0..1, row 0..3) inside one braille cell
_DOT = ((0x01, 0x08), (0x02, 0x10), (0x04, 0x20), (0x40, 0x80))
_ARROWS = "↑↖←↙↓↘→↗"


class TrackCanvas:
    """Maps track coordinates (m) onto a grid of braille cells."""

    def __init__(self, xy: np.ndarray, width: int, height: int, margin_m: float = 0.15) -> None:
        self.width, self.height = max(width, 4), max(height, 2)
        lo, hi = xy.min(axis=0) - margin_m, xy.max(axis=0) + margin_m
        # braille dots are 2 wide and 4 tall per cell; a cell is about twice as tall as wide
        dots_w, dots_h = self.width * 2, self.height * 4
        self.scale = min(dots_w / (hi[0] - lo[0]), dots_h / (hi[1] - lo[1]))
        self.lo = lo
        self.dots_h = dots_h
        base = np.zeros((self.height, self.width), np.uint8)
        cols, rows = self._dots(xy[:, 0], xy[:, 1])
        inside = (cols >= 0) & (cols < dots_w) & (rows >= 0) & (rows < dots_h)
        for c, r in zip(cols[inside], rows[inside]):
            base[r // 4, c // 2] |= _DOT[r % 4][c % 2]
        self.base = base

    def _dots(self, x, y):
        cols = np.floor((np.asarray(x) - self.lo[0]) * self.scale).astype(int)
        rows = self.dots_h - 1 - np.floor((np.asarray(y) - self.lo[1]) * self.scale).astype(int)
        return cols, rows

    def cell_of(self, x: float, y: float) -> tuple[int, int] | None:
        c, r = self._dots(x, y)
        c, r = int(c) // 2, int(r) // 4
        if 0 <= c < self.width and 0 <= r < self.height:
            return r, c
        return None

    def render(self, robot: tuple[float, float, float] | None = None) -> str:
        """The track, with the robot as an arrow pointing where it drives."""
        chars = [[chr(BRAILLE + int(v)) if v else " " for v in row] for row in self.base]
        if robot is not None:
            x, y, heading = robot
            cell = self.cell_of(x, y)
            if cell is not None:
                chars[cell[0]][cell[1]] = heading_arrow(heading)
        return "\n".join("".join(row) for row in chars)


def heading_arrow(heading: float) -> str:
    """One of eight arrows; heading from +y (up), counter-clockwise positive."""
    k = round(heading / (math.pi / 4)) % 8
    return _ARROWS[k]


def sensor_row(mask: int, count: int = 32) -> str:
    """Sensor 0 (leftmost) first: a lit sensor is a full block."""
    return "".join("█" if mask >> i & 1 else "·" for i in range(count))


def duty_bar(duty: float, width: int = 20) -> str:
    """A bar centred on zero: left of the centre for reverse, right for forward."""
    half = width // 2
    n = round(abs(duty) * half)
    if duty >= 0:
        return " " * half + "│" + "█" * n + " " * (half - n)
    return " " * (half - n) + "█" * n + "│" + " " * half
