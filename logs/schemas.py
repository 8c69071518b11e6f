"""The JSON schemas of every channel (jsonschema, as MCAP's `jsonschema`
encoding expects), ours and Foxglove's well-known ones by their published
names and field names, so a log opens in Foxglove without a plugin."""

from __future__ import annotations

import json

_TIME = {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
_VEC3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_QUAT = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
_COLOR = {"type": "object", "properties": {k: {"type": "number"} for k in "rgba"}}
_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}}
# foxglove.CubePrimitive and foxglove.SpherePrimitive: a centre's pose, a size, a colour
_SOLID = {
    "type": "object",
    "properties": {"pose": _POSE, "size": _VEC3, "color": _COLOR},
    "required": ["pose", "size", "color"],
}


def _obj(title: str, description: str, props: dict, required: list[str] | None = None) -> dict:
    return {
        "$schema": "http://json-schema.org/draft-07/schema#",
        "title": title,
        "description": description,
        "type": "object",
        "properties": props,
        "required": required if required is not None else list(props),
    }


_num, _int, _str, _bool = (
    {"type": "number"},
    {"type": "integer"},
    {"type": "string"},
    {"type": "boolean"},
)

SCHEMAS = {
    "hil.Wire": _obj(
        "hil.Wire",
        "Raw bytes on the link, exactly as sent or received (base64); CAN: one frame per message",
        {
            "direction": {"enum": ["rx", "tx"]},
            "data_b64": _str,
            "can_id": {"type": ["integer", "null"]},
        },
    ),
    "hil.SensorFrame": _obj(
        "hil.SensorFrame",
        "A decoded sensor frame",
        {
            "run": _int,
            "episode": _int,
            "seq": _int,
            "t_s": _num,
            "sensors": _int,
            "markers": _int,
            "truth": {"type": ["object", "null"]},
        },
    ),
    "hil.MotorCommand": _obj(
        "hil.MotorCommand",
        "A motor command (duties in [-1, 1])",
        {"run": _int, "episode": _int, "seq": _int, "left": _num, "right": _num},
    ),
    "hil.EpisodeEvent": _obj(
        "hil.EpisodeEvent",
        "The start or end of an episode",
        {
            "run": _int,
            "episode": _int,
            "try": {"type": ["integer", "null"]},
            "event": {"enum": ["start", "end"]},
            "direction": _str,
            "reverse": _bool,
            "seed": _int,
            "segments": {"type": ["integer", "null"]},
            "time_s": {"type": ["number", "null"]},
            "score": {"type": ["number", "null"]},
            "end": {"type": ["string", "null"]},
            "steps": {"type": ["integer", "null"]},
            "total_reward": {"type": ["number", "null"]},
            "detail": _str,
            # an end event of a judged try also says who credited the segments and
            # what each count was (docs/episode.md); training's events do not
            "judge": {"enum": ["truth", "markers", "operator"]},
            "marker_segments": _int,
            "truth_segments": {"type": ["integer", "null"]},
            "disagreement": _str,
        },
        [
            "run",
            "episode",
            "try",
            "event",
            "direction",
            "reverse",
            "seed",
            "segments",
            "time_s",
            "score",
            "end",
            "steps",
            "total_reward",
            "detail",
        ],
    ),
    "hil.Telemetry": _obj(
        "hil.Telemetry",
        "What the controller saw and did on one frame",
        {
            "run": _int,
            "episode": _int,
            "error": _num,
            "seen": {"type": ["boolean", "null"]},
            "reward": _num,
            "segments": {"type": ["integer", "null"]},
            "t_s": _num,
            "state": {"type": ["integer", "null"]},
            "action": {"type": ["array", "null"]},
            "explored": _bool,
            "exploration": {"type": ["number", "null"]},
            "q_value": {"type": ["number", "null"]},
        },
    ),
    "hil.LinkStats": _obj(
        "hil.LinkStats",
        "Counters of the link and the loop",
        {
            "run": _int,
            "frames": _int,
            "crc_errors": _int,
            "cobs_errors": _int,
            "malformed": _int,
            "overruns": _int,
            "gaps": _int,
            "duplicates": _int,
            "resends": _int,
            "rtt_p50_ms": {"type": ["number", "null"]},
            "rtt_p99_ms": {"type": ["number", "null"]},
        },
        required=["run", "frames"],
    ),
    "foxglove.FrameTransform": _obj(
        "foxglove.FrameTransform",
        "Foxglove: a transform between frames",
        {
            "timestamp": _TIME,
            "parent_frame_id": _str,
            "child_frame_id": _str,
            "translation": _VEC3,
            "rotation": _QUAT,
        },
    ),
    "foxglove.SceneUpdate": _obj(
        "foxglove.SceneUpdate",
        "Foxglove: scene entities",
        {
            "deletions": {"type": "array"},
            "entities": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {
                        "timestamp": _TIME,
                        "frame_id": _str,
                        "id": _str,
                        "lifetime": _TIME,
                        "frame_locked": _bool,
                        "metadata": {"type": "array"},
                        "arrows": {"type": "array"},
                        "cubes": {"type": "array", "items": _SOLID},
                        "spheres": {"type": "array", "items": _SOLID},
                        "cylinders": {"type": "array"},
                        "lines": {
                            "type": "array",
                            "items": {
                                "type": "object",
                                "properties": {
                                    "type": _int,
                                    "pose": _POSE,
                                    "thickness": _num,
                                    "scale_invariant": _bool,
                                    "points": {"type": "array", "items": _VEC3},
                                    "color": _COLOR,
                                    "colors": {"type": "array"},
                                    "indices": {"type": "array"},
                                },
                            },
                        },
                        "triangles": {"type": "array"},
                        "texts": {"type": "array"},
                        "models": {"type": "array"},
                    },
                    "required": ["timestamp", "frame_id", "id", "lifetime", "frame_locked"],
                },
            },
        },
    ),
    "foxglove.Log": _obj(
        "foxglove.Log",
        "Foxglove: a log line",
        {
            "timestamp": _TIME,
            "level": _int,
            "message": _str,
            "name": _str,
            "file": _str,
            "line": _int,
        },
    ),
}

# topic -> schema name
TOPICS = {
    "/wire": "hil.Wire",
    "/sensor": "hil.SensorFrame",
    "/command": "hil.MotorCommand",
    "/episode": "hil.EpisodeEvent",
    "/telemetry": "hil.Telemetry",
    "/link": "hil.LinkStats",
    "/tf": "foxglove.FrameTransform",
    "/track": "foxglove.SceneUpdate",
    "/log": "foxglove.Log",
    "/robot": "foxglove.SceneUpdate",
}


def schema_bytes(name: str) -> bytes:
    return json.dumps(SCHEMAS[name], sort_keys=True).encode()
