"""The per-frame messages (/tf, /sensor, /command, /telemetry, and the /wire
bytes between frames) as JSON, many frames at a time.

Building a dict per message and serialising it costs about a microsecond;
here the values of all frames go through orjson in one call, are cut into
one JSON text per value, and are put into byte templates of the messages.
The bytes are exactly what orjson writes for the same dicts (tests check),
so readers cannot tell the paths apart. Values must be numbers, booleans or
None: a string's comma would cut it in two.
"""

from __future__ import annotations

import base64
import math
from collections import namedtuple
from operator import itemgetter

import numpy as np
import orjson

from logs.log_clock import episode_times

NS = 1_000_000_000
HALF_PI = math.pi / 2

TF = (
    b'{"timestamp":{"sec":%b,"nsec":%b},"parent_frame_id":"track","child_frame_id":"robot",'
    b'"translation":{"x":%b,"y":%b,"z":0.0},"rotation":{"x":0.0,"y":0.0,"z":%b,"w":%b}}'
)
SENSOR = (
    b'{"run":%b,"episode":%b,"seq":%b,"t_s":%b,"sensors":%b,"markers":%b,'
    b'"truth":{"x":%b,"y":%b,"heading":%b,"progress_m":%b,"off_track_m":%b}}'
)
SENSOR_NO_TRUTH = (
    b'{"run":%b,"episode":%b,"seq":%b,"t_s":%b,"sensors":%b,"markers":%b,"truth":null}'
)
COMMAND = b'{"run":%b,"episode":%b,"seq":%b,"left":%b,"right":%b}'
# the bench's controller view; a Q-agent's telemetry adds its choice (see hil.run_log)
TELEMETRY = (
    b'{"run":%b,"episode":%b,"error":%b,"seen":%b,"reward":%b,"segments":%b,"t_s":%b,'
    b'"state":null,"action":null,"explored":false,"exploration":null,"q_value":null}'
)
# a training frame: the learner's state, action pair and whether it explored
TELEMETRY_TRAINING = (
    b'{"run":%b,"episode":%b,"error":%b,"seen":null,"reward":%b,"segments":null,'
    b'"t_s":%b,"state":%b,"action":[%b,%b],"explored":%b,"exploration":null,'
    b'"q_value":null}'
)


_WIRE_HEAD = {d: b'{"direction":"%s","data_b64":"' % d.encode() for d in ("rx", "tx")}


def wire_json(direction: str, data_b64: bytes, can_id: int | None) -> bytes:
    """hil.Wire, put together without a dict (it is per read)."""
    tail = b'","can_id":null}' if can_id is None else b'","can_id":%d}' % can_id
    return _WIRE_HEAD[direction] + data_b64 + tail


def wire_entry(before: int, t_ns: int, direction: str, data: bytes, can_id: int | None) -> list:
    """Wire bytes recorded between frames, as a block carries them (write_frames):
    written before frame row `before` of the block."""
    return [before, t_ns, direction, base64.b64encode(data).decode(), can_id]


def positions(kind: str, names: tuple[str, ...]):
    """Each name's index in a row laid out as `names`, as attributes (a
    named tuple: the compiled trainer reads it as constants too)."""
    return namedtuple(kind, names)(*range(len(names)))


def rendered(rows: list) -> list[list[bytes]]:
    """Each row's values (a non-empty sequence of numbers, booleans, None) as
    JSON texts, all rows through orjson at once."""
    if not rows:
        return []
    return [row.split(b",") for row in orjson.dumps(rows)[2:-2].split(b"],[")]


def pose(t_ns: int, x: float, y: float, heading: float) -> tuple:
    """The values of TF: the robot's pose as foxglove.FrameTransform (our
    heading is from +y; Foxglove's x-forward frame is turned by heading + 90
    degrees about z, so the robot frame's +x points where it drives)."""
    half_yaw = (heading + HALF_PI) / 2
    return t_ns // NS, t_ns % NS, x, y, math.sin(half_yaw), math.cos(half_yaw)


