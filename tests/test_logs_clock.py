"""Log time: simulated and lockstep runs on the robot's clock, one window per
episode laid end to end after the run's start; real-time runs on the wall
clock; payloads as they were (replay recomputes the scores from them)."""

import math
import time

import numpy as np
import pytest
from log_times import assert_in_log_time_order, episodes_frames
from replayed_logs import check_episodes

from hil.cli import main
from logs.log_clock import GAP_NS, NS, LogClock, episode_times
from logs.reader import read_log

TS_NS = 10_000_000  # the paper robot's Ts, 10 ms


def test_the_simulated_clock_gives_each_episode_a_window_after_the_last():
    clock = LogClock()
    before = time.time_ns()
    clock.use("simulated")
    start = clock.now()
    assert before <= start <= time.time_ns()  # it starts from the wall clock
    time.sleep(0.002)
    assert clock.window() == start  # then stands still: the first window
    assert [clock.robot(t) for t in (3.0, 3.01, 3.02)] == [start, start + TS_NS, start + 2 * TS_NS]
    assert clock.now() == start + 2 * TS_NS  # still between frames
    second = clock.window()
    assert second == start + 2 * TS_NS + GAP_NS
    assert clock.robot(0.0) == second and clock.robot(0.5) == second + NS // 2
    assert clock.robot(0.25) == second + NS // 2  # a device time that went back stays
    assert clock.robot(math.nan) == second + NS // 2
    times = clock.robot_span(np.array([0.0, 0.01, math.nan, 0.03]))
    assert times.tolist() == [second + NS // 2 + k * TS_NS for k in (0, 1, 1, 3)]
    assert episode_times(7, np.array([1.0, 1.001])).tolist() == [7, 7 + 1_000_000]


def test_the_wall_clock_is_the_wall_clock_and_never_goes_back(monkeypatch):
    clock = LogClock()
    before = time.time_ns()
    assert before <= clock.now() <= time.time_ns()
    assert clock.window() <= time.time_ns() and clock.robot(123.0) <= time.time_ns()
    last = clock.now()
    monkeypatch.setattr(time, "time_ns", lambda: last - 5 * NS)  # NTP steps the clock back
    assert clock.now() == last
    with pytest.raises(ValueError, match="log clock 'gps': expected one of wall, simulated"):
        clock.use("gps")


def _eval_log(capsys, tmp_path, device: str, tries: int = 3):
    path = tmp_path / "eval.mcap"
    before = time.time_ns()
    assert (
        main(
            [
                "eval",
                "--device",
                device,
                "--tries",
                str(tries),
                "--track",
                "paper-train",
                "--log",
                str(path),
                "--json",
            ]
        )
        == 0
    )
    after = time.time_ns()
    capsys.readouterr()
    return path, assert_in_log_time_order(path), before, after


@pytest.mark.parametrize("device", ["sim", "mock:ok"])
def test_a_simulated_or_lockstep_run_is_logged_on_the_robots_clock(device, capsys, tmp_path):
    path, messages, before, after = _eval_log(capsys, tmp_path, device)
    log = read_log(path)
    assert log.metadata["run"]["log_clock"] == "simulated"
    episodes = episodes_frames(messages)
    assert sorted(episodes) == [(1, 1), (1, 2), (1, 3)]
    starts = {
        p["episode"]: t for topic, t, p in messages if topic == "/episode" and p["event"] == "start"
    }
    ends = {
        p["episode"]: t for topic, t, p in messages if topic == "/episode" and p["event"] == "end"
    }
    assert before <= starts[1] <= after  # the run starts on the wall clock
    previous_end = None
    for (_, k), frames in sorted(episodes.items()):
        n, t0 = len(frames), frames[0][1]["t_s"]
        first, last = frames[0][0], frames[-1][0]
        assert first == starts[k] and ends[k] == last
        assert last - first == pytest.approx((n - 1) * TS_NS, abs=1000)  # t_s is in whole us
        # every frame at its device time in the episode's window
        assert [t for t, _ in frames] == [first + round((p["t_s"] - t0) * 1e9) for _, p in frames]
        if previous_end is not None:  # end to end, a gap apart
            assert first == previous_end + GAP_NS == previous_end + NS // 2
        previous_end = last
    # the three laps' simulated time: far more than the run took on the wall clock
    assert ends[3] - starts[1] > after - before
    # the pose is looked up by its timestamp: the same clock
    assert all(
        p["timestamp"]["sec"] * NS + p["timestamp"]["nsec"] == t
        for topic, t, p in messages
        if topic == "/tf"
    )
    assert all(c.matches for c in check_episodes(log))  # the payloads replay as before


def test_a_real_time_run_keeps_the_wall_clock(capsys, tmp_path):
    path, messages, before, after = _eval_log(capsys, tmp_path, "mock:realtime", tries=1)
    assert read_log(path).metadata["run"]["log_clock"] == "wall"
    assert all(before <= t <= after for _, t, _ in messages)
    frames = episodes_frames(messages)[(1, 1)]
    assert frames[-1][1]["t_s"] > 0


def test_a_training_logs_sampled_laps_each_have_their_own_window(capsys, tmp_path):
    path = tmp_path / "train.mcap"
    assert (
        main(
            [
                "train",
                "--controller",
                "sa-miso",
                "--seeds",
                "2",
                "--episodes",
                "6",
                "--log-frames",
                "every:2",
                "--out",
                str(tmp_path / "a.npz"),
                "--log",
                str(path),
                "--json",
            ]
        )
        == 0
    )
    capsys.readouterr()
    messages = assert_in_log_time_order(path)
    log = read_log(path)
    assert log.metadata["run"]["log_clock"] == "simulated"
    laps = episodes_frames(messages)
    assert {(run, ep) for run, ep in laps} >= {(r, e) for r in (1, 2) for e in (2, 4, 6)}
    windows = []
    for frames in laps.values():
        first, last = frames[0][0], frames[-1][0]
        assert last - first == pytest.approx((len(frames) - 1) * TS_NS, abs=1000)
        windows.append((first, last))
    windows.sort()
    for (_, end), (start, _) in zip(windows, windows[1:]):
        assert start == end + GAP_NS  # laid end to end, none overlaps
    assert all(c.matches for c in check_episodes(log))
