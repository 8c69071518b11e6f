"""Damaged logs (issue 28): real logs written by the bench, a byte flipped in
a chunk or the file cut short, read back; what each chunk held is taken from
the mcap library (tests/damaged_logs.py), not from the bench's reader."""

import json
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import eventually
from damaged_logs import flip_in_chunk, log_facts, one_message_a_chunk, session_p_log
from mcap.writer import Writer

from hil.cli import main
from hil.offline.replay import EpisodeReader, check_episode
from hil.train.on_device import TryAborted
from logs.reader import LogStream, read_log


@pytest.fixture(scope="session")
def p_facts(tmp_path_factory):
    return session_p_log(tmp_path_factory)


def replayed(path: Path):
    """The replay's checks by episode, and the episodes it names as lost."""
    reader = EpisodeReader(LogStream(path))
    checks = {(c.run, c.episode): c for c in (check_episode(ep) for ep in reader)}
    return checks, {(e.run, e.episode): e for e in reader.lost}, reader


def test_an_episode_a_damaged_chunk_took_whole_is_named_with_its_span(p_facts, tmp_path, capsys):
    i, key = p_facts.whole()  # an episode's start, frames and end: one chunk
    damaged = flip_in_chunk(p_facts, i, tmp_path / "d.mcap")
    line = f"episode {key[1]}: lost (chunk at {p_facts.span(i)} damaged)"
    assert main(["replay", str(damaged)]) == 0
    out = capsys.readouterr().out
    assert f"lost to damage:\n  {line}\n" in out
    assert out.count("matches") == 5 and "DIFFERS" not in out
    assert main(["replay", str(damaged), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [(e["run"], e["episode"], e["what"]) for e in doc["lost_episodes"]] == [(*key, "lost")]
    assert doc["lost_episodes"][0]["chunks"][0]["start_ns"] == p_facts.chunks[i].start_ns
    assert main(["export", str(damaged), "--out", str(tmp_path / "d.npz")]) == 0
    out = capsys.readouterr().out
    assert "5 episodes" in out and f"    {line}; left out" in out
    assert (
        main(
            [
                "retrain",
                str(damaged),
                "--controller",
                "sa-miso",
                "--sweeps",
                "1",
                "--out",
                str(tmp_path / "r.npz"),
                "--json",
            ]
        )
        == 0
    )
    doc = json.loads(capsys.readouterr().out)
    assert doc["episodes"] == 5 and doc["logs"][0]["lost"] == [line]


def test_every_chunk_damaged_in_turn_costs_exactly_its_episodes(p_facts, tmp_path):
    """Whichever chunk is damaged (an episode's start event, its frames, its
    end event, the last episode), every episode with nothing in that chunk is
    recovered and matches its record, and every one with something in it is
    named, with that chunk's span."""
    for i, chunk in enumerate(p_facts.chunks):
        checks, lost, reader = replayed(flip_in_chunk(p_facts, i, tmp_path / f"d{i}.mcap"))
        for key in p_facts.episodes - chunk.episodes:
            assert checks[key].matches and key not in lost, (i, key)
        for key in chunk.episodes:
            assert key in lost, (i, key, reader.damage())
            assert [(c.start_ns, c.end_ns) for c in lost[key].chunks] == [
                (chunk.start_ns, chunk.end_ns)
            ]
            assert checks.get(key) is None or checks[key].matches is None
        # a chunk with none of an episode's events, frames or commands (its /tf, say)
        assert [(c.start_ns, c.end_ns) for c in reader.unexplained] == (
            [] if chunk.episodes else [(chunk.start_ns, chunk.end_ns)]
        )


def test_a_damaged_log_cut_short_names_the_lost_episode_without_an_index(p_facts, tmp_path):
    i, key = p_facts.whole()
    damaged = flip_in_chunk(p_facts, i, tmp_path / "d.mcap")
    last = p_facts.chunks[-1]
    assert i < len(p_facts.chunks) - 1 and (1, 6) in last.episodes
    cut = tmp_path / "cut.mcap"  # no summary: read record by record
    cut.write_bytes(damaged.read_bytes()[: last.start_offset])
    checks, lost, reader = replayed(cut)
    assert not reader.source.complete
    assert list(lost) == [key] and lost[key].what == "lost"
    assert reader.damage() == [f"episode {key[1]}: lost (chunk at {p_facts.span(i)} damaged)"]
    before_the_cut = set().union(*(c.episodes for c in p_facts.chunks[:-1])) - last.episodes
    assert before_the_cut - {key} and all(checks[k].matches for k in before_the_cut - {key})


def test_an_episode_whose_frames_alone_were_lost_is_named(p_facts, tmp_path):
    small = log_facts(one_message_a_chunk(p_facts.path, tmp_path / "small.mcap"))
    key = (1, 3)
    frames = small.holding(key, "frames")
    assert len(frames) > 400 and not set(frames) & set(small.holding(key, "start"))
    checks, lost, reader = replayed(flip_in_chunk(small, frames, tmp_path / "d.mcap"))
    assert key not in checks and lost[key].what == "its frames lost"
    assert reader.damage()[0].startswith(
        f"episode 3: its frames lost (chunks at {small.span(frames[0])}, "
    )
    assert all(checks[k].matches for k in small.episodes - {key})
    some = frames[100:200]  # a stretch from its middle
    checks, lost, reader = replayed(flip_in_chunk(small, some, tmp_path / "d2.mcap"))
    assert checks[key].damaged and checks[key].matches is None
    assert lost[key].what == "some of its frames lost" and len(lost[key].chunks) == len(some)


def test_a_chunk_that_declares_gigabytes_is_skipped_before_anything_is_allocated(
    p_facts, tmp_path, monkeypatch
):
    """A damaged chunk header and zstd frame that both declare 4 GB: refused
    by the declared size, zstd is never asked to decompress it."""
    import struct

    import logs.chunks

    i, key = p_facts.whole()
    data = bytearray(p_facts.path.read_bytes())
    at = p_facts.chunks[i].start_offset + 9  # past the chunk record's opcode and length
    struct.pack_into("<Q", data, at + 16, 4 << 30)  # after its start and end times
    zstd = at + 8 + 8 + 8 + 4 + 4 + len("zstd") + 8
    assert data[zstd : zstd + 4] == bytes.fromhex("28b52ffd")  # the zstd frame's magic
    struct.pack_into("<I", data, zstd + 5, (4 << 30) - 1)  # its content size
    damaged = tmp_path / "big.mcap"
    damaged.write_bytes(data)
    real = logs.chunks._zstd

    class Watched:
        def decompress(self, records, max_output_size):
            assert max_output_size <= logs.chunks.MAX_CHUNK_BYTES, "asked to allocate 4 GB"
            return real.decompress(records, max_output_size=max_output_size)

    monkeypatch.setattr(logs.chunks, "_zstd", Watched())
    checks, lost, reader = replayed(damaged)
    assert list(lost) == [key] and all(c.matches for c in checks.values())


def test_the_first_episode_lost_whole_is_named_without_an_index(p_facts, tmp_path):
    """A run's episodes are numbered from 1: with the first one's chunks all
    damaged and the file cut short (no message index to count its events),
    the number missing before the first episode read names it."""
    small = log_facts(one_message_a_chunk(p_facts.path, tmp_path / "small.mcap"))
    first = [i for i, c in enumerate(small.chunks) if (1, 1) in c.episodes]
    damaged = flip_in_chunk(small, first, tmp_path / "d.mcap")
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(damaged.read_bytes()[: small.chunks[-1].start_offset])
    checks, lost, reader = replayed(cut)
    assert not reader.source.complete and list(lost) == [(1, 1)] and lost[(1, 1)].what == "lost"
    assert all(checks[(1, n)].matches for n in (2, 3, 4, 5))


def _another_programs_log(path: Path) -> Path:
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="someone-else 1.0")
        w.finish()
    return path


@pytest.fixture
def folder(p_facts, tmp_path):
    """A folder of two good logs, one damaged, one not MCAP, one another program's."""
    runs = tmp_path / "runs"
    runs.mkdir()
    shutil.copy(p_facts.path, runs / "a-good.mcap")
    shutil.copy(p_facts.path, runs / "b-good.mcap")
    flip_in_chunk(p_facts, p_facts.whole()[0], runs / "c-damaged.mcap")
    (runs / "d-notes.mcap").write_text("not a log")
    _another_programs_log(runs / "e-other.mcap")
    return runs


@pytest.mark.parametrize(
    "command",
    [
        ["export", "--out", "x.npz"],
        ["retrain", "--controller", "sa-miso", "--sweeps", "1", "--out", "x.npz"],
    ],
)
def test_a_folder_with_bad_logs_uses_the_good_ones_and_names_each_bad_one(
    folder, command, capsys, p_facts
):
    steps = {
        e["episode"]: e["steps"]
        for e in read_log(folder / "a-good.mcap").topic("/episode")
        if e["event"] == "end"
    }
    assert main([command[0], str(folder), *command[1:], "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    logs = {Path(s["log"]).name: s for s in doc["logs"]}
    # the good logs' laps, and the damaged log's but the one it lost
    lost = p_facts.whole()[1][1]
    assert doc["transitions"] == 3 * sum(steps.values()) - steps[lost]
    assert [logs[n]["episodes"] for n in ("a-good.mcap", "b-good.mcap", "c-damaged.mcap")] == [
        6,
        6,
        5,
    ]
    assert logs["c-damaged.mcap"]["lost"][0].startswith(f"episode {lost}: lost (chunk at")
    assert "not an MCAP file" in logs["d-notes.mcap"]["bad"]
    assert "written by 'someone-else 1.0', not by hil" in logs["e-other.mcap"]["bad"]
    assert not any(logs[n]["bad"] for n in ("a-good.mcap", "b-good.mcap", "c-damaged.mcap"))
    assert main([command[0], str(folder), *command[1:], "--force"]) == 1
    out = capsys.readouterr().out
    assert out.count("NOT USED: ") == 2 and "2 of 5 logs could not be used" in out
    # --strict: refused at the first bad one, as one line
    assert main([command[0], str(folder), *command[1:], "--force", "--strict"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].endswith(
        "d-notes.mcap: not an MCAP file (it does not start with the MCAP magic bytes)"
    )


def test_replay_of_a_folder_replays_each_log_and_names_each_bad_one(folder, p_facts, capsys):
    lost = p_facts.whole()[1][1]
    assert main(["replay", str(folder)]) == 1
    out = capsys.readouterr().out
    assert out.count("matches") == 6 + 6 + 5 and "DIFFERS" not in out
    assert f"  episode {lost}: lost (chunk at" in out
    assert "NOT USED: " + str(folder / "d-notes.mcap") + ": not an MCAP file" in out
    assert "NOT USED: " + str(folder / "e-other.mcap") + ": an MCAP file written by" in out
    assert out.rstrip().endswith(
        "hil replay: 5 logs: 3 replayed, 2 could not be read (named above; --strict refuses them)"
    )
    assert main(["replay", str(folder), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert [Path(d["log"]).name for d in doc["logs"]] == [
        "a-good.mcap",
        "b-good.mcap",
        "c-damaged.mcap",
    ]
    assert all(d["all_match"] for d in doc["logs"]) and len(doc["logs"][2]["lost_episodes"]) == 1
    assert sorted(Path(p).name for p in doc["bad_logs"]) == ["d-notes.mcap", "e-other.mcap"]
    assert main(["replay", str(folder), "--strict"]) == 2
    assert "d-notes.mcap: not an MCAP file" in capsys.readouterr().err
    good = [str(folder / "a-good.mcap"), str(folder / "b-good.mcap")]
    assert main(["replay", *good]) == 0
    assert capsys.readouterr().out.rstrip().endswith("hil replay: 2 logs: 2 replayed")


def test_a_folder_of_bad_logs_alone_is_refused_naming_each(folder, capsys):
    for good in ("a-good.mcap", "b-good.mcap", "c-damaged.mcap"):
        (folder / good).unlink()
    assert main(["export", str(folder), "--out", "x.npz"]) == 2
    err = capsys.readouterr().err
    assert "no transitions" in err and "d-notes.mcap" in err and "e-other.mcap" in err


def _trained_with_a_stop(path: Path, stop: BaseException, at_try: int, episodes: int) -> Path:
    """`hil train --device`'s loop (begin_training, train_on_device) on the
    simulator with its log, stopped at frame 20 of try `at_try` the way a
    person stops it: Ctrl-C raises KeyboardInterrupt in the loop, the TUI's
    stop and e-stop raise TryAborted from its frame hook."""
    from devices.world.profiles import resolve_profile
    from devices.world.sim_device import SimDevice
    from devices.world.tracks import resolve_track
    from hil.learning.encoding import StateEncoder
    from hil.learning.learners import learner
    from hil.run_log import RunLog
    from hil.train.on_device import begin_training, train_on_device
    from logs.recorder import Recorder

    profile, track = resolve_profile("paper-real"), resolve_track("paper-train")
    recorder = Recorder(path)
    run_log = RunLog(recorder)
    device = SimDevice(profile, track)
    stopped = []

    def person(frame, command, state, reward, telemetry):
        if run_log.episode == at_try and frame.seq == 20 and not stopped:
            stopped.append(frame.seq)
            raise stop

    with device:
        training = begin_training(
            device,
            "sim",
            profile,
            track,
            learner("eps-miso"),
            StateEncoder.for_profile(profile),
            3,
            episodes,
            None,
            run_log=run_log,
        )
        train_on_device(training, lambda: None, run_log, on_frame=person)
    recorder.close()
    assert stopped
    return path


@pytest.mark.parametrize(
    "stop, detail, tries",
    [(KeyboardInterrupt(), "Ctrl-C", 3), (TryAborted(), "stopped by a person", 5)],
)
def test_a_try_a_person_stopped_in_training_on_a_device_replays_as_aborted(
    tmp_path, capsys, stop, detail, tries
):
    log = _trained_with_a_stop(tmp_path / "run.mcap", stop, 3, 4)
    ends = [e for e in read_log(log).topic("/episode") if e["event"] == "end"]
    assert len(ends) == tries and ends[2]["end"] == "aborted" and ends[2]["detail"] == detail
    assert main(["replay", str(log)]) == 0
    out = capsys.readouterr().out
    assert f"aborted    aborted ({detail}): not compared" in out
    assert out.count("matches") == tries - 1 and "DIFFERS" not in out


@pytest.fixture(scope="module")
def stopped_eval(tmp_path_factory) -> Path:
    """`hil eval` on a robot on its own clock (the emulator on a pty, in real
    time), SIGTERM'd in its second try: a log on the wall clock, its chunks
    the recorder's hand-overs (at least every 0.5 s), closed whole."""
    folder = tmp_path_factory.mktemp("stopped-eval")
    log = folder / "eval.mcap"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hil",
            "eval",
            "--device",
            "emulator:realtime",
            "--tries",
            "2",
            "--track",
            "paper-train",
            "--log",
            str(log),
        ],
        cwd=folder,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )

    def in_the_second_try():  # a lap takes 8.6 s; the log is handed over every 0.5 s
        if not log.exists() or log.stat().st_size == 0:
            return False
        frames = read_log(log).topic("/sensor")
        return sum(f["episode"] == 2 for f in frames) >= 50

    try:
        assert eventually(in_the_second_try, timeout_s=300, every_s=0.1)
    finally:
        proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 130
    return log


def test_an_eval_stopped_mid_try_replays_its_last_try_as_aborted(stopped_eval, capsys):
    assert read_log(stopped_eval).complete
    assert main(["replay", str(stopped_eval)]) == 0
    out = capsys.readouterr().out
    assert "  1   1   1 " in out and "matches" in out
    assert "aborted    aborted (no end recorded: the run was stopped in it): not compared" in out
    assert "log breaks off first" not in out and "DIFFERS" not in out


def test_replay_wire_leaves_out_each_damaged_chunk_and_says_so(stopped_eval, tmp_path, capsys):
    """A frame's bytes and the frame can lie in neighbouring chunks: a damaged
    chunk, any one, gives no false mismatch, and its span is said."""
    facts = log_facts(stopped_eval)
    assert len(facts.chunks) >= 10
    for i in range(len(facts.chunks)):
        damaged = flip_in_chunk(facts, i, tmp_path / f"w{i}.mcap")
        assert main(["replay", "--wire", str(damaged)]) == 0, capsys.readouterr().out
        out = capsys.readouterr().out
        assert f"DAMAGED: 1 damaged chunk left out (at {facts.span(i)} of the log)" in out
        assert "agree with the decoded channels outside the damaged chunks" in out
    assert main(["replay", "--wire", str(stopped_eval)]) == 0
    assert "DAMAGED" not in capsys.readouterr().out
