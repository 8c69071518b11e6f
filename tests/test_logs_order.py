"""Every kind of log has its messages in log-time order in the file (what
`mcap doctor --strict-message-order` checks), read back with the mcap
library in file order: hil eval on the simulator, on lockstep wire devices
(the mock, the emulator) and on a real-time one, hil train with each
--log-frames, hil train --device, hil emulate's side of the wire, and the
TUI's evaluation and training."""

import asyncio
import signal
import subprocess
import sys

import pytest
from log_times import assert_in_log_time_order
from test_tui import wait_for  # tests/ is on sys.path under pytest

from devices.world.tracks import resolve_track
from hil.cli import main
from logs.reader import read_log
from logs.recorder import Recorder
from tui.app import BenchApp


def topics(messages) -> set[str]:
    return {topic for topic, _, _ in messages}


@pytest.mark.parametrize("device", ["sim", "mock:ok", "emulator", "mock:realtime"])
def test_an_evaluation_log_is_in_log_time_order(device, capsys, tmp_path):
    path = tmp_path / "eval.mcap"
    assert (
        main(
            [
                "eval",
                "--device",
                device,
                "--tries",
                "3",
                "--track",
                "paper-train",
                "--log",
                str(path),
                "--json",
            ]
        )
        == 0
    )
    capsys.readouterr()
    messages = assert_in_log_time_order(path)
    expected = {"/sensor", "/command", "/telemetry", "/episode", "/log", "/tf", "/track", "/robot"}
    assert expected | ({"/wire", "/link"} if device != "sim" else set()) == topics(messages)


@pytest.mark.parametrize("frames", ["all", "every:3", "none"])
def test_a_training_log_is_in_log_time_order(frames, capsys, tmp_path):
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
                "12",
                "--log-frames",
                frames,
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
    ends = [p for topic, _, p in messages if topic == "/episode" and p["event"] == "end"]
    assert len(ends) == 24
    assert ("/sensor" in topics(messages)) == (frames != "none")


def test_a_training_on_a_device_log_is_in_log_time_order(capsys, tmp_path):
    path = tmp_path / "train-device.mcap"
    assert (
        main(
            [
                "train",
                "--device",
                "mock:ok",
                "--controller",
                "sa-miso",
                "--episodes",
                "3",
                "--track",
                "paper-train",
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
    assert {"/wire", "/sensor", "/episode"} <= topics(messages)


def test_the_emulators_side_of_the_wire_is_in_log_time_order(capsys, tmp_path):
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
        capsys.readouterr()
    finally:
        emu.send_signal(signal.SIGTERM)
        emu.wait(timeout=10)
    messages = assert_in_log_time_order(path)
    assert topics(messages) == {"/wire"}
    assert read_log(path).metadata["run"]["log_clock"] == "wall"


@pytest.mark.parametrize(
    "device,key,state",
    [
        ("sim", "e", "done"),
        ("emulator", "e", "done"),
        ("sim", "t", "trained"),
        ("emulator", "t", "trained"),
    ],
)
def test_the_tuis_evaluation_and_training_logs_are_in_log_time_order(
    device, key, state, profile, tmp_path
):
    """e evaluates, t trains: the batched trainer on the simulator, hil train
    --device's run on the emulator."""
    made = []

    def recorder(what):
        made.append(tmp_path / f"run{len(made) + 1}-{what}.mcap")
        return Recorder(made[-1])

    app = BenchApp(
        profile,
        resolve_track("paper-train"),
        "pd",
        device,
        tries=2,
        learner="sa-miso",
        episodes=2 if device == "emulator" else 30,
        speed=float("inf"),
        recorder_factory=recorder,
        checkpoints=tmp_path,
    )

    async def session():
        async with app.run_test(size=(100, 34)) as pilot:
            await pilot.press(key)
            assert await wait_for(pilot, lambda: app.state == state, 120), (app.state, app.message)
            await pilot.pause(0.2)

    asyncio.run(session())
    assert len(made) == 1
    messages = assert_in_log_time_order(made[0])
    assert "/sensor" in topics(messages)
    assert ("/wire" in topics(messages)) == (device == "emulator")
