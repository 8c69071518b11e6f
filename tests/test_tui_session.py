"""The terminal UI's device and controller panels, driven with Textual's pilot:
a whole session on the simulator, failing devices, agent files, the emulator."""

import asyncio
import json

import pytest
from replayed_logs import check_episodes
from test_tui import wait_for  # tests/ is on sys.path under pytest
from textual.widgets import Checkbox, DataTable, Input, Select, Static

from devices.world.tracks import resolve_track
from hil.learning.agent_file import load_agent
from hil.options import setup
from logs.reader import read_log
from logs.recorder import Recorder
from tui.app import BenchApp, ReplayApp
from tui.playback import Timeline


def _text(app, selector) -> str:
    return str(app.query_one(selector, Static).render())


async def _type(pilot, selector, text):
    """Click a field, clear it and type into it, as a person would."""
    field = pilot.app.query_one(selector, Input)
    field.value = ""
    await pilot.click(selector)
    await pilot.press(*text)
    await pilot.press("escape")  # leave the field: letters are keys again


def _recorder_in(folder):
    made = []

    def factory(what):
        made.append(folder / f"run{len(made) + 1}-{what}.mcap")
        return Recorder(made[-1])

    return factory


def test_a_whole_session_connect_train_evaluate_replay(profile, tmp_path):
    app = BenchApp(
        profile,
        resolve_track("paper-train"),
        "pd",
        "sim",
        tries=5,
        speed=float("inf"),
        recorder_factory=_recorder_in(tmp_path),
    )

    async def session():
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.press("3")  # the device tab
            await pilot.press("c")
            assert await wait_for(pilot, lambda: app.connection.connected)
            await pilot.pause(0.2)
            assert "sim — connected: simulator" in _text(app, "#connection")
            await pilot.press("4")  # the controller tab
            app.query_one("#controller-kind", Select).value = "sa-miso"
            await _type(pilot, "#episodes", "150")
            await pilot.press("t")
            assert await wait_for(pilot, lambda: app.state == "trained", 120)
            await pilot.pause(0.2)
            assert "150/150 episodes" in _text(app, "#training")
            assert app.choice.kind == "sa-miso" and app.choice.agent.config.name == "sa-miso"
            await pilot.press("e")
            assert await wait_for(pilot, lambda: app.state == "done")
            await pilot.pause(0.2)
            table = app.query_one("#results", DataTable)
            assert table.row_count == 5
            assert [table.get_row_at(i)[5] for i in range(5)] == [r.end for r in app.results]
            assert [table.get_row_at(i)[4] for i in range(5)] == [
                f"{r.score:.2f}" for r in app.results
            ]
            recording = _text(app, "#recording")
            assert app.recorder.path.name in recording and "msgs" in recording
            assert f"{app.recorder.messages:,} msgs" in recording
            assert app.connection.connected  # still, for the next run

    asyncio.run(session())
    log = read_log(app.recorder.path)
    ends = [e for e in log.topic("/episode") if e["event"] == "end"]
    assert [e["score"] for e in ends] == [r.score for r in app.results]
    assert log.metadata["controller"]["controller"] == "sa-miso-trained"
    replay = ReplayApp(profile, resolve_track("paper-train"), Timeline(app.recorder.path))

    async def watch():
        async with replay.run_test(size=(80, 24)) as pilot:
            await pilot.pause(0.3)
            table = replay.query_one("#results", DataTable)
            assert table.row_count == 5
            assert table.get_row_at(0)[4] == f"{app.results[0].score:.2f}"
            await pilot.press("p", "full_stop")
            assert replay.latest.frame is not None and replay.player.paused

    asyncio.run(watch())


def test_a_serial_port_that_does_not_exist_fails_and_the_app_stays_usable(profile):
    app = BenchApp(profile, resolve_track("paper-train"), "pd", "sim", tries=1, speed=float("inf"))

    async def session():
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.press("3")
            app.query_one("#device-kind", Select).value = "serial"
            await _type(pilot, "#address", "/dev/ttyNOPE7")
            await pilot.press("c")
            assert await wait_for(pilot, lambda: app.connection.state == "failed")
            await pilot.pause(0.2)
            line = _text(app, "#connection-detail")
            assert "serial:/dev/ttyNOPE7 — failed: " in line and "cannot open the port" in line
            app.query_one("#device-kind", Select).value = "sim"  # and on with the simulator
            await pilot.press("e")
            assert await wait_for(pilot, lambda: app.state == "done")
            assert [r.end for r in app.results] == ["complete"]

    asyncio.run(session())


