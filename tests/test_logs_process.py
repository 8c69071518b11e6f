"""The recorder process: blocks of frames become the messages the dict path
wrote, and a bench killed after handing frames over loses none of them."""

import os
import shutil
import signal
import subprocess
import sys
import textwrap
from types import SimpleNamespace

import numpy as np
from conftest import eventually
from log_times import in_file_order, steps_back
from mcap.reader import make_reader

from devices.device import GroundTruth, MotorCommand, SensorFrame
from hil.learning.curves import EpisodeLog
from hil.run_log import RunLog, TrainingLog
from logs import frame_json as fj
from logs.reader import read_log
from logs.recorder import Recorder


def _state(error: float, seen: bool, segments: int, t: float) -> SimpleNamespace:
    judge = SimpleNamespace(
        error=np.array([error]),
        seen=np.array([seen]),
        segments=np.array([segments]),
        t=np.array([t]),
    )
    return SimpleNamespace(judge=judge)


def test_frame_blocks_become_the_messages_of_each_frame(tmp_path):
    path = tmp_path / "f.mcap"
    truth = GroundTruth(0.30000001192092896, -1.25, 2.9876543283462524, 4.5, 1e-3)
    frames = [
        (SensorFrame(0, 0.0, 2**32 - 1, 3, truth), None, 0.0, None),
        (SensorFrame(1, 0.01, 5, 0, truth), MotorCommand(1, -1.0, 0.123456789), 1e-12, None),
        (
            SensorFrame(2, 0.02, 0, 1, None),
            MotorCommand(2, 0.5, 0.25),
            -2.0,
            {"state": 7, "action": [1, 2], "q_value": 0.5},
        ),
    ]
    with Recorder(path) as rec:
        log = RunLog(rec, run=3)
        log.episode = 2
        for k, (frame, command, reward, extra) in enumerate(frames):
            log.frame(
                frame,
                command,
                _state(-0.5 * k, k != 1, k, 0.01 * k),
                reward,
                telemetry=None if extra is None else (lambda e=extra: e),
            )
        rec.flush()
        messages = rec.messages
    with open(path, "rb") as f:
        assert make_reader(f).get_summary().statistics.message_count == messages == 3 + 2 + 2 * 2
    got = read_log(path)
    x, y, h = truth.x, truth.y, truth.heading
    tf = got.messages["/tf"]
    _, _, _, _, z, w = fj.pose(tf[0][0], x, y, h)
    assert tf[0][1]["rotation"] == {"x": 0.0, "y": 0.0, "z": z, "w": w}
    assert tf[0][1]["translation"] == {"x": x, "y": y, "z": 0.0} and len(tf) == 2
    assert got.topic("/sensor") == [
        {
            "run": 3,
            "episode": 2,
            "seq": 0,
            "t_s": 0.0,
            "sensors": 2**32 - 1,
            "markers": 3,
            "truth": {"x": x, "y": y, "heading": h, "progress_m": 4.5, "off_track_m": 1e-3},
        },
        {
            "run": 3,
            "episode": 2,
            "seq": 1,
            "t_s": 0.01,
            "sensors": 5,
            "markers": 0,
            "truth": {"x": x, "y": y, "heading": h, "progress_m": 4.5, "off_track_m": 1e-3},
        },
        {"run": 3, "episode": 2, "seq": 2, "t_s": 0.02, "sensors": 0, "markers": 1, "truth": None},
    ]
    assert got.topic("/command") == [
        {"run": 3, "episode": 2, "seq": 1, "left": -1.0, "right": 0.123456789},
        {"run": 3, "episode": 2, "seq": 2, "left": 0.5, "right": 0.25},
    ]
    plain = {"state": None, "action": None, "explored": False, "exploration": None, "q_value": None}
    assert got.topic("/telemetry") == [
        {
            "run": 3,
            "episode": 2,
            "error": -0.5,
            "seen": False,
            "reward": 1e-12,
            "segments": 1,
            "t_s": 0.01,
            **plain,
        },
        {
            "run": 3,
            "episode": 2,
            "error": -1.0,
            "seen": True,
            "reward": -2.0,
            "segments": 2,
            "t_s": 0.02,
            **plain,
            "state": 7,
            "action": [1, 2],
            "q_value": 0.5,
        },
    ]


