import base64
import json
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from conftest import eventually
from mcap.reader import make_reader
from mcap.writer import Writer
from replayed_logs import check_episodes

from devices.protocol import messages as m
from devices.protocol.framing import Deframer
from devices.robots.emulator import Emulator
from devices.robots.endpoint import RobotEndpoint
from devices.world.sim_device import SimDevice
from devices.world.tracks import resolve_track
from hil.cli import main
from hil.offline.replay import EpisodeReader
from hil.offline.transitions import of_episode
from hil.train import run as training_run
from logs.reader import LogContents, LogError, read_log


@dataclass
class Transitions:
    """The transitions of small logs, all in memory (the bench streams them:
    hil.offline.transitions.LogEpisodes)."""

    observations: np.ndarray
    next_observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray
    episode: np.ndarray  # (N,) int: index into the episode arrays
    episode_source: list[str]
    episode_end: list[str]
    e_max: float

    def __len__(self) -> int:
        return len(self.rewards)


def from_logs(logs: list[LogContents]) -> Transitions:
    """Every episode of the logs as transitions, concatenated."""
    parts, e_max = [], None
    for log in logs:
        reader = EpisodeReader(log)
        for ep in reader:
            e_max = reader.rules()[1].e_max
            t = of_episode(ep, f"{log.path.name}#{ep.key[0]}/{ep.key[1]}")
            if t is not None:
                parts.append(t)
    if not parts:
        raise LogError("no transitions: the logs hold no episode with two frames or more")
    cat = lambda name: np.concatenate([getattr(t, name) for t in parts])  # noqa: E731
    return Transitions(
        cat("observations"),
        cat("next_observations"),
        cat("actions"),
        cat("rewards"),
        cat("terminations"),
        cat("truncations"),
        np.concatenate([np.full(len(t), k, np.int32) for k, t in enumerate(parts)]),
        [t.source for t in parts],
        [t.end for t in parts],
        e_max,
    )


def run_eval(capsys, *argv):
    """hil eval --json, and the log it wrote (named on stderr)."""
    code = main(["eval", "--tries", "2", "--track", "paper-train", "--json", *argv])
    out, err = capsys.readouterr()
    doc = json.loads(out)
    logs = [line.split()[1] for line in err.splitlines() if line.startswith("log: ")]
    doc["log"] = logs[0] if logs else None
    return code, doc


def test_eval_records_a_log_that_the_mcap_library_reads(capsys):
    code, doc = run_eval(capsys)
    assert code == 0
    path = Path(doc["log"])
    assert path.parent.name == "runs" and path.name.endswith("-eval-pd-paper-train.mcap")
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        schemas = {s.name for s in summary.schemas.values()}
        topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        counts = summary.statistics.channel_message_counts
        by_topic = {summary.channels[cid].topic: n for cid, n in counts.items()}
        meta = {x.name: x.metadata for x in reader.iter_metadata()}
    assert {"foxglove.FrameTransform", "foxglove.SceneUpdate", "foxglove.Log"} <= schemas
    assert topics["/tf"] == "foxglove.FrameTransform" and topics["/track"] == "foxglove.SceneUpdate"
    steps = sum(t["steps"] for t in doc["tries"])
    assert by_topic["/sensor"] == steps + 2 and by_topic["/command"] == steps
    assert by_topic["/episode"] == 4 and by_topic["/track"] == 1
    assert json.loads(meta["track"]["segments"]) == 8 and meta["controller"]["controller"] == "pd"


