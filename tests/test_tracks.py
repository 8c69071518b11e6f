import math

import numpy as np
import pytest
from conftest import oval_track

from devices.world.config import ConfigError
from devices.world.tracks import builtin_names, load_track, resolve_track
from devices.world.tracks.raster import LINE, MARKER, raster_for

GOOD = (
    """
name = "square-ish"
closed = true
[start]
x_m = 0.0
y_m = 0.0
heading_deg = 0.0
"""
    + """
[[segment]]
type = "straight"
length_m = 1.0
[[segment]]
type = "arc"
radius_m = 0.3
angle_deg = 90
"""
    * 4
)


def test_builtins_are_listed_and_load():
    assert builtin_names() == ["paper-complex", "paper-train"]
    train, complex_ = resolve_track("paper-train"), resolve_track("paper-complex")
    assert len(train.segments) == 8
    assert len(complex_.segments) == 32
    assert math.isclose(math.degrees(train.turning_rad), 360.0)
    assert complex_.length_m > train.length_m


@pytest.mark.parametrize("name", ["paper-train", "paper-complex"])
def test_builtin_line_never_passes_close_to_itself(name):
    """The array (155 mm wide) must never see two parts of the line at once."""
    c = resolve_track(name).centreline()
    p, s = c.xy[::4], c.s[::4]
    d = np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])
    along = np.abs(s[:, None] - s[None, :])
    along = np.minimum(along, c.length_m - along)
    assert d[along > 0.8].min() > 0.4


def test_good_file_loads_with_defaults(write):
    t = load_track(write("t.toml", GOOD))
    assert t.name == "square-ish" and t.closed
    assert t.line_width_m == pytest.approx(0.019)
    assert t.length_m == pytest.approx(4 + 4 * 0.3 * math.pi / 2)
    assert t.time_limit_s == pytest.approx(10 * t.length_m)
    end = t.boundary_poses()[-1]
    assert (end.x, end.y) == pytest.approx((0, 0), abs=1e-9)


def test_track_by_path_and_unknown_name(write):
    path = write("mine.toml", GOOD)
    assert resolve_track(str(path)).name == "square-ish"
    with pytest.raises(ConfigError, match="unknown track 'nope'.*paper-complex, paper-train"):
        resolve_track("nope")


@pytest.mark.parametrize(
    "edit, message",
    [
        (
            lambda s: s.replace("radius_m = 0.3", "radius_m = 0.05", 1),
            r"field 'segment\[1\]\.radius_m': expected a number >= 0\.1, got 0\.05",
        ),
        (
            lambda s: s.replace('type = "arc"', 'type = "spiral"', 1),
            r"field 'segment\[1\]\.type': expected one of 'straight', 'arc', got 'spiral'",
        ),
        (
            lambda s: s.replace("length_m = 1.0", 'length_m = "long"', 1),
            r"field 'segment\[0\]\.length_m': expected a finite number, got 'long'",
        ),
        (
            lambda s: s.replace("length_m = 1.0", "lenght_m = 1.0", 1),
            r"field 'segment\[0\]\.length_m': expected a number \(field is missing; found 'lenght_m' instead\)",
        ),
        (
            lambda s: s.replace("length_m = 1.0", "length_m = 1.2", 1),
            r"expected a closed loop .* ends 200\.0 mm",
        ),
        (
            lambda s: s.replace("angle_deg = 90", "angle_deg = 0", 1),
            r"field 'segment\[1\]\.angle_deg': expected a non-zero angle",
        ),
        (lambda s: s + "\n[[segment]\n", r"not valid TOML"),
        # sizes that would hang the sampler or blur the sensor grid: refused at load
        (
            lambda s: s.replace("closed = true", "closed = false").replace(
                "length_m = 1.0", "length_m = 1e6", 1
            ),
            r"field 'segment': expected at most 1000 m of track in all, got 1e\+06 m",
        ),
        (
            lambda s: s.replace("closed = true", "closed = false").replace(
                "length_m = 1.0", "length_m = 40", 2
            ),
            r"field 'segment': the track spans .* m x .* m, more than the sensor grid holds at 4 mm cells",
        ),
        (
            lambda s: s.replace("x_m = 0.0", "x_m = 1e300", 1),
            r"field 'start\.x_m': expected a number >= -1000 and <= 1000, got 1e\+300",
        ),
        (
            lambda s: s + "\n[markers]\nwidth_mm = 1e9\n",
            r"field 'markers\.width_mm': expected a number > 0 and <= 1000",
        ),
        (
            lambda s: s.split("[[segment]]")[0],
            r"field 'segment': expected one or more \[\[segment\]\]",
        ),
    ],
)
def test_malformed_track_names_file_field_and_expectation(write, edit, message):
    path = write("bad.toml", edit(GOOD))
    with pytest.raises(ConfigError, match=message) as info:
        load_track(path)
    assert str(path) in str(info.value)


def test_missing_track_file(tmp_path):
    with pytest.raises(ConfigError, match="no such track file"):
        load_track(tmp_path / "absent.toml")


def test_reverse_centreline_is_the_same_path_backwards():
    t = oval_track()
    fwd, rev = t.centreline(False), t.centreline(True)
    assert fwd.length_m == pytest.approx(rev.length_m)
    # on a closed loop the reverse walk starts at the same point, facing the other way
    assert rev.xy[0] == pytest.approx(fwd.xy[0])
    assert math.remainder(rev.heading[0] - fwd.heading[0], 2 * math.pi) == pytest.approx(math.pi)
    assert rev.xy[len(rev.xy) // 3] == pytest.approx(fwd.xy[-1 - len(rev.xy) // 3], abs=1e-3)
    assert t.direction_label(False) == "ccw" and t.direction_label(True) == "cw"


def test_raster_paints_the_line_and_markers():
    t = oval_track()
    r = raster_for(t)
    # on the first straight (x = 0, heading +y): the line is 19 mm wide
    y = np.full(5, 0.5)
    x = np.array([-0.0105, -0.0085, 0.0, 0.0085, 0.0105])  # cells are 1 mm
    assert list(r.read(x, y) & LINE) == [0, 1, 1, 1, 0]
    # the start/goal marker spans 40-80 mm to the right of the start line,
    # 20 mm along it; a corner marker the same to the left of each boundary
    at = lambda x, y: bool(r.read(np.array([x]), np.array([y]))[0] & MARKER)
    assert at(0.0405, 0.0) and at(0.0795, 0.0) and at(0.06, 0.0095) and at(0.06, -0.0095)
    assert not at(0.0385, 0.0) and not at(0.0815, 0.0) and not at(0.06, 0.0115)
    assert not at(-0.06, 0.0)
    assert at(-0.06, 1.0) and not at(0.06, 1.0)
    assert not at(0.06, 0.5)
    # on the half circle about (-0.4, 1.0): a point at radius 0.4 is on the line
    a = np.radians(60)
    assert (
        r.read(np.array([-0.4 + 0.4 * math.cos(a)]), np.array([1.0 + 0.4 * math.sin(a)]))[0] & LINE
    )
    # far off the grid reads nothing rather than failing
    assert r.read(np.array([100.0]), np.array([-100.0]))[0] == 0


def test_a_track_saved_with_a_byte_order_mark_loads(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + GOOD.encode())
    assert len(load_track(path).segments) == 8
