"""The robot in the Foxglove 3D panel (a scene entity locked to the `robot`
frame), every message valid under its channel's schema as the file carries
it, and the file header's profile."""

import json

import orjson
import pytest
from jsonschema import Draft7Validator
from mcap.reader import make_reader

from hil.cli import main
from logs.reader import read_log
from logs.scene import robot_scene, track_scene
from logs.schemas import SCHEMAS


@pytest.fixture(scope="module")
def eval_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("scene") / "eval.mcap"
    assert (
        main(
            [
                "eval",
                "--device",
                "mock:ok",
                "--tries",
                "1",
                "--track",
                "paper-train",
                "--log",
                str(path),
                "--json",
            ]
        )
        == 0
    )
    return path


def test_every_schema_is_a_valid_draft_7_schema():
    for schema in SCHEMAS.values():
        Draft7Validator.check_schema(schema)


def test_every_message_is_valid_under_its_channels_schema_in_the_file(eval_log):
    checked = {}
    with open(eval_log, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            validator = Draft7Validator(json.loads(schema.data))
            errors = list(validator.iter_errors(orjson.loads(message.data)))
            assert not errors, f"{channel.topic}: {errors[0].message}"
            checked[channel.topic] = checked.get(channel.topic, 0) + 1
    assert checked["/robot"] == 1 and checked["/track"] == 1 and checked["/sensor"] > 100
    assert {"/wire", "/tf", "/log", "/episode", "/link", "/command", "/telemetry"} <= set(checked)


def test_a_schema_violation_is_caught():
    """The check above can fail: a sphere without its size, a cube's colour as a string."""
    scene = robot_scene(0, _paper())
    validator = Draft7Validator(SCHEMAS["foxglove.SceneUpdate"])
    assert not list(validator.iter_errors(scene))
    del scene["entities"][0]["spheres"][0]["size"]
    scene["entities"][0]["cubes"][0]["color"] = "blue"
    assert sorted(e.message for e in validator.iter_errors(scene)) == [
        "'blue' is not of type 'object'",
        "'size' is a required property",
    ]
    assert not list(
        validator.iter_errors(track_scene(0, "t", [(0.0, 0.0), (1.0, 0.0)], 0.019, False))
    )


def _paper():
    from devices.world.profiles import resolve_profile

    return resolve_profile("paper")


def test_the_robots_body_and_sensors_are_where_the_profile_puts_them():
    """The paper robot (docs/model.md): 20 cm long with the axle at its rear
    edge and M 10 cm ahead of it, wheels 25 cm apart, 2.5 cm wheels; 32
    sensors at a 5 mm pitch 10 cm ahead of M, +77.5 mm (sensor 0, left) to
    -77.5 mm; the marker sensors 70 mm to each side in the same row."""
    update = robot_scene(1_500_000_000_250, _paper())
    assert update["deletions"] == [] and len(update["entities"]) == 1
    robot = update["entities"][0]
    assert (robot["frame_id"], robot["id"], robot["frame_locked"]) == ("robot", "robot/paper", True)
    assert robot["timestamp"] == {"sec": 1500, "nsec": 250}
    assert robot["lifetime"] == {"sec": 0, "nsec": 0}  # until replaced
    at = lambda p: tuple(round(p["pose"]["position"][k], 6) for k in "xyz")
    size = lambda p: tuple(round(p["size"][k], 6) for k in "xyz")
    body, left, right = robot["cubes"]
    assert at(body) == (0.0, 0.0, 0.025) and size(body) == (0.2, 0.25, 0.01)
    assert at(left) == (-0.1, 0.125, 0.025) and at(right) == (-0.1, -0.125, 0.025)
    assert size(left) == (0.05, 0.01, 0.05)
    spheres = robot["spheres"]
    assert len(spheres) == 34
    sensors, markers = spheres[:32], spheres[32:]
    assert at(sensors[0]) == (0.1, 0.0775, 0.002) and at(sensors[31]) == (0.1, -0.0775, 0.002)
    assert all(size(s) == (0.004, 0.004, 0.004) for s in spheres)
    assert [at(m) for m in markers] == [(0.1, 0.07, 0.002), (0.1, -0.07, 0.002)]


def test_the_robot_scene_is_written_once_at_the_runs_start_on_its_own_topic(eval_log):
    with open(eval_log, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        scenes = [
            (c.topic, m.log_time, orjson.loads(m.data))
            for _, c, m in reader.iter_messages(topics=["/robot", "/track", "/episode"])
        ]
    assert (header.profile, header.library) == ("", "hil")  # no profile: ours is not ros1/ros2
    assert topics["/robot"] == topics["/track"] == "foxglove.SceneUpdate"
    robot = [(t, p) for topic, t, p in scenes if topic == "/robot"]
    track = [t for topic, t, _ in scenes if topic == "/track"]
    first_start = min(t for topic, t, p in scenes if topic == "/episode")
    assert len(robot) == 1 and robot[0][0] == track[0] <= first_start
    assert robot[0][1]["entities"][0]["frame_id"] == "robot"
    assert read_log(eval_log).library == "hil"  # still read as ours