def test_replay_recomputes_every_episode_from_the_frames(capsys):
    _, doc = run_eval(capsys, "--robot", "paper-real")
    log = read_log(doc["log"])
    checks = check_episodes(log)
    assert [c.matches for c in checks] == [True, True]
    assert [c.score for c in checks] == [t["score"] for t in doc["tries"]]
    assert main(["replay", doc["log"], "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["all_match"] and rep["complete"] and len(rep["episodes"]) == 2


def test_a_tampered_log_is_caught(capsys, tmp_path):
    _, doc = run_eval(capsys)
    log = read_log(doc["log"])
    ep = next(p for _, p in log.messages["/episode"] if p["event"] == "end")
    ep["score"] += 1.0
    assert [c.matches for c in check_episodes(log)] == [False, True]


def test_raw_wire_bytes_decode_to_the_logged_frames(capsys, profile):
    emu = Emulator(RobotEndpoint(SimDevice(profile, resolve_track("paper-train"))), "pty")
    name = emu.start()
    try:
        _, doc = run_eval(capsys, "--device", name)
    finally:
        emu.stop()
    log = read_log(doc["log"])
    rx = b"".join(
        base64.b64decode(w["data_b64"]) for w in log.topic("/wire") if w["direction"] == "rx"
    )
    tx = b"".join(
        base64.b64decode(w["data_b64"]) for w in log.topic("/wire") if w["direction"] == "tx"
    )
    # every logged frame is on the wire, byte for byte (the wire may carry more:
    # a sample sent again after a resent command)
    sensors = {x.seq: x for x in Deframer().feed(rx) if isinstance(x, m.Sensor)}
    logged = log.topic("/sensor")
    assert len(sensors) >= len(logged) > 900  # two laps of about 5 s at Ts = 10 ms
    assert all(
        (sensors[f["seq"]].sensors, sensors[f["seq"]].markers, sensors[f["seq"]].time_us)
        == (f["sensors"], f["markers"], round(f["t_s"] * 1e6))
        for f in logged
    )
    sent = [
        (m.duty_from_wire(c.left), m.duty_from_wire(c.right))
        for c in Deframer().feed(tx)
        if isinstance(c, m.Command)
    ]
    assert {(c["left"], c["right"]) for c in log.topic("/command")} <= set(sent)


def test_a_killed_run_leaves_a_readable_log(tmp_path, profile):
    robot = RobotEndpoint(SimDevice(profile, resolve_track("paper-complex")), lockstep=False)
    emu = Emulator(robot, "pty")
    name = emu.start()
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hil", "eval", "--device", name, "--log", str(path)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    seen_before_kill = 0
    try:
        # wait until the running process has flushed at least 150 frames to disk
        deadline = time.time() + 60
        while seen_before_kill < 150 and time.time() < deadline:
            time.sleep(0.2)
            if path.exists() and path.stat().st_size > 0:
                seen_before_kill = len(read_log(path).topic("/sensor"))
        assert seen_before_kill >= 150, "the run never flushed its log"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        emu.stop()
    log = read_log(path)
    assert not log.complete and ("cut short" in log.problem or "breaks off" in log.problem)
    frames = log.topic("/sensor")
    # everything flushed before the kill is still there
    assert len(frames) >= seen_before_kill
    # a try the kill cut short has no recorded end; tries that ended before it
    # (a loaded machine's real-time link may end one early) match their record
    checks = check_episodes(log)
    assert checks and all(c.matches is not False for c in checks)
    code = main(["replay", str(path)])
    assert code == 0


def test_bad_logs_get_clear_errors(tmp_path, capsys):
    text = tmp_path / "notes.mcap"
    text.write_text("not a log")
    other = tmp_path / "other.mcap"
    with open(other, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="someone-else 1.0")
        w.finish()
    for path, message in (
        (text, "not an MCAP file"),
        (other, "written by 'someone-else 1.0', not by hil"),
        (tmp_path / "none.mcap", "no such log file"),
    ):
        with pytest.raises(LogError, match=message):
            read_log(path)
        assert main(["replay", str(path)]) == 2
        assert message in capsys.readouterr().err


def test_a_truncated_log_reads_what_it_can(capsys, tmp_path):
    _, doc = run_eval(capsys)
    data = Path(doc["log"]).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    log = read_log(cut)
    assert not log.complete and log.problem
    assert 0 < len(log.topic("/sensor")) < len(read_log(doc["log"]).topic("/sensor"))


def _flip_bytes_in_chunk(path: Path, index: int, out: Path) -> None:
    """A bad sector: two bytes flipped in the middle of one chunk's compressed data."""
    data = bytearray(path.read_bytes())
    with open(path, "rb") as f:
        chunk = make_reader(f).get_summary().chunk_indexes[index]
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[middle] ^= 0xFF
    data[middle + 1] ^= 0x55
    out.write_bytes(data)


def test_a_damaged_chunk_costs_that_chunk_and_no_more(capsys, p_log, tmp_path):
    whole = read_log(p_log)
    with open(p_log, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) >= 3  # a chunk at least each episode end
    damaged = tmp_path / "damaged.mcap"
    _flip_bytes_in_chunk(p_log, 1, damaged)
    log = read_log(damaged)
    assert log.complete and "1 damaged chunk skipped" in log.problem
    a, b = chunks[1].message_start_time, chunks[1].message_end_time
    kept = sum(len(v) for v in log.messages.values())
    total = sum(len(v) for v in whole.messages.values())
    in_span = sum(a <= t <= b for v in whole.messages.values() for t, _ in v)
    assert total - in_span <= kept < total  # what lay in that chunk's time span, no more
    # the chunks after the damaged one are read: the last episode's end is there
    assert log.topic("/episode")[-1] == whole.topic("/episode")[-1]
    assert log.lost == [(chunks[1].message_start_time, chunks[1].message_end_time)]
    cut = tmp_path / "damaged-and-cut.mcap"  # no summary: read record by record
    cut.write_bytes(damaged.read_bytes()[: chunks[-1].chunk_start_offset])
    log_cut = read_log(cut)
    assert not log_cut.complete and log_cut.lost == log.lost
    assert "1 damaged chunk skipped" in log_cut.problem and "cut short" in log_cut.problem
    assert log_cut.topic("/episode")[:4] == log.topic("/episode")[:4]
    assert main(["replay", str(damaged)]) == 0
    out = capsys.readouterr().out
    assert "DAMAGED: 1 damaged chunk skipped" in out and "DIFFERS" not in out
    assert main(["export", str(damaged), "--out", str(tmp_path / "d.npz")]) == 0
    assert "note: " in capsys.readouterr().out


def test_an_episode_that_lost_frames_to_a_damaged_chunk_is_not_replayed_as_whole(p_log):
    log = read_log(p_log)
    frames = log.messages["/sensor"]
    second = [t for t, f in frames if f["episode"] == 2]
    a, b = second[100], second[200]  # a chunk's worth from the middle of episode 2
    for topic, items in log.messages.items():
        log.messages[topic] = [(t, p) for t, p in items if not a <= t <= b]
    log.lost = [(a, b)]
    checks = {c.episode: c for c in check_episodes(log)}
    assert checks[2].damaged and checks[2].matches is None
    assert all(c.matches for n, c in checks.items() if n != 2)
    t = from_logs([log])
    assert len(t.episode_source) == 5 and not any(s.endswith("/2") for s in t.episode_source)


def _rewritten(log, path: Path, edit) -> Path:
    """`log` written again as hil would, with `edit(topic, payload)` applied."""
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="", library=log.library)
        schema = w.register_schema("any", "jsonschema", b"{}")
        for topic, items in log.messages.items():
            channel = w.register_channel(topic, "json", schema)
            for t, payload in items:
                w.add_message(channel, t, json.dumps(edit(topic, payload)).encode(), t)
        for name, values in log.metadata.items():
            w.add_metadata(name, values)
        w.finish()
    return path


def test_a_log_edited_out_of_shape_or_cut_before_its_rules_is_named(capsys, p_log, tmp_path):
    log = read_log(p_log)

    def no_episode_field(topic, payload):
        return (
            {k: v for k, v in payload.items() if k != "episode"} if topic == "/sensor" else payload
        )

    edited = _rewritten(log, tmp_path / "edited.mcap", no_episode_field)
    assert len(read_log(edited).topic("/sensor")) == len(log.topic("/sensor"))
    for argv in (
        ["replay", str(edited)],
        ["export", str(edited), "--out", str(tmp_path / "x.npz")],
        ["retrain", str(edited), "--controller", "sa-miso", "--out", str(tmp_path / "y.npz")],
        ["tui", "--replay", str(edited)],
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert (
            f"{edited}: its messages are not in the shape hil writes (KeyError: 'episode')" in err
        )
    early = tmp_path / "early.mcap"
    early.write_bytes(p_log.read_bytes()[:100])
    assert main(["replay", str(early)]) == 2
    assert (
        "cut short before its run's rules were recorded: nothing to replay"
        in capsys.readouterr().err
    )


def test_log_options(capsys, tmp_path):
    target = tmp_path / "mine.mcap"
    code, doc = run_eval(capsys, "--log", str(target))
    assert code == 0 and doc["log"] == str(target) and target.exists()
    assert main(["eval", "--tries", "1", "--log", str(target)]) == 2
    assert "exists; logs are never overwritten" in capsys.readouterr().err
    code, doc = run_eval(capsys, "--no-log")
    assert doc["log"] is None and not Path("runs").exists()


@pytest.mark.parametrize("transport", ["pty", "can"])
def test_replay_wire_re_decodes_the_raw_bytes(capsys, profile, transport):
    from devices.robots.can_emulator import CanEmulator
    from devices.robots.endpoint import Faults

    robot = RobotEndpoint(
        SimDevice(profile, resolve_track("paper-train")),
        faults=Faults(duplicate=0.02, drop=0.01, seed=1),
    )
    emu = (
        Emulator(robot, "pty") if transport == "pty" else CanEmulator(robot, "virtual", "wire-test")
    )
    name = emu.start()
    try:
        _, doc = run_eval(capsys, "--device", name)
    finally:
        emu.stop()
    assert main(["replay", doc["log"], "--wire", "--json"]) == 0
    w = json.loads(capsys.readouterr().out)
    assert w["matches"] and w["sensor_frames_on_wire"] >= w["sensor_frames_logged"]
    assert w["commands_on_wire"] >= w["commands_logged"]  # resends repeat commands
    assert main(["replay", doc["log"]]) == 0
    assert "matches" in capsys.readouterr().out


def test_replay_wire_needs_a_wire(capsys):
    _, doc = run_eval(capsys)
    assert main(["replay", doc["log"], "--wire"]) == 2
    assert "no raw traffic in this log" in capsys.readouterr().err


@pytest.fixture
def p_log(capsys, tmp_path):
    path = tmp_path / "p.mcap"
    # P at full base duty, whose commands lie on the learners' action grids
    assert (
        main(
            [
                "eval",
                "--controller",
                "p",
                "--base",
                "1",
                "--kp",
                "3",
                "--track",
                "paper-train",
                "--tries",
                "6",
                "--robot",
                "paper",
                "--log",
                str(path),
                "--json",
            ]
        )
        == 0
    )
    capsys.readouterr()
    return path


@pytest.mark.parametrize("controller", ["sa-miso", "sa-mimo"])
def test_an_agent_retrained_from_a_p_controllers_log_completes_the_track(
    capsys, p_log, tmp_path, controller
):
    out = tmp_path / f"{controller}.npz"
    assert (
        main(["retrain", str(p_log), "--controller", controller, "--out", str(out), "--json"]) == 0
    )
    doc = json.loads(capsys.readouterr().out)
    steps = [e["steps"] for e in read_log(p_log).topic("/episode") if e["event"] == "end"]
    assert doc["transitions"] == sum(steps) and doc["episodes"] == 6
    assert (
        main(
            [
                "eval",
                "--controller",
                str(out),
                "--track",
                "paper-train",
                "--json",
                "--no-log",
                "--robot",
                "paper",
            ]
        )
        == 0
    )
    tries = json.loads(capsys.readouterr().out)["tries"]
    assert all(t["end"] == "complete" for t in tries)


def test_transitions_carry_the_recomputed_rewards(p_log):
    log = read_log(p_log)
    t = from_logs([log])
    ends = [e for e in log.topic("/episode") if e["event"] == "end"]
    for i, e in enumerate(ends):
        mine = t.episode == i
        assert t.rewards[mine].sum() == pytest.approx(e["total_reward"], rel=1e-12)
        assert mine.sum() == e["steps"]
    assert t.terminations.sum() == 6 and not t.truncations.any()  # six complete laps
    first = ends[0]["steps"]
    assert np.array_equal(t.observations[1:first], t.next_observations[: first - 1])


def test_export_writes_the_offline_rl_layout(capsys, p_log, tmp_path):
    out = tmp_path / "data.npz"
    assert main(["export", str(p_log), "--out", str(out), "--json"]) == 0
    steps = [e["steps"] for e in read_log(p_log).topic("/episode") if e["event"] == "end"]
    n = sum(steps)
    with np.load(out, allow_pickle=False) as z:
        assert z["observations"].shape == (n, 36) and z["actions"].shape == (n, 2)
        assert z["rewards"].shape == z["terminations"].shape == z["truncations"].shape == (n,)
        assert z["episode_lengths"].tolist() == steps
        assert str(z["format"]) == "hil-transitions"
    assert main(["export", str(p_log), "--out", str(out)]) == 2  # no silent overwrite
    assert "exists" in capsys.readouterr().err
    assert main(["export", str(p_log), str(p_log), "--out", str(tmp_path / "twice.npz")]) == 2
    assert f"{p_log}: given twice; its episodes would count twice" in capsys.readouterr().err


def test_training_records_every_episode_and_the_agents(capsys, tmp_path):
    log_path = tmp_path / "train.mcap"
    assert (
        main(
            [
                "train",
                "--controller",
                "eps-miso",
                "--seeds",
                "2",
                "--episodes",
                "40",
                "--out",
                str(tmp_path / "a.npz"),
                "--log",
                str(log_path),
                "--json",
            ]
        )
        == 0
    )
    doc = json.loads(capsys.readouterr().out)
    assert [a["episodes"] for a in doc["agents"]] == [40, 40]
    log = read_log(log_path)
    events = [e for e in log.topic("/episode") if e["event"] == "end"]
    assert len(events) == 80 and {e["run"] for e in events} == {1, 2}
    assert sorted(log.attachments) == ["a-s0.npz", "a-s1.npz"]
    first = [e for e in events if e["run"] == 1]
    curve = (tmp_path / "a-s0.csv").read_text().splitlines()[1:]
    assert [round(e["score"], 4) for e in first] == [float(r.split(",")[1]) for r in curve]
    assert main(["replay", str(log_path)]) == 0
    out = capsys.readouterr().out
    # each agent's best episode was kept frame by frame; the other 78 are events only
    assert "78 episodes recorded as events only" in out and out.count("matches") == 2


def test_a_q_agents_telemetry_is_logged(capsys, p_log, tmp_path):
    agent = tmp_path / "q.npz"
    assert main(["retrain", str(p_log), "--controller", "sa-mimo", "--out", str(agent)]) == 0
    capsys.readouterr()
    code, doc = run_eval(capsys, "--controller", str(agent), "--tries", "1")
    assert code == 0
    log = read_log(doc["log"])
    tel = log.topic("/telemetry")
    assert all(
        t["state"] is not None and len(t["action"]) == 2 and t["explored"] is False for t in tel
    )
    assert agent.name in log.attachments
    from hil.learning.agent_file import load_agent

    q = load_agent(agent).q
    t = tel[10]
    assert t["q_value"] == pytest.approx(
        (q[0, t["state"], t["action"][0]] + q[1, t["state"], t["action"][1]]) / 2
    )


def test_the_emulator_records_its_side_of_the_wire(tmp_path, capsys):
    path = tmp_path / "emu.mcap"
    emu = subprocess.Popen(
        [sys.executable, "-m", "hil", "emulate", "--track", "paper-train", "--log", str(path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        device = emu.stdout.readline().strip()
        assert (
            main(
                [
                    "eval",
                    "--device",
                    device,
                    "--track",
                    "paper-train",
                    "--tries",
                    "2",
                    "--no-log",
                    "--json",
                ]
            )
            == 0
        )
        tries = json.loads(capsys.readouterr().out)["tries"]
    finally:
        emu.send_signal(signal.SIGTERM)
        emu.wait(timeout=10)
    log = read_log(path)
    assert log.complete and log.metadata["run"]["perspective"] == "robot"
    sent = b"".join(
        base64.b64decode(w["data_b64"]) for w in log.topic("/wire") if w["direction"] == "tx"
    )
    frames = [x for x in Deframer().feed(sent) if isinstance(x, m.Sensor)]
    assert len(frames) >= sum(t["steps"] + 1 for t in tries)
    assert "robot_report" in log.metadata


def test_the_default_keeps_about_twenty_episodes_frame_by_frame_however_long_the_run():
    rule = training_run.log_frames_rule
    assert rule("auto", 2000) == (100, True)  # every 100th, as before, up to 2000
    assert rule("auto", 200) == (100, True)
    assert rule("auto", 100_000) == (5000, True)  # 20 samples, not 1000 (some 100 MB)
    assert rule("auto", 100_001) == (5001, True)
    every, _ = rule("auto", 1_000_000)
    assert 1_000_000 // every == 20
    assert rule("every:7", 100_000) == (7, True) and rule("none", 10) == (0, False)


def test_sampled_training_episodes_are_logged_frame_by_frame(capsys, tmp_path):
    log_path = tmp_path / "t.mcap"
    assert (
        main(
            [
                "train",
                "--controller",
                "sa-miso",
                "--episodes",
                "60",
                "--log-frames",
                "every:20",
                "--out",
                str(tmp_path / "a.npz"),
                "--log",
                str(log_path),
                "--json",
            ]
        )
        == 0
    )
    capsys.readouterr()
    log = read_log(log_path)
    checks = check_episodes(log)
    kept = sorted(c.episode for c in checks)
    assert {20, 40, 60} <= set(kept) and len(kept) <= 4  # and the best, if another
    assert all(c.matches for c in checks)  # replayed from frames alone
    assert (
        main(
            [
                "train",
                "--controller",
                "sa-miso",
                "--episodes",
                "5",
                "--log-frames",
                "most",
                "--out",
                str(tmp_path / "b.npz"),
            ]
        )
        == 2
    )
    assert "--log-frames most: expected auto, all, every:N" in capsys.readouterr().err


def test_the_recorder_flushes_within_a_second(tmp_path):
    from logs.recorder import FLUSH_EVERY_S, Recorder

    path = tmp_path / "r.mcap"
    rec = Recorder(path)
    rec.write(
        "/log",
        {
            "timestamp": {"sec": 0, "nsec": 0},
            "level": 2,
            "message": "one",
            "name": "t",
            "file": "",
            "line": 0,
        },
    )
    time.sleep(FLUSH_EVERY_S + 0.1)
    rec.write(
        "/log",
        {
            "timestamp": {"sec": 0, "nsec": 0},
            "level": 2,
            "message": "two",
            "name": "t",
            "file": "",
            "line": 0,
        },
    )
    # not closed: what a killed process leaves behind, on disk within the promised second
    # (the hand-over happened at the second write; the wait is for the recorder process)
    assert eventually(lambda: len(read_log(path).topic("/log")) == 2)
    log = read_log(path)
    assert not log.complete and [x["message"] for x in log.topic("/log")] == ["one", "two"]
    rec.close()
    assert read_log(path).complete


def test_a_ctrl_c_as_training_returns_from_its_loop_keeps_those_episodes_in_the_log(
    capsys, tmp_path, monkeypatch
):
    """Ctrl-C is seen when the compiled loop returns: the episodes it just
    trained are in the agent, and must be in the log too."""
    import hil.learning.trainer as trainer_module

    real = trainer_module._train_until

    def interrupted_once_past_100_episodes(*args):
        real(*args)
        agents = args[8]  # after the world (5 parts) and the judging (3)
        if agents.episode.min() >= 100:
            raise KeyboardInterrupt

    monkeypatch.setattr(trainer_module, "_train_until", interrupted_once_past_100_episodes)
    log_path, out = tmp_path / "t.mcap", tmp_path / "a.npz"
    assert (
        main(
            [
                "train",
                "--controller",
                "eps-miso",
                "--episodes",
                "2000",
                "--log",
                str(log_path),
                "--log-frames",
                "none",
                "--out",
                str(out),
            ]
        )
        == 130
    )
    err = capsys.readouterr().err  # stderr: after --json's document, stdout stays JSON
    assert "hil train: interrupted; saving the agent, the curve, the figures and the log (" in err
    assert "interrupted; the agents trained so far were saved" in err
    trained = len(out.with_suffix(".csv").read_text().splitlines()) - 1
    assert 100 <= trained < 2000
    log = read_log(log_path)
    assert log.complete
    ends = [e["episode"] for e in log.topic("/episode") if e["event"] == "end"]
    assert ends == list(range(1, trained + 1))
