import math

from devices.world.tracks import resolve_track
from tui.drawing import TrackCanvas, duty_bar, heading_arrow, sensor_row


def test_sensor_row_puts_sensor_0_on_the_left():
    assert sensor_row(0b1011, 6) == "██·█··"


def test_duty_bar_grows_from_the_centre():
    assert duty_bar(0.0, 8) == "    │    "
    assert duty_bar(1.0, 8) == "    │████"
    assert duty_bar(-0.5, 8) == "  ██│    "


def test_heading_arrows_follow_the_papers_angle():
    assert heading_arrow(0.0) == "↑"
    assert heading_arrow(math.pi / 2) == "←"  # counter-clockwise from +y
    assert heading_arrow(-math.pi / 2) == "→"
    assert heading_arrow(math.pi) == "↓"


def test_track_canvas_draws_the_line_and_places_the_robot():
    track = resolve_track("paper-train")
    xy = track.centreline(False).xy
    canvas = TrackCanvas(xy, 40, 12)
    art = canvas.render()
    lines = art.splitlines()
    assert len(lines) == 12 and all(len(line) == 40 for line in lines)
    assert sum(ch != " " for ch in art) > 40  # the loop is drawn
    # the start point is on the drawn line, and the robot there shows as an arrow
    r, c = canvas.cell_of(0.0, 0.5)
    assert lines[r][c] != " "
    with_robot = canvas.render((0.0, 0.5, 0.0)).splitlines()
    assert with_robot[r][c] == "↑"
    assert canvas.cell_of(100.0, 100.0) is None
