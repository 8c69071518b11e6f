"""Held-out tracks (tests/tracks/) and the load-time course rules."""

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from devices.world.config import ConfigError
from devices.world.profiles import resolve_profile
from devices.world.tracks import load_track, resolve_track
from devices.world.tracks.geometry import RUN_OUT_M, Markers
from devices.world.tracks.raster import LINE, MARKER, raster_for
from devices.world.tracks.sight import MARKER_SENSOR_OFFSET_M, check_marker_sight
from hil.cli import main

TRACKS = Path(__file__).parent / "tracks"
GOOD = ["robotrace-43m", "rectangle-10cm", "figure-eight", "open-course", "open-crossing"]


def edited(tmp_path, name, old, new):
    """A held-out track with one piece of its text replaced, written to tmp_path."""
    text = (TRACKS / f"{name}.toml").read_text()
    assert old in text
    path = tmp_path / f"{name}.toml"
    path.write_text(text.replace(old, new, 1))
    return path


def on(raster, x, y, bit):
    return bool(raster.read(np.array([x]), np.array([y]))[0] & bit)


@pytest.mark.parametrize("name", GOOD)
def test_held_out_tracks_load(name):
    t = load_track(TRACKS / f"{name}.toml")
    assert t.name == name
    # the goal is the end of the centreline, in both directions
    for reverse in (False, True):
        assert t.boundaries_m(reverse)[-1] == t.centreline(reverse).length_m
        assert np.all(np.diff(t.boundaries_m(reverse)) >= 0.1 - 1e-9)


def test_the_big_course_is_at_robotrace_scale():
    t = load_track(TRACKS / "robotrace-43m.toml")
    assert 40 <= t.length_m <= 60
    radii = [s.radius_m for s in t.segments if s.kind == "arc"]
    assert min(radii) == pytest.approx(0.10)
    assert any(abs(s.angle_rad) == pytest.approx(math.pi) for s in t.segments)  # hairpins
    # the default time limit is 10 s per metre, under the bound of 20 s per metre
    assert t.time_limit_s == pytest.approx(10 * t.length_m)


def test_rectangle_boundaries_by_hand():
    t = load_track(TRACKS / "rectangle-10cm.toml")
    q = 0.1 * math.pi / 2  # a quarter circle of 0.10 m
    fwd = [1.0, 1.0 + q, 1.6 + q, 1.6 + 2 * q, 2.6 + 2 * q, 2.6 + 3 * q, 3.2 + 3 * q, 3.2 + 4 * q]
    rev = [q, q + 0.6, 2 * q + 0.6, 2 * q + 1.6, 3 * q + 1.6, 3 * q + 2.2, 4 * q + 2.2, 4 * q + 3.2]
    assert t.boundaries_m(False) == pytest.approx(fwd, abs=1e-12)
    assert t.boundaries_m(True) == pytest.approx(rev, abs=1e-12)
    assert t.length_m == pytest.approx(3.2 + 0.2 * math.pi)


@pytest.mark.parametrize("reverse", [False, True])
def test_boundaries_are_in_the_simulators_progress_coordinate(reverse):
    """physics.track_progress reports index * spacing on centreline(reverse):
    that is the centreline's own s, where each boundary pose lies."""
    t = load_track(TRACKS / "open-course.toml")
    c = t.centreline(reverse)
    assert c.s == pytest.approx(np.arange(c.s.size) * c.spacing_m, abs=1e-9)
    poses = t.boundary_poses()
    ends = poses[1:] if not reverse else poses[-2::-1]
    for b, pose in zip(t.boundaries_m(reverse), ends):
        p = c.pose_at(b)
        assert (p.x, p.y) == pytest.approx((pose.x, pose.y), abs=1e-4)  # chords of 5 mm


def test_figure_eight_declares_its_crossing_with_arc_lengths_on_both_legs():
    t = load_track(TRACKS / "figure-eight.toml")
    (c,) = t.crossings
    assert c.segments == (0, 2)
    # leg 0: 0.3 m into the first 0.6 m straight; leg 2: after it and a 270-degree loop of 0.3 m
    assert c.s_m == pytest.approx((0.3, 0.6 + 0.3 * 1.5 * math.pi + 0.3))
    assert (c.x_m, c.y_m, c.angle_deg) == pytest.approx((0.0, 0.0, 90.0), abs=1e-9)
    fwd = t.centreline(False)
    for s in c.s_m:
        p = fwd.pose_at(s)
        assert (p.x, p.y) == pytest.approx((0.0, 0.0), abs=1e-3)


