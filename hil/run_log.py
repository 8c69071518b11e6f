"""What a bench run records: the glue between the episode loop and the MCAP
recorder (channels in docs/logs.md).

Every message's log time comes from the recorder's clock (logs.log_clock),
read under the recorder's lock as the message is put aside, and everything
put aside is handed over in the order it was recorded: so a file's messages
are in log-time order. A run on a simulated or lockstep robot is logged on
the robot's clock (log_clock), one window per episode."""

from __future__ import annotations

from dataclasses import asdict
from datetime import datetime
from pathlib import Path

import numpy as np
from orjson import dumps

from hil import __version__
from hil.rules import END_NAMES
from logs import frame_json as fj
from logs.recorder import Recorder, log_line
from logs.recorder_process import OP_EPISODES, OP_FRAMES, OP_TRAINING
from logs.scene import robot_scene, track_scene

# Run output goes to runs/ in the working folder, created on first use: beside
# the agents and reports the commands write there, and never inside the
# source tree's `logs` package (docs/logs.md).
DEFAULT_FOLDER = Path("runs")


# the most characters of WHAT in a default log name: a name from input data (a
# track's, a robot's) can be of any length, and a file name is at most 255 bytes
NAME_PART_CHARS = 80


def name_part(text: str, limit: int = NAME_PART_CHARS) -> str:
    """`text` as a part of a file name: every character but an ASCII letter,
    digit, '.', '_', '+' or '-' becomes '_' (a NUL, a '/', a newline), cut
    to `limit` characters. The name itself is kept whole in the log's
    metadata (record_setting)."""
    safe = "".join(c if c.isascii() and (c.isalnum() or c in "._+-") else "_" for c in text)
    return safe[:limit] or "_"


def default_log_path(
    command: str, what: str, suffix: str = ".mcap", folder: Path = DEFAULT_FOLDER
) -> Path:
    """runs/YYYYMMDD-HHMMSS-COMMAND-WHAT.mcap (or `suffix`), never an existing
    file; WHAT as name_part makes it."""
    folder.mkdir(exist_ok=True)
    stem = f"{datetime.now():%Y%m%d-%H%M%S}-{name_part(command)}-{name_part(what)}"
    path = folder / f"{stem}{suffix}"
    k = 1
    while path.exists():
        k += 1
        path = folder / f"{stem}-{k}{suffix}"
    return path


def log_clock(device) -> str:
    """The clock a run on `device` is logged on: "simulated" where the robot's
    time advances only as the bench steps it (the in-process simulator, a
    robot whose hello says it is lockstep: the emulator, the mock), so that a
    lap plays at its own pace; "wall" for a robot on its own clock (a real
    robot, a real-time emulator or mock), whose clock is the wall clock."""
    return (
        "simulated" if device.info.kind == "sim" or getattr(device, "lockstep", False) else "wall"
    )


def record_setting(
    rec: Recorder, profile, track, rules=None, geometry=None, scene: bool = True
) -> None:
    """The metadata every log carries (robot, track; the rules and the array
    geometry when episodes are judged), and the track and the robot's body as
    Foxglove scenes."""
    rec.metadata("robot", {k: v for k, v in asdict(profile).items()})
    rec.metadata(
        "track",
        {
            "name": track.name,
            "segments": len(track.segments),
            "length_m": track.length_m,
            "closed": track.closed,
            "source": track.source,
            # where the marker sensors cannot tell markers apart
            **({"marker_warnings": list(track.marker_warnings)} if track.marker_warnings else {}),
        },
    )
    if rules is not None:
        rec.metadata(
            "rules",
            {
                **rules.as_dict(),
                "lateral_m": geometry.lateral_m.tolist(),
                "ahead_m": geometry.ahead_m,
            },
        )
    if scene:
        pts = [tuple(p) for p in track.centreline(False).xy[::4].tolist()]
        with rec.lock:
            now = rec.clock.now()
            rec.write(
                "/track", track_scene(now, track.name, pts, track.line_width_m, track.closed), now
            )
            rec.write("/robot", robot_scene(now, profile), now)


