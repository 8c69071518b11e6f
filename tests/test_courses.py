"""The evaluation courses of docs/courses/ (issue 26: held out of every
selection): each loads, has what its README says it has, is unlike the
built-in and test tracks, and can be lapped by PD on the ideal robot; the
README's pictures are of the files as committed."""

import math
from pathlib import Path

import numpy as np
import pytest

from devices.world.profiles import resolve_profile
from devices.world.sim.batch import BatchSim
from devices.world.tracks import load_track, resolve_track
from hil.controllers.pd import make_pd
from hil.eval.batch_episode import run_batch
from hil.rules import COMPLETE, EpisodeRules
from tui.drawing import TrackCanvas

ROOT = Path(__file__).resolve().parent.parent
COURSES = ROOT / "docs" / "courses"
README = COURSES / "README.md"
NAMES = ["s-bends", "long-35m", "hairpins", "open-sprint"]
PICTURE_WIDTH = {"s-bends": 48, "long-35m": 64, "hairpins": 40, "open-sprint": 24}  # braille cells


def course(name):
    return load_track(COURSES / f"{name}.toml")


def arcs(track):
    return [s for s in track.segments if s.kind == "arc"]


def picture(path, width: int) -> str:
    """The course in braille dots (the TUI's canvas), as high as its aspect needs
    (a braille cell is 2 dots wide and 4 tall, and about twice as tall as wide)."""
    xy = load_track(path).centreline(False).xy
    span = xy.max(axis=0) - xy.min(axis=0) + 0.3  # the canvas's 0.15 m margins
    height = max(2, round(width / 2 * span[1] / span[0]))
    return "\n".join(row.rstrip() for row in TrackCanvas(xy, width, height).render().splitlines())


def test_the_folder_holds_exactly_the_courses_the_readme_describes():
    assert sorted(p.stem for p in COURSES.glob("*.toml")) == sorted(NAMES)
    text = README.read_text()
    for name in NAMES:
        assert f"`{name}.toml`" in text


@pytest.mark.parametrize("path", sorted(COURSES.rglob("*.toml")), ids=lambda p: p.stem)
def test_every_file_loads_under_its_own_name_with_the_default_time_limit(path):
    t = load_track(path)
    assert t.name == path.stem or t.name == f"probe-{path.stem}"
    assert t.time_limit_s == pytest.approx(10 * t.length_m)
    for reverse in (False, True):
        assert t.boundaries_m(reverse)[-1] == pytest.approx(t.centreline(reverse).length_m)


@pytest.mark.parametrize("name", NAMES)
def test_each_course_is_unlike_the_built_ins_and_the_test_tracks(name):
    t = course(name)
    others = [resolve_track(n) for n in ("paper-train", "paper-complex")]
    others += [
        load_track(p)
        for p in (ROOT / "tests" / "tracks").glob("*.toml")
        if not p.stem.startswith("bad-")
    ]
    for o in others:
        assert o.name != t.name
        assert o.segments != t.segments


def test_s_bends_chains_10cm_reversals_with_no_straight_or_the_shortest_between():
    t = course("s-bends")
    assert t.closed and 8 <= t.length_m <= 15
    assert min(s.radius_m for s in arcs(t)) == pytest.approx(0.10)
    seg = t.segments
    back_to_back = with_straight = 0
    for a, b, c in zip(seg, seg[1:], seg[2:]):
        if (
            a.kind == b.kind == "arc"
            and a.radius_m == b.radius_m == 0.1
            and a.angle_rad * b.angle_rad < 0
        ):
            back_to_back += 1
        if (
            a.kind == c.kind == "arc"
            and b.kind == "straight"
            and b.length_m == pytest.approx(0.1)
            and a.radius_m == c.radius_m == 0.1
            and a.angle_rad * c.angle_rad < 0
        ):
            with_straight += 1
    assert back_to_back >= 6 and with_straight >= 3
    # a straight of 1.5 m or more leads straight into a 10 cm turn, at least three times
    fast_into_tight = sum(
        a.kind == "straight" and a.length_m >= 1.5 and b.kind == "arc" and b.radius_m == 0.1
        for a, b in zip(seg, seg[1:] + seg[:1])
    )
    assert fast_into_tight >= 3


def test_the_long_course_is_over_30_m_with_a_right_angle_crossing_and_radii_to_1_m():
    t = course("long-35m")
    assert t.closed
    assert 30 < t.length_m < 40
    assert t.centreline(False).length_m > 30  # the line as driven, not only the sum
    (c,) = t.crossings
    assert c.angle_deg == pytest.approx(90, abs=0.1)
    # in the middle of two 2 m straights: 1 m of straight on each side of the point
    for k, s in zip(c.segments, c.s_m):
        start = sum(x.length_m for x in t.segments[:k])
        assert t.segments[k].kind == "straight" and s - start == pytest.approx(1.0, abs=1e-3)
    radii = {s.radius_m for s in arcs(t)}
    assert min(radii) == pytest.approx(0.1) and max(radii) == pytest.approx(1.0) and len(radii) >= 6
    assert max(s.length_m for s in t.segments if s.kind == "straight") > 4


def test_hairpins_turn_180_degrees_at_10_to_20_cm_and_change_radius_within_a_turn():
    t = course("hairpins")
    assert t.closed and 10 <= t.length_m <= 20
    seg = t.segments
    single = [s.radius_m for s in arcs(t) if abs(s.angle_rad) == pytest.approx(math.pi)]
    assert single and all(0.1 <= r <= 0.2 for r in single)
    # hairpins of two quarter turns at 10 and 15 cm with a straight between
    split = {
        a.radius_m
        for a, b, c in zip(seg, seg[1:], seg[2:])
        if a.kind == c.kind == "arc"
        and b.kind == "straight"
        and a.radius_m == c.radius_m
        and a.angle_rad == c.angle_rad == pytest.approx(math.copysign(math.pi / 2, a.angle_rad))
    }
    assert split == {0.1, 0.15}
    # the radius changes inside a turn: 0.5 m into 0.15 m, and 0.15 m into 0.5 m
    changes = {
        (a.radius_m, b.radius_m)
        for a, b in zip(seg, seg[1:])
        if a.kind == b.kind == "arc" and a.angle_rad * b.angle_rad > 0 and a.radius_m != b.radius_m
    }
    assert {(0.5, 0.15), (0.15, 0.5)} <= changes


def test_the_sprint_is_open_with_its_goal_line_at_the_end():
    t = course("open-sprint")
    assert not t.closed and 14 <= t.length_m <= 16
    assert t.boundaries_m(False)[-1] == pytest.approx(t.length_m)
    first, last = t.boundary_poses()[0], t.boundary_poses()[-1]
    assert math.hypot(last.x - first.x, last.y - first.y) > 5  # start and goal far apart


@pytest.mark.parametrize("name", NAMES)
def test_pd_laps_each_course_both_ways_on_the_ideal_robot(name):
    profile, track = resolve_profile("paper"), course(name)
    res = run_batch(
        BatchSim(profile, track, n=2),
        make_pd(profile.ts_s, n=2),
        EpisodeRules.for_run(track, profile),
        np.array([False, True]),
    )
    assert res.end.tolist() == [COMPLETE, COMPLETE]
    assert res.segments.tolist() == [len(track.segments)] * 2


@pytest.mark.parametrize("name", NAMES)
def test_the_readme_pictures_are_of_the_committed_files(name):
    assert picture(COURSES / f"{name}.toml", PICTURE_WIDTH[name]) in README.read_text()
