"""Logs read episode by episode (issue 17): the streamed reading gives what
reading the whole log gives, whatever the order of its events and frames in
the file, in memory that does not grow with the log."""

import io
import json
import tracemalloc

import numpy as np
import pytest
from mcap.writer import CompressionType, Writer
from replayed_logs import check_episodes, replay_episodes
from rich.console import Console

from hil.cli import main
from hil.offline.npz_columns import NpzColumns
from hil.offline.replay import EpisodeReader, check_episode
from hil.progress import MB, ReadingProgress
from logs.reader import LogStream, read_log
from tui.playback import Timeline, moments


@pytest.fixture(scope="module")
def eval_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("eval") / "eval.mcap"
    assert (
        main(["eval", "--track", "paper-train", "--tries", "3", "--log", str(path), "--json"]) == 0
    )
    return path


def train_log(folder, episodes: int, frames: str = "every:10", name: str = "train"):
    path = folder / f"{name}.mcap"
    # the paper's settings: the episodes these tests name (the best is episode 2) are theirs
    assert (
        main(
            [
                "train",
                "--controller",
                "sa-mimo",
                "--paper-defaults",
                "--episodes",
                str(episodes),
                "--track",
                "paper-train",
                "--log",
                str(path),
                "--log-frames",
                frames,
                "--out",
                str(folder / f"{name}.npz"),
                "--json",
            ]
        )
        == 0
    )
    return path