class RunLog:
    """One run's recording: metadata, then episodes frame by frame."""

    def __init__(self, recorder: Recorder, run: int = 1) -> None:
        self.rec = recorder
        self.channels = recorder.channels
        self.clock = recorder.clock
        self.run = run
        self.episode = 0
        self.pending: list[tuple] = []  # frames not yet written (see frame)
        self.pending_wire: list[list] = []  # wire bytes among them (frame_json.wire_entry)
        recorder.before_flush.append(self._write_pending)

    def begin(
        self,
        profile,
        track,
        rules,
        geometry,
        controller: dict,
        device: str,
        seed: int,
        agent_file: Path | None = None,
        clock: str = "wall",
    ) -> None:
        """`clock`: what log_clock(the device) says; the wire traffic before
        (the hello) is on the wall clock."""
        with self.rec.lock:
            self.clock.use(clock)
        self.rec.metadata(
            "run",
            {
                "run": self.run,
                "hil_version": __version__,
                "device": device,
                "seed": seed,
                "started": datetime.now().isoformat(),
                "log_clock": clock,
            },
        )
        record_setting(self.rec, profile, track, rules, geometry)
        self.rec.metadata("controller", controller)
        if agent_file is not None:
            self.rec.attach(agent_file.name, agent_file.read_bytes())

    def episode_start(self, try_no: int | None, reverse: bool, seed: int, direction: str) -> None:
        self.episode += 1
        with self.rec.lock:
            self._write_pending()
            now = self.clock.window()
            self.rec.write(
                "/episode",
                {
                    "run": self.run,
                    "episode": self.episode,
                    "try": try_no,
                    "event": "start",
                    "direction": direction,
                    "reverse": reverse,
                    "seed": seed,
                    "segments": None,
                    "time_s": None,
                    "score": None,
                    "end": None,
                    "steps": None,
                    "total_reward": None,
                    "detail": "",
                },
                now,
            )
            self.rec.write(
                "/log",
                log_line(now, f"episode {self.episode} (try {try_no}) starts, {direction}"),
                now,
            )

    def frame(
        self, frame, command, state, reward: float, first: bool = False, telemetry=None
    ) -> None:
        """`telemetry()`, if given, adds the controller's state, action and
        Q-value to the /telemetry message. Every step, so kept cheap: the
        values are put aside as one flat row (logs.frame_json.ROW) and handed
        to the recorder process in blocks, at most FLUSH_EVERY_S apart and at
        every episode end; that process builds the messages."""
        t = frame.truth
        truth = fj.NO_TRUTH if t is None else (t.x, t.y, t.heading, t.progress_m, t.off_track_m)
        if command is None or first:
            tail = fj.FIRST
        else:
            j = state.judge  # its arrays directly: EpisodeState.__getattr__ is slow
            tail = (
                command.seq,
                command.left,
                command.right,
                reward,
                float(j.error[0]),
                bool(j.seen[0]),
                int(j.segments[0]),
                float(j.t[0]),
                None if telemetry is None else telemetry(),
            )
        with self.rec.lock:  # the time and the row together: a hand-over takes both or neither
            self.pending.append(
                (
                    self.clock.robot(frame.t_s),
                    self.episode,
                    frame.seq,
                    frame.t_s,
                    frame.sensors,
                    frame.markers,
                )
                + truth
                + tail
            )
        self.rec.maybe_flush()

    def frame_hook(self, telemetry=None):
        """frame() as an on_frame(frame, command, state, reward) callable."""
        frame = self.frame
        return lambda f, c, s, r: frame(f, c, s, r, c is None, telemetry)

    def _write_pending(self) -> None:
        """The frames put aside, and the wire bytes among them, as one block (the
        recorder's lock is held)."""
        if self.pending:
            pending, wire = self.pending, self.pending_wire
            self.pending, self.pending_wire = [], []
            # /sensor, and /tf with ground truth, /command and /telemetry after the first
            x, command = fj.ROW_AT.x, fj.ROW_AT.command_seq
            messages = sum([(r[x] is not None) + (r[command] is not None) * 2 for r in pending])
            self.rec.op(
                OP_FRAMES,
                dumps({"run": self.run, "rows": pending, "wire": wire}),
                len(pending) + messages + len(wire),
            )

    def episode_end(
        self, try_no: int | None, result, reverse: bool, seed: int, link: dict | None = None
    ) -> None:
        with self.rec.lock:
            self._write_pending()
            now = self.clock.now()
            self.rec.write(
                "/episode",
                {
                    "run": self.run,
                    "episode": self.episode,
                    "try": try_no,
                    "event": "end",
                    "direction": result.direction,
                    "reverse": reverse,
                    "seed": seed,
                    "segments": result.segments,
                    "time_s": result.time_s,
                    "score": result.score,
                    "end": result.end,
                    "steps": result.steps,
                    "total_reward": result.total_reward,
                    "detail": result.detail,
                    "judge": result.judge,
                    "marker_segments": result.marker_segments,
                    "truth_segments": result.truth_segments,
                    "disagreement": result.disagreement,
                },
                now,
            )
            level = 2 if result.end == "complete" and not result.disagreement else 3
            counts = f" (the counts disagree: {result.disagreement})" if result.disagreement else ""
            self.rec.write(
                "/log",
                log_line(
                    now,
                    f"episode {self.episode}: {result.end},"
                    f" {result.segments} segments, {result.time_s:.2f} s,"
                    f" score {result.score:.2f}{counts}",
                    level,
                ),
                now,
            )
            if link is not None:
                self.rec.write("/link", {"run": self.run, **link}, now)
        self.rec.hand_over()  # a crash of the bench from here on loses none of it

    def wire(self, direction: str, data: bytes, can_id: int | None = None) -> None:
        """Raw bytes of the link (a device's tap), at the clock's now: among the
        frames put aside, if there are any, so that they keep their place."""
        with self.rec.lock:
            now = self.clock.now()
            if self.pending:
                self.pending_wire.append(
                    fj.wire_entry(len(self.pending), now, direction, data, can_id)
                )
            else:
                self.rec.wire(direction, data, can_id, now)
        if self.pending:
            self.rec.maybe_flush()


