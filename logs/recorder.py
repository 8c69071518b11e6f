"""Writing a run to an MCAP file: chunked, zstd-compressed, indexed, and
flushed at least once a second so that a killed run leaves a readable file.

The recorder is written to, never read from, by the bench: every call is one
message, with its log time in nanoseconds of the host's wall clock.
"""
from __future__ import annotations

import base64
import json
import math
import time
from pathlib import Path

import orjson
from mcap.writer import CompressionType, Writer

from logs.schemas import TOPICS, schema_bytes

FLUSH_EVERY_S = 0.5           # at most this long between flushes (the promise is 1 s)
PROFILE = "hil"


class Recorder:
    def __init__(self, path: str | Path, library: str = "hil") -> None:
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"{self.path} exists; logs are never overwritten")
        self.file = open(self.path, "xb")
        self.writer = Writer(self.file, chunk_size=256 * 1024, compression=CompressionType.ZSTD)
        self.writer.start(profile=PROFILE, library=library)
        self.channels: dict[str, int] = {}
        for topic, schema in TOPICS.items():
            sid = self.writer.register_schema(schema, "jsonschema", schema_bytes(schema))
            self.channels[topic] = self.writer.register_channel(topic, "json", sid)
        self.sequence = 0
        self.messages = 0
        self.last_flush = time.monotonic()
        self.closed = False

    # -- writing -----------------------------------------------------------------
    def write(self, topic: str, payload: dict, t_ns: int | None = None) -> None:
        t_ns = time.time_ns() if t_ns is None else t_ns
        self.sequence += 1
        self.writer.add_message(self.channels[topic], log_time=t_ns, publish_time=t_ns,
                                data=orjson.dumps(payload),
                                sequence=self.sequence)
        self.messages += 1
        self.maybe_flush()

    def wire(self, direction: str, data: bytes, can_id: int | None = None) -> None:
        self.write("/wire", {"direction": direction, "data_b64": base64.b64encode(data).decode(),
                             "can_id": can_id})

    def metadata(self, name: str, values: dict) -> None:
        self.writer.add_metadata(name, {k: v if isinstance(v, str) else json.dumps(v)
                                        for k, v in values.items()})

    def attach(self, name: str, data: bytes, media_type: str = "application/octet-stream") -> None:
        now = time.time_ns()
        self.writer.add_attachment(create_time=now, log_time=now, name=name, media_type=media_type,
                                   data=data)

    def maybe_flush(self) -> None:
        if time.monotonic() - self.last_flush >= FLUSH_EVERY_S:
            self.flush()

    def flush(self) -> None:
        self.writer.flush()          # closes the chunk in progress, writes it out
        self.last_flush = time.monotonic()

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self.writer.finish()
        self.file.close()

    @property
    def size(self) -> int:
        return self.path.stat().st_size

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def stamp(t_ns: int) -> dict:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def frame_transform(t_ns: int, x: float, y: float, heading: float) -> dict:
    """The robot's pose as foxglove.FrameTransform: frame "robot" in "track".

    Our heading is measured from +y; Foxglove's x-forward frames are turned by
    heading + 90 degrees about z, so the robot frame's +x points where it drives."""
    yaw = heading + math.pi / 2
    return {"timestamp": stamp(t_ns), "parent_frame_id": "track", "child_frame_id": "robot",
            "translation": {"x": x, "y": y, "z": 0.0},
            "rotation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}}


def track_scene(t_ns: int, name: str, points: list[tuple[float, float]], width_m: float,
                closed: bool) -> dict:
    """The track's centreline as one foxglove.SceneUpdate line primitive."""
    return {"deletions": [], "entities": [{
        "timestamp": stamp(t_ns), "frame_id": "track", "id": f"track/{name}",
        "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False, "metadata": [],
        "lines": [{"type": 1 if closed else 0,
                   "pose": {"position": {"x": 0, "y": 0, "z": 0},
                            "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
                   "thickness": width_m, "scale_invariant": False,
                   "points": [{"x": x, "y": y, "z": 0.0} for x, y in points],
                   "color": {"r": 0.1, "g": 0.1, "b": 0.1, "a": 1.0}, "colors": [], "indices": []}],
        "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "triangles": [], "texts": [],
        "models": []}]}


def log_line(t_ns: int, message: str, level: int = 2) -> dict:
    """foxglove.Log: level 1 debug, 2 info, 3 warning, 4 error, 5 fatal."""
    return {"timestamp": stamp(t_ns), "level": level, "message": message, "name": "hil",
            "file": "", "line": 0}