def test_wire_bytes_among_frames_put_aside_keep_their_place(tmp_path):
    """The wire bytes recorded while frames wait to be handed over go in the
    frames' block, where they were recorded, as Recorder.wire writes them."""
    path = tmp_path / "w.mcap"
    truth = GroundTruth(0.1, 0.2, 0.3, 0.4, 0.0)
    with Recorder(path) as rec:
        log = RunLog(rec)
        log.episode = 1
        log.wire("tx", b"hello")  # nothing waiting: written at once
        log.frame(SensorFrame(0, 0.0, 1, 0, truth), None, _state(0, True, 0, 0), 0.0)
        log.wire("rx", b"\x00\xff", can_id=0x120)
        log.wire("tx", b"cmd")
        log.frame(
            SensorFrame(1, 0.01, 2, 0, None),
            MotorCommand(1, 0.5, 0.5),
            _state(0.1, True, 0, 0.01),
            1.0,
        )
        log.wire("rx", b"last")  # after the block's last frame
        rec.flush()
        recorded = rec.messages
    messages = in_file_order(path)
    assert [topic for topic, _, _ in messages] == [
        "/wire",
        "/tf",
        "/sensor",
        "/wire",
        "/wire",
        "/sensor",
        "/command",
        "/telemetry",
        "/wire",
    ]
    assert recorded == len(messages) == 9
    wire = [p for topic, _, p in messages if topic == "/wire"]
    assert wire == [
        {"direction": "tx", "data_b64": "aGVsbG8=", "can_id": None},
        {"direction": "rx", "data_b64": "AP8=", "can_id": 0x120},
        {"direction": "tx", "data_b64": "Y21k", "can_id": None},
        {"direction": "rx", "data_b64": "bGFzdA==", "can_id": None},
    ]
    assert not steps_back(messages)


def test_two_threads_recording_at_once_stay_in_log_time_order(tmp_path):
    """A link's tap on one thread, the loop's frames on another, hand-overs
    from the recorder's timer on a third: the file is still in log-time order."""
    import threading

    path = tmp_path / "t.mcap"
    truth = GroundTruth(0.1, 0.2, 0.3, 0.4, 0.0)
    with Recorder(path) as rec:
        log = RunLog(rec)
        log.episode = 1

        def tap():
            for k in range(3000):
                log.wire("rx", b"%d" % k)
                if k % 500 == 0:
                    rec.hand_over()

        other = threading.Thread(target=tap)
        other.start()
        for k in range(3000):
            log.frame(
                SensorFrame(k, k * 0.01, 1, 0, truth), None, _state(0, True, 0, 0), 0.0, first=True
            )
        other.join()
    messages = in_file_order(path)
    assert len(messages) == 3000 + 2 * 3000
    assert not steps_back(messages)


def test_training_event_blocks_hold_every_episode(tmp_path):
    path = tmp_path / "t.mcap"
    n = 5
    log = EpisodeLog(
        score=np.linspace(0, 2, n),
        segments=np.arange(n),
        time_s=np.full(n, 1.5),
        end=np.array([1, 2, 3, 4, 1], np.int8),
        steps=np.arange(n) + 10,
        reward=-np.arange(n) / 3,
        explored=np.full(n, 0.25),
        reverse=np.array([0, 1, 0, 1, 1], np.int8),
        exploration=np.full(n, 0.1),
    )
    with Recorder(path) as rec:
        tlog = TrainingLog(rec)
        tlog.episodes(1, 42, log, 0, 2, ("ccw", "cw"))
        tlog.episodes(1, 42, log, 2, n, ("ccw", "cw"))
    from hil.rules import END_NAMES

    events = read_log(path).topic("/episode")
    assert [e["episode"] for e in events] == [1, 2, 3, 4, 5]
    for k, e in enumerate(events):
        assert e == {
            "run": 2,
            "episode": k + 1,
            "try": None,
            "event": "end",
            "direction": ("ccw", "cw")[int(log.reverse[k])],
            "reverse": bool(log.reverse[k]),
            "seed": 42,
            "segments": int(log.segments[k]),
            "time_s": 1.5,
            "score": float(log.score[k]),
            "end": END_NAMES[int(log.end[k])],
            "steps": int(log.steps[k]),
            "total_reward": float(log.reward[k]),
            "detail": "explored 0.2500, exploration 0.1",
        }


def _exited(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] in ("Z", "X")  # a zombie is done
    except FileNotFoundError:
        return True


def _bench_recording(path, commands: int, then: str) -> str:
    """A bench's script: `commands` commands recorded into `path`, then `then`."""
    return textwrap.dedent(f"""
        from logs.recorder import Recorder
        rec = Recorder({str(path)!r})
        for k in range({commands}):
            rec.add(rec.channels["/command"],
                    b'{{"run":1,"episode":1,"seq":%d,"left":0.5,"right":0.5}}' % k, k)
    """) + textwrap.dedent(then)