def link_summary(device) -> dict | None:
    stats = getattr(getattr(device, "link", None), "stats", None)
    loop = getattr(device, "loop", None)
    if stats is None:
        return None
    s = {
        k: int(v)
        for k, v in stats.as_dict().items()
        if k
        in ("frames", "crc_errors", "cobs_errors", "malformed", "overruns", "gaps", "duplicates")
    }
    summary = loop.summary() if loop is not None else {}
    rtt50, rtt99 = summary.get("rtt_p50_ms"), summary.get("rtt_p99_ms")
    for counter in ("resends", "watchdog_trips", "missed_deadlines", "sample_gaps"):
        s[counter] = int(getattr(loop, counter, 0))
    s["rtt_p50_ms"] = None if rtt50 is None or np.isnan(rtt50) else float(rtt50)
    s["rtt_p99_ms"] = None if rtt99 is None or np.isnan(rtt99) else float(rtt99)
    return s


def damaged_frames(s: dict) -> int:
    """Frames a link_summary counts as damaged, of every kind (a counter an
    older log's summary lacks counts 0)."""
    return sum(s.get(kind, 0) for kind in ("crc_errors", "cobs_errors", "malformed", "overruns"))


def describe_link(s: dict) -> str:
    """One line of a link's counters (link_summary), for the end of a run."""
    return (
        f"link: {s['frames']:,} frames received, {damaged_frames(s):,} damaged ({s['crc_errors']:,} CRC,"
        f" {s['cobs_errors']:,} COBS, {s['malformed']:,} malformed, {s['overruns']:,}"
        f" overruns); {s['gaps']:,} sequence gaps, {s['duplicates']:,} duplicates,"
        f" {s['sample_gaps']:,} samples skipped, {s['resends']:,} commands resent,"
        f" {s['watchdog_trips']:,} watchdog trips, {s['missed_deadlines']:,} missed deadlines"
    )


class TrainingLog:
    """What `hil train` records: every episode of every agent as an event with
    its statistics, streamed as training goes, and the frames of a sample of
    episodes (hil.learning.trainer.Capture rows).

    On the simulated clock: each episode whose frames are logged gets a window
    of its own, after the previous one's, and its frames follow its simulated
    time; the end events of a block of episodes carry the clock's time when
    the block is recorded, so an episode logged as an event only takes no log
    time."""

    def __init__(self, recorder: Recorder) -> None:
        self.rec = recorder
        self.clock = recorder.clock

    def begin(
        self, profile, track, rules, geometry, configs: list[dict], seeds: list[int], episodes: int
    ) -> None:
        with self.rec.lock:
            self.clock.use("simulated")
        self.rec.metadata(
            "run",
            {
                "run": 1,
                "hil_version": __version__,
                "command": "train",
                "seeds": seeds,
                "episodes": episodes,
                "started": datetime.now().isoformat(),
                "log_clock": "simulated",
            },
        )
        record_setting(self.rec, profile, track, rules, geometry)
        self.rec.metadata("controller", {"agents": configs})

    def episodes(self, agent: int, seed: int, log, first: int, last: int, labels) -> None:
        """Episodes first..last-1 of one agent (an EpisodeLog), as one block:
        the recorder process makes the events."""
        part = slice(first, last)
        columns = {
            name: getattr(log, name)[part].tolist()
            for name in (
                "reverse",
                "segments",
                "time_s",
                "score",
                "end",
                "steps",
                "reward",
                "explored",
                "exploration",
            )
        }
        with self.rec.lock:
            self.rec.op(
                OP_EPISODES,
                dumps(
                    {
                        "t_ns": self.clock.now(),
                        "run": agent + 1,
                        "seed": seed,
                        "first": first + 1,
                        "labels": list(labels),
                        "end_names": {str(k): v for k, v in END_NAMES.items()},
                        **columns,
                    }
                ),
                last - first,
            )
        self.rec.maybe_flush()

    def frames(
        self,
        agent: int,
        seed: int,
        episode: int,
        rows: np.ndarray,
        reverse: bool,
        direction: str,
        why: str,
    ) -> None:
        """One captured training episode, frame by frame, in the shapes of an
        evaluation run's channels (so `hil replay` re-checks it); the recorder
        process renders the rows (logs.frame_json.write_training)."""
        columns = np.ascontiguousarray(rows, np.float64)
        with self.rec.lock:
            base = self.clock.window()
            self.rec.write(
                "/episode",
                {
                    "run": agent + 1,
                    "episode": episode,
                    "try": None,
                    "event": "start",
                    "direction": direction,
                    "reverse": reverse,
                    "seed": seed,
                    "segments": None,
                    "time_s": None,
                    "score": None,
                    "end": None,
                    "steps": None,
                    "total_reward": None,
                    "detail": why,
                },
                base,
            )
            self.clock.robot_span(columns[:, fj.TRAINING_AT.t_s])  # the window, to its last frame
            head = dumps({"run": agent + 1, "episode": episode, "t_ns": base})
            self.rec.op(
                OP_TRAINING,
                len(head).to_bytes(4, "little") + head + columns.tobytes(),
                4 * len(rows) - 2,
            )
        self.rec.maybe_flush()
