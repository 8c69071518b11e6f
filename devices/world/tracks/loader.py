"""The TOML track format (documented in docs/tracks.md), validated on load."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

from devices.world.config import (
    ConfigError,
    Section,
    builtin_file,
    builtin_names as config_names,
    read_toml,
)
from devices.world.tracks.course_rules import MIN_RADIUS_M, MIN_SEGMENT_M, max_time_limit_s
from devices.world.tracks.crossings import locate_crossing
from devices.world.tracks.geometry import Markers, Pose, Segment, Track
from devices.world.tracks.proximity import check_proximity
from devices.world.tracks.raster import MAX_CELL_M, extent
from devices.world.tracks.sight import MIN_LINE_CLEARANCE_M, check_marker_sight

MAX_LENGTH_M = 1000.0  # far beyond any competition track (Robotrace: ~60 m)
MAX_PLACE_M = 1000.0  # how far from the origin the start may be
MAX_MARKER_MM = 1000.0
CLOSE_POSITION_M = 0.002  # a closed loop must end within 2 mm ...
CLOSE_HEADING_RAD = math.radians(0.5)  # ... and 0.5 degrees of its start


TRACKS = "world/tracks/builtin"


def builtin_names() -> list[str]:
    return config_names(TRACKS)


def builtin_path(name: str) -> Path:
    return builtin_file(TRACKS, name, "track")


def resolve_track(spec: str) -> Track:
    """A built-in track name, or a path to a track file."""
    return load_track(builtin_file(TRACKS, spec, "track"))


def load_track(path: str | Path) -> Track:
    path = Path(path)
    doc = Section(str(path), read_toml(path, "track"))
    name = doc.string("name", path.stem)
    description = doc.string("description", "")
    closed = doc.boolean("closed", True)
    line_width = doc.number("line_width_mm", 19.0, low=1.0, high=100.0) * 1e-3
    start_table = doc.section("start")
    place = {"low": -MAX_PLACE_M, "high": MAX_PLACE_M}
    start = Pose(
        start_table.number("x_m", 0.0, **place),
        start_table.number("y_m", 0.0, **place),
        math.radians(start_table.number("heading_deg", 0.0, low=-360.0, high=360.0)),
    )
    start_table.finish()
    m = doc.section("markers")
    size = {"low": 0, "low_open": True, "high": MAX_MARKER_MM}
    default = Markers()
    markers = Markers(
        offset_m=m.number("offset_mm", default.offset_m * 1e3, **size) * 1e-3,
        width_m=m.number("width_mm", default.width_m * 1e3, **size) * 1e-3,
        length_m=m.number("length_mm", default.length_m * 1e3, **size) * 1e-3,
    )
    m.finish()
    segments = tuple(_segment(s) for s in doc.tables("segment"))
    length = sum(s.length_m for s in segments)
    if length > MAX_LENGTH_M:  # checked before the centreline is sampled every 5 mm
        raise ConfigError(
            f"{path}: field 'segment': expected at most {MAX_LENGTH_M:g} m of"
            f" track in all, got {length:g} m"
        )
    time_limit = doc.number("time_limit_s", max(10.0, 10.0 * length), low=0, low_open=True)
    if time_limit > max_time_limit_s(length):
        raise doc.fail(
            "time_limit_s",
            f"at most {max_time_limit_s(length):g} s, the larger of the"
            f" rules' 3 minutes (rule 3-4) and the {length:g} m course driven at"
            f" 0.05 m/s",
            time_limit,
        )
    declared = [_crossing_pair(c) for c in doc.tables("crossing")] if doc.has("crossing") else []
    doc.finish()
    if markers.offset_m - markers.width_m / 2 - line_width / 2 < MIN_LINE_CLEARANCE_M - 1e-12:
        raise ConfigError(
            f"{path}: field 'markers.offset_mm': expected markers beside the line:"
            f" offset_mm - width_mm/2 must exceed half the line width by at least"
            f" {MIN_LINE_CLEARANCE_M * 1000:g} mm"
        )
    track = Track(
        name=name,
        description=description,
        segments=segments,
        start=start,
        closed=closed,
        line_width_m=line_width,
        time_limit_s=time_limit,
        markers=markers,
        source=str(path),
    )
    if closed:
        _check_closure(path, track)
    lo, hi, cell = extent(track)
    if cell > MAX_CELL_M:
        w, h = hi - lo
        raise ConfigError(
            f"{path}: field 'segment': the track spans {w:.1f} m x {h:.1f} m,"
            f" more than the sensor grid holds at {MAX_CELL_M * 1000:g} mm cells"
            f" (about 25 m x 25 m); expected a smaller layout"
        )
    crossings = tuple(locate_crossing(track, k, a, b) for k, (a, b) in enumerate(declared))
    track = replace(track, crossings=crossings)
    check_proximity(track)
    return replace(track, marker_warnings=check_marker_sight(track))


def _crossing_pair(c: Section) -> tuple[int, int]:
    legs = c.table.pop("segments", None)  # a list, which Section does not read
    if legs is None:
        raise c.fail("segments", "two segment indices, [a, b] (field is missing)")
    if (
        not isinstance(legs, list)
        or len(legs) != 2
        or not all(isinstance(k, int) and not isinstance(k, bool) for k in legs)
    ):
        raise c.fail("segments", "two segment indices, [a, b], of the straights that cross", legs)
    c.finish()
    return legs[0], legs[1]


def _segment(s: Section) -> Segment:
    kind = s.string("type", choices=("straight", "arc"))
    if kind == "straight":
        seg = Segment("straight", s.number("length_m", low=MIN_SEGMENT_M))
    else:
        radius = s.number("radius_m", low=MIN_RADIUS_M)
        angle = s.number("angle_deg", low=-360.0, high=360.0)
        if angle == 0:
            raise s.fail("angle_deg", "a non-zero angle (positive turns left)", angle)
        length = radius * math.radians(abs(angle))
        if length < MIN_SEGMENT_M:
            raise s.fail(
                "angle_deg",
                f"an arc at least {MIN_SEGMENT_M:g} m long (this one is {length:.3f} m)",
                angle,
            )
        seg = Segment("arc", length, radius, math.radians(angle))
    s.finish()
    return seg


def _check_closure(path: Path, track: Track) -> None:
    end = track.boundary_poses()[-1]
    gap = math.hypot(end.x - track.start.x, end.y - track.start.y)
    turn = math.remainder(end.heading - track.start.heading, 2 * math.pi)
    if gap > CLOSE_POSITION_M or abs(turn) > CLOSE_HEADING_RAD:
        raise ConfigError(
            f"{path}: field 'segment': expected a closed loop (closed = true) but the last"
            f" segment ends {gap * 1000:.1f} mm and {math.degrees(turn):.2f} deg from the start"
            f" (at x={end.x:.4f} m, y={end.y:.4f} m); fix the segments or set closed = false"
        )