def test_raster_draws_both_legs_of_the_crossing():
    r = raster_for(load_track(TRACKS / "figure-eight.toml"))
    d = 0.05 / math.sqrt(2)
    assert on(r, 0.0, 0.0, LINE)
    for sx, sy in [(1, 1), (-1, -1), (1, -1), (-1, 1)]:  # both legs, both sides of the crossing
        assert on(r, sx * d, sy * d, LINE)
    assert not on(r, 0.05, 0.0, LINE) and not on(r, 0.0, 0.05, LINE)


def test_open_course_has_a_goal_marker_on_the_right_and_line_beyond_the_goal():
    t = load_track(TRACKS / "open-course.toml")
    r = raster_for(t)
    end = t.boundary_poses()[-1]
    hx, hy = -math.sin(end.heading), math.cos(end.heading)
    lx, ly = -hy, hx
    assert on(r, end.x - 0.06 * lx, end.y - 0.06 * ly, MARKER)  # right of the goal line
    assert not on(r, end.x + 0.06 * lx, end.y + 0.06 * ly, MARKER)
    for u in (0.1, RUN_OUT_M - 0.01):  # the run-out is line
        assert on(r, end.x + u * hx, end.y + u * hy, LINE)
    assert not on(r, end.x + (RUN_OUT_M + 0.01) * hx, end.y + (RUN_OUT_M + 0.01) * hy, LINE)
    # driven in reverse, the course starts at the goal line facing back along it
    rev = t.centreline(True)
    assert rev.xy[0] == pytest.approx([end.x, end.y])
    lengths = [s.length_m for s in t.segments][::-1]
    assert t.boundaries_m(True) == pytest.approx(np.cumsum(lengths))


def test_the_robot_profiles_put_their_marker_sensors_where_the_check_assumes():
    for name in ("paper", "paper-real"):
        assert resolve_profile(name).marker_sensor_offset_m == pytest.approx(MARKER_SENSOR_OFFSET_M)


@pytest.mark.parametrize("name", ["paper-train", "paper-complex"])
def test_builtins_pass_every_check(name):
    t = resolve_track(name)
    assert t.crossings == ()
    assert check_marker_sight(t) == () == t.marker_warnings


