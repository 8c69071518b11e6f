"""The Robotrace course rules the loader enforces (sources in docs/tracks.md).

Rule numbers are those of the NTF "Rules for Robotrace" (English edition).
"""

from __future__ import annotations

import math

from devices.world.config import ConfigError

MIN_RADIUS_M = 0.10  # rule 2-3: no arc tighter than 10 cm
MIN_SEGMENT_M = 0.10  # rule 2-3: curvature change points at least 10 cm apart
CROSSING_ANGLE_DEG = 90.0  # rule 2-4: a crossing is at 90 +- 5 degrees ...
CROSSING_TOLERANCE_DEG = 5.0
CROSSING_STRAIGHT_M = 0.10  # ... with 10 cm of straight line before and after it
# Parts of the line other than a crossing stay this far apart, so that the
# sensor array never sees two of them: the paper's array is 155 mm wide (32
# sensors at 5 mm); 160 mm covers it. A profile may declare a wider array; a
# track is checked against this fixed width so that it is valid for every
# robot the built-in profiles describe.
ARRAY_WIDTH_M = 0.160
# Two points this close along the line are the same part of it: on the
# tightest legal curve (10 cm radius) points 20 cm apart along the line are
# 168 mm apart in space, more than ARRAY_WIDTH_M.
SAME_PART_M = 0.20
RULES_TIME_LIMIT_S = 180.0  # rule 3-4: three minutes for a robot's runs
MIN_MEAN_SPEED_M_S = 0.05  # a limit longer than the course at 5 cm/s is refused


def max_time_limit_s(length_m: float) -> float:
    """The longest time limit a track may set: the larger of the rules' three
    minutes and the time to drive the whole line at MIN_MEAN_SPEED_M_S."""
    return max(RULES_TIME_LIMIT_S, length_m / MIN_MEAN_SPEED_M_S)


def crossing_angle_ok(angle_deg: float) -> bool:
    return abs(angle_deg - CROSSING_ANGLE_DEG) <= CROSSING_TOLERANCE_DEG + 1e-9


def refuse(source: str, field: str, text: str) -> ConfigError:
    """The one-line error of a broken course rule: file, field, what is wrong."""
    return ConfigError(f"{source}: field '{field}': {text}")


def acute_angle_deg(h1: float, h2: float) -> float:
    """The angle between two lines of headings h1 and h2, 0..90 degrees."""
    d = abs(math.degrees(math.remainder(h1 - h2, math.pi)))
    return d
