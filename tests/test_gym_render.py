"""hil.gym's rgb_array frames: the track, the robot's pose, the sensor array."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hil.gym  # noqa: F401  (registers the id)
from devices.world.tracks.geometry import Pose, Segment, Track
from hil.gym import render
from hil.gym.env import LineFollowerEnv
from hil.gym.render import TrackPicture
from hil.gym.vector import LineFollowerVectorEnv
from hil.rules import ArrayGeometry

TRACK = "paper-train"


def colour_pixels(frame: np.ndarray, colour) -> tuple[np.ndarray, np.ndarray]:
    return np.nonzero(np.all(frame == colour, axis=2))


def pixel_set(frame: np.ndarray, colour) -> set[tuple[int, int]]:
    rows, cols = colour_pixels(frame, colour)
    return set(zip(rows.tolist(), cols.tolist()))


def body_at(frame: np.ndarray, picture: TrackPicture, x: float, y: float) -> bool:
    """The robot's disc is drawn whole around the pixel of (x, y)."""
    row, col = picture.pixel(x, y)
    dr, dc = render._disc(render.BODY_RADIUS_PX)
    return bool(np.all(frame[row + dr, col + dc] == render.BODY))


def straight_picture() -> TrackPicture:
    """A 1 m straight up the y axis, open: its line runs on 0.25 m beyond
    each end, so it spans x = 0, y from -0.25 to 1.25 m."""
    track = Track("straight", "", (Segment("straight", 1.0),), Pose(0.0, 0.0, 0.0), closed=False)
    return TrackPicture(track, ArrayGeometry(np.array([0.05, 0.0, -0.05]), 0.2))


def test_a_straight_track_is_a_column_of_the_frame_at_a_hand_worked_place():
    """Scale: (240 - 2 * 12) px / 1.5 m = 144 px/m, centred on (0, 0.5): x = 0
    is column 120, y = 1.25 row 12 and y = -0.25 row 228; the 19 mm line is
    2.7 px wide, drawn 3 px (columns 119-121)."""
    picture = straight_picture()
    assert picture.scale == pytest.approx(144.0)
    frame = picture.frame()
    assert frame.shape == (240, 240, 3) and frame.dtype == np.uint8
    rows, cols = colour_pixels(frame, render.LINE)
    assert sorted(set(cols.tolist())) == [119, 120, 121]
    assert rows.min() == 12 - 1 and rows.max() == 228 + 1  # the line's round ends, 1 px
    for col in (119, 120, 121):
        assert set(rows[cols == col].tolist()) >= set(range(12, 229))  # no gap
    floor = np.ones((240, 240), bool)
    floor[rows, cols] = False
    assert np.all(frame[floor] == render.FLOOR)


def test_the_robot_is_drawn_at_its_pose_with_its_array_ahead():
    picture = straight_picture()
    frame = picture.frame((0.0, 0.5, 0.0), np.array([False, True, False]))
    rows, cols = colour_pixels(frame, render.BODY)
    row_m, col_m = picture.pixel(0.0, 0.5)  # (120, 120)
    assert (int(row_m), int(col_m)) == (120, 120)
    assert (
        rows.max() == 120 + render.BODY_RADIUS_PX and rows.min() < 120 - 20
    )  # the spoke ahead (+y: up)
    # the sensors 0.2 m ahead (29 px up), 0.05 m to each side (7 px); sensor 0 is
    # the leftmost (-x), and only the middle one, on the line, sees it
    assert pixel_set(frame, render.SENSOR_ON) == {(91, 120)}
    assert pixel_set(frame, render.SENSOR_OFF) == {(91, 112), (91, 127)}
    turned = picture.frame((0.0, 0.5, np.pi / 2), None)  # facing -x: the array to the left
    rows, cols = colour_pixels(turned, render.SENSOR_OFF)
    assert set(cols.tolist()) == {91} and rows.size == 3


@pytest.fixture
def env():
    made = LineFollowerEnv(track=TRACK, robot="paper", render_mode="rgb_array")
    yield made
    made.close()


def test_the_env_draws_the_robot_where_the_simulator_puts_it(env):
    assert env.metadata["render_modes"] == ["rgb_array"]
    assert env.metadata["render_fps"] == pytest.approx(1 / env.profile.ts_s)
    empty = env.render()  # before reset: the track alone
    assert empty.shape == (240, 240, 3) and empty.dtype == np.uint8
    assert colour_pixels(empty, render.BODY)[0].size == 0
    env.reset(seed=0, options={"reverse": False})
    first, start = env.render(), env.pose
    assert first.shape == (240, 240, 3) and first.dtype == np.uint8
    for _ in range(40):
        env.step([0.6, 0.6])
    later, pose = env.render(), env.pose
    # paper-train starts at the origin driving +y: up the frame, to smaller rows
    assert pose[1] - start[1] > 0.05
    assert body_at(first, env.picture, *start[:2]) and body_at(later, env.picture, *pose[:2])
    assert not body_at(later, env.picture, *start[:2])
    assert env.picture.pixel(*pose[:2])[0] < env.picture.pixel(*start[:2])[0] - 5
    # the lit dots are the sensors that read the line, where the array is
    lit = env.judge.sensors[0]
    assert lit.any()
    rows, cols = env.picture.pixel(*env.picture.sensor_points(*pose)[lit].T)
    assert pixel_set(later, render.SENSOR_ON) == set(zip(rows.tolist(), cols.tolist()))


def test_gymnasiums_checker_passes_with_rgb_array():
    env = gymnasium.make("hil/LineFollower-v0", track=TRACK, render_mode="rgb_array")
    try:
        check_env(env.unwrapped)  # made through its spec: render is checked too
    finally:
        env.close()


def test_other_render_modes_are_refused_in_one_line():
    for make in (
        lambda: LineFollowerEnv(track=TRACK, render_mode="human"),
        lambda: LineFollowerVectorEnv(2, track=TRACK, render_mode="human"),
    ):
        with pytest.raises(
            ValueError, match="render_mode 'human': the line follower draws 'rgb_array' frames only"
        ):
            make()


def test_the_vector_env_draws_each_robot():
    venv = LineFollowerVectorEnv(2, track=TRACK, robot="paper", render_mode="rgb_array")
    venv.reset(seed=0, options={"reverse": [False, True]})
    for _ in range(30):
        venv.step(np.array([[0.6, 0.6], [0.6, 0.6]]))
    frames = venv.render()
    assert len(frames) == 2 and all(f.shape == (240, 240, 3) for f in frames)
    s = venv.sim.state
    for i, frame in enumerate(frames):
        assert body_at(frame, venv.picture, s.x[i], s.y[i])
    assert not np.array_equal(frames[0], frames[1])  # one went each way