# -- blocks of frames, rendered in the recorder's process (logs.recorder_process) ----------
# An evaluation frame as the bench's loop puts it aside: one flat row, None
# where the frame has no ground truth, and for the first frame (no command)
ROW = (
    "t_ns",
    "episode",
    "seq",
    "t_s",
    "sensors",
    "markers",
    "x",
    "y",
    "heading",
    "progress_m",
    "off_track_m",
    "command_seq",
    "left",
    "right",
    "reward",
    "error",
    "seen",
    "segments",
    "time_s",
    "extra",
)
ROW_AT = positions("RowAt", ROW)
_TRUTH_FIELDS = ("x", "y", "heading", "progress_m", "off_track_m")
NO_TRUTH = (None,) * len(_TRUTH_FIELDS)
FIRST = (None,) * (len(ROW) - ROW_AT.command_seq)
_fields = lambda *names: itemgetter(*(getattr(ROW_AT, n) for n in names))  # noqa: E731
_head = _fields("episode", "seq", "t_s", "sensors", "markers")
_truth = _fields(*_TRUTH_FIELDS)
# /command's values, then /telemetry's (in its template's order)
_command = _fields("command_seq", "left", "right", "error", "seen", "reward", "segments", "time_s")


def write_frames(add, channels: dict[str, int], block: dict) -> None:
    """A block of evaluation frames (block["rows"], laid out as ROW) as /tf,
    /sensor, /command and /telemetry messages; `extra` (a Q-agent's choice, a
    dict or None) is merged into /telemetry. The wire bytes recorded among
    them (block["wire"], wire_entry lists) go in between, where they were
    recorded, so the messages stay in the order of their log times."""
    run, frames = block["run"], block["rows"]
    wire = block.get("wire") or ()
    next_wire = wire[0][0] if wire else len(frames) + 1
    w, wire_channel = 0, channels["/wire"]
    at = ROW_AT
    t_ns, x, y, heading, command, extra = at.t_ns, at.x, at.y, at.heading, at.command_seq, at.extra
    head, truth, commanded = _head, _truth, _command
    rows = []
    for f in frames:
        row = [run, *head(f)]
        if f[x] is not None:
            row += (*truth(f), *pose(f[t_ns], f[x], f[y], f[heading]))
        if f[command] is not None:
            row += commanded(f)
        rows.append(row)
    tf, sensor, cmd, tel = (
        channels["/tf"],
        channels["/sensor"],
        channels["/command"],
        channels["/telemetry"],
    )
    for i, (f, v) in enumerate(zip(frames, rendered(rows))):
        while next_wire <= i:
            _, when, direction, data, can_id = wire[w]
            add(wire_channel, wire_json(direction, data.encode(), can_id), when)
            w += 1
            next_wire = wire[w][0] if w < len(wire) else len(frames) + 1
        now = f[t_ns]
        if f[x] is not None:
            add(tf, TF % tuple(v[11:17]), now)
            add(sensor, SENSOR % tuple(v[:11]), now)
            k = 17
        else:
            add(sensor, SENSOR_NO_TRUTH % tuple(v[:6]), now)
            k = 6
        if f[command] is None:
            continue
        add(cmd, COMMAND % (v[0], v[1], v[k], v[k + 1], v[k + 2]), now)
        if f[extra] is None:
            add(
                tel, TELEMETRY % (v[0], v[1], v[k + 3], v[k + 4], v[k + 5], v[k + 6], v[k + 7]), now
            )
        else:  # a Q-agent's choice: rare enough for the dict path
            add(
                tel,
                orjson.dumps(
                    {
                        "run": run,
                        "episode": f[at.episode],
                        "error": f[at.error],
                        "seen": f[at.seen],
                        "reward": f[at.reward],
                        "segments": f[at.segments],
                        "t_s": f[at.time_s],
                        "state": None,
                        "action": None,
                        "explored": False,
                        "exploration": None,
                        "q_value": None,
                        **f[extra],
                    }
                ),
                now,
            )
    for _, when, direction, data, can_id in wire[w:]:  # after the block's last frame
        add(wire_channel, wire_json(direction, data.encode(), can_id), when)