def rewritten(log, out, order, chunk_size=4096):
    """The log's messages written again in the order `order` gives them (a
    list of (topic, t_ns, payload)), in small chunks: another writer's order."""
    messages = [(topic, t, p) for topic, pairs in log.messages.items() for t, p in pairs]
    with open(out, "wb") as f:
        w = Writer(f, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        w.start(profile="", library="hil test")
        schema = w.register_schema("x", "jsonschema", b"{}")
        channels = {t: w.register_channel(t, "json", schema) for t in log.messages}
        for name, values in log.metadata.items():
            w.add_metadata(name, values)
        for topic, t, p in order(messages):
            w.add_message(channels[topic], t, json.dumps(p).encode(), t)
        w.finish()
    return out


def key(p):
    return p["run"], p["episode"]


def events_first(messages):
    """Each episode's events before its frames (hil before this version)."""
    events = [m for m in messages if m[0] == "/episode"]
    rest = [m for m in messages if m[0] != "/episode"]
    out = [m for m in rest if "run" not in m[2]]
    for e in sorted({key(m[2]) for m in events}):
        out += [m for m in events if key(m[2]) == e]
        out += [m for m in rest if "run" in m[2] and key(m[2]) == e]
    return out


def ends_at_the_end(messages):
    """Every end event after every frame (training writes events in blocks)."""
    ends = [m for m in messages if m[0] == "/episode" and m[2]["event"] == "end"]
    return [m for m in messages if m not in ends] + ends


def summary(checks):
    return [(c.run, c.episode, c.frames, c.segments, c.score, c.end, c.matches) for c in checks]


@pytest.mark.parametrize("order", [events_first, ends_at_the_end])
def test_any_order_of_events_and_frames_gives_the_same_episodes(eval_log, tmp_path, order):
    log = read_log(eval_log)
    whole = summary(check_episodes(log))
    assert len(whole) == 3 and all(c[-1] for c in whole)
    other = rewritten(log, tmp_path / "other.mcap", order)
    assert sorted(summary(check_episodes(LogStream(other)))) == sorted(whole)


def test_the_best_episode_logged_after_every_event_keeps_its_recorded_end(tmp_path, monkeypatch):
    # every 7th episode sampled (7, 14, 21, 28) and the best logged after all 30
    # episodes' events, unless the best was a sample. Which one is best depends on
    # the physics and the learner, not on the logging; no episode up to 30 is a
    # multiple of both 7 and 9, so one of the two samplings leaves it to log last.
    for every in (7, 9):
        path = train_log(tmp_path, 30, f"every:{every}", f"every{every}")
        starts = [
            (e["episode"], e["detail"])
            for e in read_log(path).topic("/episode")
            if e["event"] == "start"
        ]
        if starts[-1][1] == "best":
            break
    assert starts[-1][1] == "best" and len(starts) > 2
    monkeypatch.setattr(EpisodeReader, "WAITING", 2)  # ends let go of long before the best
    reader = EpisodeReader(LogStream(path), keep_events=True)
    checks = {c.episode: c for c in map(check_episode, reader)}
    assert sorted(checks) == sorted(e for e, _ in starts)
    assert all(c.matches for c in checks.values())
    assert reader.events_only.count == 30 - len(starts)
    assert sorted(e["episode"] for e in reader.events_only.all()) == sorted(
        set(range(1, 31)) - set(checks)
    )


def test_streamed_replay_equals_the_whole_log_replay(eval_log):
    whole = replay_episodes(read_log(eval_log))
    streamed = list(EpisodeReader(LogStream(eval_log)))
    assert [e.key for e in streamed] == [e.key for e in whole]
    for a, b in zip(whole, streamed):
        assert np.array_equal(a.judged.reward, b.judged.reward)
        assert a.verdict() == b.verdict()


def peak_bytes(path) -> int:
    tracemalloc.start()
    try:
        for _ in EpisodeReader(LogStream(path)):
            pass
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_memory_does_not_grow_with_the_log(tmp_path):
    small = train_log(tmp_path, 100, "all", "small")
    large = train_log(tmp_path, 400, "all", "large")
    assert large.stat().st_size > 2 * small.stat().st_size
    for _ in EpisodeReader(LogStream(small)):  # compiled kernels loaded before measuring
        pass
    # the whole log in memory would grow 2x and more with the file
    assert peak_bytes(large) < 1.5 * peak_bytes(small)


def test_a_timeline_plays_every_frame_holding_a_few_episodes(eval_log, monkeypatch):
    monkeypatch.setattr(Timeline, "CACHED", 1)
    timeline = Timeline(eval_log)
    expected = [
        m for n, ep in enumerate(replay_episodes(read_log(eval_log)), 1) for m in moments(ep, n)
    ]
    assert len(timeline) == len(expected)
    for i in (0, len(expected) - 1, 1, len(expected) // 2, 3, len(expected) - 2):
        assert timeline[i] == expected[i]  # back and forth between episodes
        assert len(timeline._held) == 1
    with pytest.raises(IndexError):
        timeline[len(expected)]


def test_npz_columns_give_the_arrays_appended(tmp_path):
    rng = np.random.default_rng(1)
    parts = [rng.normal(size=(n, 3)).astype(np.float32) for n in (5, 0, 17, 2)]
    flags = [rng.random(len(p)) > 0.5 for p in parts]
    columns = NpzColumns()
    for p, f in zip(parts, flags):
        columns.append("x", p)
        columns.append("flag", f)
    with open(tmp_path / "a.npz", "wb") as out:
        columns.write(out, {"names": np.array(["a", "bc"])})
    columns.close()
    data = np.load(tmp_path / "a.npz")
    assert np.array_equal(data["x"], np.concatenate(parts)) and data["x"].dtype == np.float32
    assert np.array_equal(data["flag"], np.concatenate(flags))
    assert list(data["names"]) == ["a", "bc"]
    other = NpzColumns()
    other.append("x", np.zeros((1, 3), np.float32))
    with pytest.raises(ValueError, match=r"x: rows of float64 \(3,\), the array is of float32"):
        other.append("x", np.zeros((1, 3)))
    other.close()


def test_a_folder_of_logs_is_read_log_by_log(tmp_path, capsys):
    runs = tmp_path / "runs"
    runs.mkdir()
    a, b = train_log(runs, 20, "all", "a"), train_log(runs, 10, "all", "b")
    capsys.readouterr()
    assert main(["export", str(runs), "--out", str(tmp_path / "folder.npz"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [(x["log"], x["episodes"]) for x in doc["logs"]] == [(str(a), 20), (str(b), 10)]
    assert main(["export", str(a), str(b), "--out", str(tmp_path / "files.npz")]) == 0
    out = capsys.readouterr().out
    assert f"{a}: 20 episodes" in out and f"{b}: 10 episodes" in out
    x, y = np.load(tmp_path / "folder.npz"), np.load(tmp_path / "files.npz")
    assert all(np.array_equal(x[k], y[k]) for k in x.files)
    assert (
        list(x["episode_source"][:1]) == ["a.mcap#1/1"] and x["episode_source"][-1] == "b.mcap#1/10"
    )
    assert (
        main(
            [
                "retrain",
                str(runs),
                str(a),
                "--controller",
                "sa-mimo",
                "--out",
                str(tmp_path / "r.npz"),
            ]
        )
        == 2
    )
    assert "given twice" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["export", str(tmp_path / "empty"), "--out", str(tmp_path / "e.npz")]) == 2
    assert "a folder with no .mcap logs in it" in capsys.readouterr().err


class Piped(io.StringIO):
    def isatty(self):
        return False


def test_reading_progress_says_messages_episodes_and_time_left():
    stream = Piped()
    console = Console(file=stream)  # not a terminal: plain lines
    progress = ReadingProgress(
        int(4 * MB), delay_s=0.0, console=console, every_s=0.0, refresh_s=0.0
    )
    progress.show("a.mcap", int(MB), 12_345, 7)
    progress.next_file(int(2 * MB))
    progress.show("b.mcap", int(MB), 20_000, 9)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 2
    assert "a.mcap" in lines[0] and "1/4 MB (25%)" in lines[0]
    assert "12,345 messages, 7 episodes" in lines[0] and "left" in lines[0]
    assert "MB/s" in lines[0] and "3/4 MB (75%)" in lines[1]
    quiet = Piped()
    ReadingProgress(int(4 * MB), console=Console(file=quiet)).show("a.mcap", int(3 * MB), 1, 1)
    assert quiet.getvalue() == ""  # a read of less than a second says nothing


def test_the_wire_check_is_the_same_in_small_chunks(tmp_path, capsys):
    from hil.offline.wire_check import check_wire

    path = tmp_path / "wire.mcap"
    assert (
        main(
            [
                "eval",
                "--device",
                "mock:ok",
                "--track",
                "paper-train",
                "--tries",
                "2",
                "--log",
                str(path),
                "--json",
            ]
        )
        == 0
    )
    capsys.readouterr()
    whole = read_log(path)
    assert check_wire(whole).matches and check_wire(whole).sensor_frames_logged > 500
    small = rewritten(whole, tmp_path / "small.mcap", list, chunk_size=512)
    assert check_wire(LogStream(small)) == check_wire(whole) == check_wire(LogStream(path))


class Terminal(Piped):
    def isatty(self):
        return True


def test_a_progress_line_fits_an_80_column_terminal_so_it_updates_in_place(monkeypatch):
    import os
    import re

    monkeypatch.delenv("COLUMNS", raising=False)
    columns = [80]
    monkeypatch.setattr("os.get_terminal_size", lambda fd=1: os.terminal_size((columns[0], 24)))
    stream = Terminal()
    console = Console(file=stream)  # a terminal: rich reads its size as it draws
    assert console.is_terminal
    progress = ReadingProgress(int(100 * MB), delay_s=0.0, console=console, refresh_s=0.0)
    progress.show("x" * 150 + ".mcap", int(MB), 1, 1)  # longer than the terminal: cut, not wrapped
    columns[0] = 120
    progress.show("y" * 150 + ".mcap", int(2 * MB), 2, 1)  # a resized terminal is read again
    drawn = stream.getvalue()
    assert "\n" not in drawn  # updated in place
    lines = [
        part
        for part in re.split(r"\r|\x1b\[[0-9;?]*[A-Za-z]", re.sub(r"\x1b\[[0-9;]*m", "", drawn))
        if part.strip()
    ]
    assert [len(line) for line in lines] == [80, 120]  # drawn once each, as wide as the terminal
    assert lines[0].startswith("reading") and "…" in lines[0]
    progress.close()
