"""What the Foxglove 3D panel draws (foxglove.SceneUpdate): the track in the
`track` frame, and the robot's body and sensors in the `robot` frame, which
/tf moves along the track.

The `robot` frame (logs.frame_json.pose): origin at the centre of mass M,
+x forward (where the robot drives), +y to its left, +z up; metres.
"""

from __future__ import annotations

ZERO = {"sec": 0, "nsec": 0}
IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
BODY_THICKNESS_M = 0.01  # the chassis as a plate: no profile gives its height
WHEEL_WIDTH_M = 0.01
BODY_COLOUR = {"r": 0.25, "g": 0.45, "b": 0.85, "a": 0.5}  # see-through: the line shows below
WHEEL_COLOUR = {"r": 0.1, "g": 0.1, "b": 0.1, "a": 1.0}
SENSOR_COLOUR = {"r": 0.9, "g": 0.1, "b": 0.1, "a": 1.0}
MARKER_COLOUR = {"r": 1.0, "g": 0.6, "b": 0.0, "a": 1.0}


def stamp(t_ns: int) -> dict:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def _entity(t_ns: int, frame_id: str, entity_id: str, frame_locked: bool, **primitives) -> dict:
    """One foxglove.SceneEntity, every primitive list present (empty unless given)."""
    return {
        "timestamp": stamp(t_ns),
        "frame_id": frame_id,
        "id": entity_id,
        "lifetime": ZERO,
        "frame_locked": frame_locked,
        "metadata": [],
        **{
            kind: primitives.get(kind, [])
            for kind in (
                "arrows",
                "cubes",
                "spheres",
                "cylinders",
                "lines",
                "triangles",
                "texts",
                "models",
            )
        },
    }


def _box(x: float, y: float, z: float, size: tuple[float, float, float], colour: dict) -> dict:
    """A foxglove.CubePrimitive (also SpherePrimitive's shape): centre and size."""
    return {
        "pose": {"position": {"x": x, "y": y, "z": z}, "orientation": IDENTITY},
        "size": dict(zip("xyz", size)),
        "color": colour,
    }


def track_scene(
    t_ns: int, name: str, points: list[tuple[float, float]], width_m: float, closed: bool
) -> dict:
    """The track's centreline as one foxglove.SceneUpdate line primitive."""
    line = {
        "type": 1 if closed else 0,
        "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": IDENTITY},
        "thickness": width_m,
        "scale_invariant": False,
        "points": [{"x": x, "y": y, "z": 0.0} for x, y in points],
        "color": {"r": 0.1, "g": 0.1, "b": 0.1, "a": 1.0},
        "colors": [],
        "indices": [],
    }
    return {
        "deletions": [],
        "entities": [_entity(t_ns, "track", f"track/{name}", False, lines=[line])],
    }


def robot_scene(t_ns: int, profile) -> dict:
    """The robot of `profile` (a devices.world.profiles.RobotProfile: its body,
    wheels, line sensors and marker sensors, docs/model.md) as one entity
    locked to the `robot` frame, so it follows /tf. The body spans the
    profile's length from the axle (its rear edge) forward and its wheel track
    across; the sensors are spheres at their positions, a pitch wide."""
    d, length, track = profile.com_ahead_of_axle_m, profile.length_m, profile.width_m
    r, pitch = profile.wheel_radius_m, profile.sensor_pitch_m
    body = _box(length / 2 - d, 0.0, r, (length, track, BODY_THICKNESS_M), BODY_COLOUR)
    wheels = [
        _box(-d, side * track / 2, r, (2 * r, WHEEL_WIDTH_M, 2 * r), WHEEL_COLOUR)
        for side in (1, -1)
    ]
    dot = (0.8 * pitch,) * 3
    ahead, marker_ahead = profile.array_ahead_of_com_m, profile.marker_ahead_of_com_m
    sensors = [
        _box(ahead, lateral, dot[0] / 2, dot, SENSOR_COLOUR)
        for lateral in profile.sensor_lateral_m()
    ]
    markers = [
        _box(marker_ahead, side * profile.marker_sensor_offset_m, dot[0] / 2, dot, MARKER_COLOUR)
        for side in (1, -1)
    ]
    return {
        "deletions": [],
        "entities": [
            _entity(
                t_ns,
                "robot",
                f"robot/{profile.name}",
                True,
                cubes=[body, *wheels],
                spheres=[*sensors, *markers],
            )
        ],
    }