# A captured training episode: float64 rows of these columns (frame 0 has no
# command), as the trainer's kernel writes them (hil.learning.trainer.Capture)
TRAINING = (
    "t_s",
    "sensors",
    "markers",
    "left",
    "right",
    "reward",
    "state",
    "a0",
    "a1",
    "explored",
    "x",
    "y",
    "heading",
    "progress_m",
    "off_track_m",
    "error",
)
TRAINING_AT = positions("TrainingAt", TRAINING)


def write_training(add, channels: dict[str, int], head: dict, data) -> None:
    """One training episode's frames: log times follow the simulated clock from
    head["t_ns"] (logs.log_clock.episode_times), so the lap plays at its pace
    in Foxglove."""
    rows = np.frombuffer(data, np.float64).reshape(-1, len(TRAINING)).copy()
    col = lambda name: rows[:, getattr(TRAINING_AT, name)]
    ints = lambda name: col(name).astype(np.int64).tolist()
    floats = lambda name: col(name).tolist()
    t_ns = episode_times(head["t_ns"], col("t_s"))
    half_yaw = (col("heading") + HALF_PI) / 2
    columns = (
        (t_ns // NS).tolist(),
        (t_ns % NS).tolist(),
        floats("x"),
        floats("y"),
        floats("heading"),
        np.sin(half_yaw).tolist(),
        np.cos(half_yaw).tolist(),
        list(range(len(rows))),
        floats("t_s"),
        ints("sensors"),
        ints("markers"),
        floats("progress_m"),
        floats("off_track_m"),
        floats("left"),
        floats("right"),
        floats("error"),
        floats("reward"),
        ints("state"),
        ints("a0"),
        ints("a1"),
        (col("explored") != 0).tolist(),
    )
    tf, sensor, cmd, tel = (
        channels["/tf"],
        channels["/sensor"],
        channels["/command"],
        channels["/telemetry"],
    )
    r, e = b"%d" % head["run"], b"%d" % head["episode"]
    for k, (now, v) in enumerate(zip(t_ns.tolist(), rendered(list(zip(*columns))))):
        add(tf, TF % (v[0], v[1], v[2], v[3], v[5], v[6]), now)
        add(sensor, SENSOR % (r, e, v[7], v[8], v[9], v[10], v[2], v[3], v[4], v[11], v[12]), now)
        if k == 0:
            continue
        add(cmd, COMMAND % (r, e, v[7], v[13], v[14]), now)
        add(tel, TELEMETRY_TRAINING % (r, e, v[15], v[16], v[8], v[17], v[18], v[19], v[20]), now)


def training_events(block: dict) -> list[dict]:
    """/episode end events of a run of training episodes, from their columns
    (block: run, seed, first episode number, labels of the directions, names
    of the ends, and one list per statistic)."""
    run, seed, first = block["run"], block["seed"], block["first"]
    labels = block["labels"]
    ends = {int(code): name for code, name in block["end_names"].items()}
    return [
        {
            "run": run,
            "episode": first + k,
            "try": None,
            "event": "end",
            "direction": labels[rev],
            "reverse": bool(rev),
            "seed": seed,
            "segments": seg,
            "time_s": time_s,
            "score": score,
            "end": ends[end],
            "steps": steps,
            "total_reward": reward,
            "detail": f"explored {explored:.4f}, exploration {param:.6g}",
        }
        for k, (rev, seg, time_s, score, end, steps, reward, explored, param) in enumerate(
            zip(
                block["reverse"],
                block["segments"],
                block["time_s"],
                block["score"],
                block["end"],
                block["steps"],
                block["reward"],
                block["explored"],
                block["exploration"],
            )
        )
    ]