def test_a_bench_killed_after_handing_over_loses_none_of_it(tmp_path):
    path = tmp_path / "k.mcap"
    script = _bench_recording(
        path,
        5000,
        """
        import os, signal
        rec.hand_over()                 # no wait for the recorder process
        print(rec.process.pid, flush=True)
        os.kill(os.getpid(), signal.SIGKILL)
    """,
    )
    bench = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=60, check=False
    )
    assert bench.returncode == -signal.SIGKILL
    child = int(bench.stdout)
    assert eventually(lambda: _exited(child), 30, 0.05), "the recorder process outlived its bench"
    log = read_log(path)
    assert not log.complete and ("cut short" in log.problem or "breaks off" in log.problem)
    assert [c["seq"] for c in log.topic("/command")] == list(range(5000))


def test_a_dead_recorder_process_is_an_error_not_silence(tmp_path):
    import pytest

    from logs.recorder import RecorderError

    rec = Recorder(tmp_path / "d.mcap")
    os.kill(rec.process.pid, signal.SIGKILL)
    rec.process.wait()
    with pytest.raises(RecorderError, match="the recorder process stopped"):
        rec.flush()
    with pytest.raises(RecorderError):  # once more at close, then it is closed
        rec.close()
    rec.close()
    assert rec.process.stdout.closed


def test_a_stalled_bench_still_hands_over_what_it_recorded(tmp_path):
    """A bench blocked in a device read (an operator's start button) records
    nothing new; what it recorded before is handed over anyway."""
    path = tmp_path / "s.mcap"
    script = _bench_recording(
        path,
        17,
        """
        import time
        print("recorded", flush=True)
        time.sleep(60)                  # blocked: no call to the recorder from here on
    """,
    )
    bench = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)

    def seqs() -> list[int]:
        return [c["seq"] for c in read_log(path).topic("/command")] if path.exists() else []

    try:
        assert bench.stdout.readline().strip() == "recorded"
        # the recorder's own timer hands over (within 0.75 s on a quiet machine)
        assert eventually(lambda: seqs() == list(range(17))), seqs()
        assert bench.poll() is None  # and the bench was still blocked when it did
    finally:
        bench.kill()
        bench.wait()


def test_ctrl_c_in_the_middle_of_a_hand_over_keeps_the_ops_whole(tmp_path, monkeypatch):
    import logs.recorder as recorder_module

    rec = Recorder(tmp_path / "i.mcap")
    for k in range(3000):
        rec.add(
            rec.channels["/command"],
            b'{"run":1,"episode":1,"seq":%d,"left":0.5,"right":0.5}' % k,
            k,
        )
    real_write, calls = os.write, []

    def cut_short(fd, data):  # half of it goes out, then Ctrl-C lands
        calls.append(len(data))
        if len(calls) == 1:
            return real_write(fd, bytes(data[: len(data) // 2 + 7]))
        raise KeyboardInterrupt

    monkeypatch.setattr(recorder_module.os, "write", cut_short)
    import pytest

    with pytest.raises(KeyboardInterrupt):
        rec.hand_over()
    monkeypatch.setattr(recorder_module.os, "write", real_write)
    rec.close()  # the rest of the cut op, then the close: no hang, no loss
    log = read_log(rec.path)
    assert log.complete
    assert [c["seq"] for c in log.topic("/command")] == list(range(3000))


def test_a_signal_to_the_bench_process_group_still_closes_the_log_whole(tmp_path):
    path = tmp_path / "g.mcap"
    bench = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hil",
            "eval",
            "--tries",
            "400",
            "--track",
            "paper-train",
            "--log",
            str(path),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )  # its own group, as a terminal's job
    assert eventually(lambda: path.exists() and path.stat().st_size > 50_000, 60, 0.05), (
        "the bench never handed its frames over"
    )
    on_disk = tmp_path / "before-the-signal.mcap"  # a cheap snapshot: read it later
    shutil.copyfile(path, on_disk)
    os.killpg(bench.pid, signal.SIGTERM)  # what `timeout` or a closing terminal does
    _, err = bench.communicate(timeout=60)
    assert bench.returncode == 130, err
    log = read_log(path)
    assert log.complete, log.problem
    seen = read_log(on_disk).topic("/sensor")
    assert len(seen) > 0
    assert log.topic("/sensor")[: len(seen)] == seen  # all of it kept, and closed whole


def test_a_module_in_the_working_folder_does_not_shadow_the_recorders(tmp_path):
    (tmp_path / "orjson.py").write_text("raise ImportError('a local orjson.py')\n")
    os.chdir(tmp_path)
    with Recorder(tmp_path / "m.mcap") as rec:
        rec.write(
            "/log",
            {
                "timestamp": {"sec": 0, "nsec": 0},
                "level": 2,
                "message": "hi",
                "name": "t",
                "file": "",
                "line": 0,
            },
        )
    assert read_log(tmp_path / "m.mcap").complete