def test_typing_no_port_and_bad_gains_name_the_problem(profile):
    app = BenchApp(profile, resolve_track("paper-train"), "pd", "sim", tries=1)

    async def session():
        async with app.run_test(size=(80, 24)) as pilot:
            app.query_one("#device-kind", Select).value = "can"
            await pilot.press("c")
            assert app.state == "error" and "INTERFACE:CHANNEL" in app.message
            assert app.connection.state == "disconnected"
            app.query_one("#device-kind", Select).value = "sim"
            await pilot.press("4")
            await _type(pilot, "#kp", "fast")
            await pilot.press("e")
            assert app.state == "error" and "kp 'fast': expected a number" in app.message
            await _type(pilot, "#kp", "3")
            await _type(pilot, "#base", "2")  # hil eval --base's check
            await pilot.press("e")
            assert (
                app.state == "error" and "base 2: expected a duty between -1 and 1" in app.message
            )
            await _type(pilot, "#base", "1")
            await _type(pilot, "#epsilon", "2")
            await pilot.press("t")
            assert "epsilon 2: expected between 0 and 1" in app.message
            await _type(pilot, "#epsilon", "")
            await _type(pilot, "#beta", "0")  # hil train --beta's check
            await pilot.press("t")
            assert app.state == "error" and "beta 0: expected more than 0" in app.message

    asyncio.run(session())


def test_gains_typed_in_drive_the_evaluation(profile):
    app = BenchApp(profile, resolve_track("paper-train"), "pd", "sim", tries=1, speed=float("inf"))

    async def session():
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.press("4")
            app.query_one("#controller-kind", Select).value = "p"
            await _type(pilot, "#kp", "0")  # no steering: it leaves the line
            await pilot.press("e")
            assert await wait_for(pilot, lambda: app.state == "done")
            assert app.results[0].end != "complete"

    asyncio.run(session())


def test_gains_given_on_the_command_line_are_the_starting_values(profile, tmp_path):
    app = BenchApp(
        profile,
        resolve_track("paper-train"),
        "p",
        "sim",
        tries=1,
        speed=float("inf"),
        recorder_factory=_recorder_in(tmp_path),
        gains={"base": 0.7, "kp": 0.0},
    )

    async def session():
        async with app.run_test(size=(80, 24)) as pilot:
            assert app.query_one("#base", Input).value == "0.7"
            assert app.query_one("#kp", Input).value == "0"
            await pilot.press("e")
            assert await wait_for(pilot, lambda: app.state == "done")
            assert app.results[0].end != "complete"

    asyncio.run(session())
    logged = read_log(app.recorder.path).metadata["controller"]  # MCAP metadata: strings
    assert logged["controller"] == "p"
    assert {k: float(logged[k]) for k in ("base", "kp", "kd")} == {
        "base": 0.7,
        "kp": 0.0,
        "kd": 0.0,
    }


def test_training_in_the_ui_is_recorded_as_hil_train_records_it(profile, tmp_path):
    app = BenchApp(
        profile,
        resolve_track("paper-complex"),
        "pd",
        "sim",
        tries=1,
        learner="sa-miso",
        episodes=40,
        recorder_factory=_recorder_in(tmp_path),
    )

    async def session():
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.press("t")
            assert await wait_for(pilot, lambda: app.state == "trained", 120)
            await pilot.pause(0.3)
            assert f"log {app.recorder.path.name}" in _text(app, "#recording")

    asyncio.run(session())
    assert app.recorder.path.name == "run1-sa-miso-paper-train.mcap"
    log = read_log(app.recorder.path)
    assert log.complete and log.metadata["run"]["command"] == "train"
    assert log.metadata["track"]["name"] == "paper-train"
    assert [a["name"] for a in json.loads(log.metadata["controller"]["agents"])] == ["sa-miso"]
    ends = [e for e in log.topic("/episode") if e["event"] == "end"]
    assert [e["episode"] for e in ends] == list(range(1, 41))
    assert [e["score"] for e in ends] == app.choice.curve.score.tolist()
    checks = check_episodes(log)  # the best episode, kept frame by frame
    assert len(checks) == 1 and checks[0].matches
    assert checks[0].score == pytest.approx(max(app.choice.curve.score))
    assert sorted(log.attachments) == ["sa-miso-trained.npz"]
    attached = tmp_path / "attached.npz"
    attached.write_bytes(log.attachments["sa-miso-trained.npz"])
    agent = load_agent(attached)
    assert (agent.q == app.choice.agent.q).all() and agent.meta["from"] == "hil tui"
    assert agent.meta["episodes"] == 40