BAD = {
    "bad-close-pass": r"field 'segment\[0\]': segment\[0\] passes 10 mm from segment\[6\] .*"
    r"at least 160 mm apart \(the width of the sensor array\) except at a declared \[\[crossing\]\]",
    "bad-overlap": r"field 'segment\[3\]': segment\[3\] passes 0 mm from segment\[7\] .*at least 160 mm apart",
    "bad-crossing-80deg": r"field 'crossing\[0\]': segment\[0\] and segment\[4\] cross at 80\.0 degrees;"
    r" expected 90 \+- 5 degrees \(Robotrace rule 2-4\)",
    "bad-crossing-short": r"field 'crossing\[0\]': segment\[4\] has only 0\.050 m of straight line after the"
    r" crossing; expected at least 0\.1 m .*\(Robotrace rule 2-4\)",
    "bad-markers-merge": r"field 'segment\[\d\]': the corner marker between segment\[\d\] and segment\[\d\] and"
    r" the corner marker between segment\[\d\] and segment\[\d\] (would be seen as one"
    r" marker|overlap)",
    "bad-time-limit": r"field 'time_limit_s': expected at most 180 s, the larger of the rules' 3 minutes"
    r" \(rule 3-4\) and the 3\.82832 m course driven at 0\.05 m/s, got 1000000\.0",
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_track_is_refused_naming_file_segment_and_rule(name):
    path = TRACKS / f"{name}.toml"
    with pytest.raises(ConfigError, match=BAD[name]) as info:
        load_track(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ") and "\n" not in message


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_track_exits_2_through_the_cli_with_one_line(capsys, name):
    path = TRACKS / f"{name}.toml"
    code = main(["eval", "--track", str(path), "--no-log"])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "Traceback" not in err
    assert str(path) in err and "field '" in err


def test_a_figure_eight_without_its_crossing_declared_is_refused(tmp_path):
    path = edited(tmp_path, "figure-eight", "[[crossing]]\nsegments = [0, 2]\n", "")
    with pytest.raises(ConfigError, match=r"segment\[0\] passes 0 mm from segment\[2\]"):
        load_track(path)


@pytest.mark.parametrize(
    "segments, message",
    [
        ("[0, 1]", r"field 'crossing\[0\]\.segments': segment\[1\] is an arc; expected both legs"),
        ("[0, 9]", r"field 'crossing\[0\]\.segments': expected segment indices 0\.\.3, got 9"),
        ("[0]", r"field 'crossing\[0\]\.segments': expected two segment indices"),
    ],
)
def test_a_crossing_must_name_two_straights(tmp_path, segments, message):
    path = edited(tmp_path, "figure-eight", "segments = [0, 2]", f"segments = {segments}")
    with pytest.raises(ConfigError, match=message):
        load_track(path)


def test_declared_legs_that_do_not_cross_are_refused(tmp_path):
    path = edited(tmp_path, "open-crossing", "segments = [0, 4]", "segments = [0, 2]")
    with pytest.raises(ConfigError, match=r"segment\[0\] and segment\[2\] do not cross"):
        load_track(path)


def test_a_marker_next_to_a_crossing_is_seen_from_the_other_leg(tmp_path):
    """Splitting a crossing leg 6 cm before the crossing puts a corner marker
    under the marker sensors of the robot on the other leg."""
    text = (TRACKS / "figure-eight.toml").read_text()
    text = text.replace(
        'type = "straight"\nlength_m = 0.6\n',
        'type = "straight"\nlength_m = 0.24\n\n[[segment]]\ntype = "straight"\nlength_m = 0.36\n',
        1,
    )
    text = text.replace("segments = [0, 2]", "segments = [1, 3]")
    path = tmp_path / "eight.toml"
    path.write_text(text)
    # the marker sensors cannot tell that marker from the crossing leg's: a
    # warning for the markers judge, not a refusal (issue 28)
    [warning] = load_track(path).marker_warnings
    assert re.fullmatch(
        r"segment\[3\]: the (left|right) marker sensor \(\d+ mm from the line\) passes"
        r" over the corner marker between segment\[0\] and segment\[1\] while on"
        r" segment\[3\], away from that marker's boundary",
        warning,
    )


def test_the_issue_geometry_merges_markers_on_a_10cm_corner():
    """Today's markers (20-180 mm) read by sensors 100 mm out: inside a 10 cm
    corner the sensor sits on the corner's centre, where both markers are."""
    t = replace(load_track(TRACKS / "rectangle-10cm.toml"), markers=Markers(0.100, 0.160, 0.040))
    # which a sensor cannot tell apart (a warning), but markers that lie on
    # one another are a course made wrong, whoever reads it: refused
    with pytest.raises(
        ConfigError,
        match=r"field 'segment\[1\]': the corner marker between"
        r" segment\[0\] and segment\[1\] and the corner marker"
        r" between segment\[1\] and segment\[2\] overlap",
    ):
        check_marker_sight(t, 0.100)


def test_markers_the_sensors_miss_are_refused(tmp_path):
    path = edited(
        tmp_path, "rectangle-10cm", "closed = true\n", "closed = true\n[markers]\noffset_mm = 150\n"
    )
    with pytest.raises(
        ConfigError,
        match=r"field 'markers\.offset_mm': a marker sensor 65 mm from the line"
        r" misses the start marker",
    ):
        load_track(path)


def test_a_short_tight_arc_merges_the_default_markers_but_a_longer_one_does_not(tmp_path):
    """At 10 cm radius the inner marker sensor (70 +- 5 mm out) sweeps a circle
    of 25-35 mm: the arc must turn about 70 degrees to keep 10 mm between the
    20 mm markers on it."""

    def track(angle):
        body = "closed = false\n" + "".join(
            f'[[segment]]\ntype = "{kind}"\n{field}\n'
            for kind, field in [
                ("straight", "length_m = 0.5"),
                ("arc", f"radius_m = 0.1\nangle_deg = {angle}"),
                ("straight", "length_m = 0.5"),
            ]
        )
        path = tmp_path / f"arc{angle}.toml"
        path.write_text(body)
        return path

    assert load_track(track(75)).marker_warnings == ()
    [warning] = load_track(track(60)).marker_warnings  # loads, with the place named
    assert re.match(
        r"segment\[1\]: .* would be seen as one marker .*: \d mm apart along its path,"
        r" less than 10 mm$",
        warning,
    )