def test_loading_a_malformed_agent_file_shows_the_error(profile, tmp_path):
    bad = tmp_path / "broken.npz"  # the tests run in tmp_path: typed as broken.npz
    bad.write_bytes(b"this is not a zip file")
    app = BenchApp(profile, resolve_track("paper-train"), "pd", "sim", tries=1, speed=float("inf"))

    async def session():
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.press("4")
            await _type(pilot, "#agent-path", bad.name)
            await pilot.click("#load")
            assert app.state == "error"
            assert "broken.npz: not an agent file" in app.message
            await pilot.pause(0.2)
            assert "not an agent file" in _text(app, "#status")
            assert app.choice.kind == "pd" and app.choice.agent is None
            await pilot.press("e")  # still usable
            assert await wait_for(pilot, lambda: app.state == "done")

    asyncio.run(session())


def test_a_saved_agent_is_one_hil_eval_accepts(profile, tmp_path):
    path = tmp_path / "mine.npz"
    app = BenchApp(
        profile, resolve_track("paper-train"), "pd", "sim", tries=1, learner="eps-miso", episodes=60
    )

    async def session():
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.press("4")
            await pilot.click("#save")
            assert "no agent to save" in app.message
            await pilot.press("t")
            assert await wait_for(pilot, lambda: app.state == "trained", 120)
            await pilot.press("4")
            await _type(pilot, "#agent-path", path.name)
            await pilot.click("#save")
            assert path.exists() and path.with_suffix(".csv").exists()
            await pilot.pause(0.3)
            await pilot.click("#save")  # never over a file unasked
            assert "exists; tick 'overwrite'" in app.message
            app.query_one("#overwrite", Checkbox).value = True
            await pilot.pause(0.3)
            await pilot.click("#save")
            assert app.message.startswith("saved ")

    asyncio.run(session())
    loaded = setup.controller(str(path), profile)  # what hil eval --controller FILE does
    assert loaded.agent.config == app.choice.agent.config
    assert (loaded.agent.q == app.choice.agent.q).all()
    assert loaded.agent.meta["episodes_requested"] == 60
    lines = path.with_suffix(".csv").read_text().splitlines()
    assert len(lines) == 61


def test_evaluate_through_the_emulator_shows_the_link(profile):
    app = BenchApp(profile, resolve_track("paper-train"), "pd", "emulator", tries=1)

    async def session():
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.press("e")  # connects first
            assert await wait_for(pilot, lambda: app.state == "done")
            await pilot.pause(0.2)
            detail = _text(app, "#connection-detail")
            assert "emulator on serial:/dev/" in detail and " — connected: " in detail
            assert "hil emulator: robot paper" in detail
            assert app.connection.spec == "emulator"
            link = _text(app, "#link")
            assert "crc 0" in link and "rtt " in link and "p50/p99" in link
            assert app.results[0].end == "complete"
            await pilot.press("d")
            assert await wait_for(pilot, lambda: app.connection.state == "disconnected")
            assert app.connection.emulator is None

    asyncio.run(session())


@pytest.mark.firmware
def test_evaluate_through_the_robot_firmware_on_simavr(profile):
    app = BenchApp(profile, resolve_track("paper-train"), "pd", "firmware", tries=1)

    async def session():
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.press("e")  # builds, starts, connects
            assert await wait_for(pilot, lambda: app.state == "done", 120)
            await pilot.pause(0.2)
            detail = _text(app, "#connection-detail")
            assert "firmware on serial:/dev/" in detail and " — connected: " in detail
            assert "hil-robot atmega64 firmware" in detail
            assert app.results[0].end == "complete" and app.results[0].segments == 8
            await pilot.press("d")
            assert await wait_for(pilot, lambda: app.connection.state == "disconnected")
            assert app.connection.emulator is None

    asyncio.run(session())


def test_each_evaluation_gets_its_own_log(tmp_path):
    from argparse import Namespace

    from hil.commands.tui import numbered_logs

    factory = numbered_logs(Namespace(log=str(tmp_path / "bench.mcap"), no_log=False))
    first, second = factory("pd-paper-train"), factory("pd-paper-train")
    assert [first.path.name, second.path.name] == ["bench.mcap", "bench-2.mcap"]
    default = numbered_logs(Namespace(log=None, no_log=False))
    third, fourth = default("pd-paper-train"), default("pd-paper-train")
    assert third.path != fourth.path and third.path.parent.name == "runs"
    assert third.path.name.endswith("-tui-pd-paper-train.mcap")
    for r in (first, second, third, fourth):
        r.close()
