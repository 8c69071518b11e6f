"""The Train tab on a robot: hil train --device's run from the UI, with the
live curve, the operator's start dialog, pause and resume from the
checkpoint, and the e-stop; the agent is the batched trainer's."""

import asyncio
import dataclasses
import threading

import numpy as np
from replayed_logs import check_episodes
from test_tui import wait_for  # tests/ is on sys.path under pytest
from textual.widgets import Static

from devices.world.tracks import resolve_track
from hil.learning.agent_file import load_agent
from hil.learning.encoding import StateEncoder
from hil.learning.learners import learner
from hil.learning.trainer import BatchTrainer
from logs.reader import read_log
from logs.recorder import Recorder
from tui.app import BenchApp
from tui.start_dialog import StartDialog

TRACK = resolve_track("paper-train")


def _text(app, selector) -> str:
    return str(app.query_one(selector, Static).render())


def batched(profile, name: str, episodes: int, seed: int = 0) -> BatchTrainer:
    trainer = BatchTrainer(
        profile, TRACK, [learner(name)], [seed], episodes, StateEncoder.for_profile(profile)
    )
    trainer.run()
    return trainer


def test_training_on_the_emulator_is_the_batched_training_and_is_recorded(profile, tmp_path):
    logs = []

    def recorder(what):
        logs.append(tmp_path / f"run{len(logs) + 1}-{what}.mcap")
        return Recorder(logs[-1])

    app = BenchApp(
        profile,
        TRACK,
        "pd",
        "emulator",
        learner="sa-miso",
        episodes=4,
        recorder_factory=recorder,
        checkpoints=tmp_path,
    )

    async def session():
        async with app.run_test(size=(100, 34)) as pilot:
            assert "on the robot (emulator)" in _text(app, "#training")
            await pilot.press("t")  # connects to the emulator first
            assert await wait_for(pilot, lambda: app.state == "trained", 120)
            await pilot.pause(0.3)
            shown = _text(app, "#training")
            assert "4/4 episodes on the robot (emulator on serial:/dev/" in shown
            assert "p pauses" in shown and "best" in shown

    asyncio.run(session())
    reference = batched(profile, "sa-miso", 4)
    assert np.array_equal(app.choice.agent.q, reference.agent(0, {}).q)
    assert app.curve == reference.curve(0).score.tolist()
    checkpoint = app.device_run.checkpoint
    assert checkpoint.parent == tmp_path and checkpoint.suffix == ".npz"
    saved = load_agent(checkpoint)
    assert np.array_equal(saved.q, app.choice.agent.q) and saved.training.episodes == 4
    assert len(checkpoint.with_suffix(".csv").read_text().splitlines()) == 5
    log = read_log(logs[0])
    ends = [e for e in log.topic("/episode") if e["event"] == "end"]
    assert [e["episode"] for e in ends] == [1, 2, 3, 4]
    assert all(c.matches for c in check_episodes(log))  # replayed frame by frame


def test_pause_and_resume_from_the_checkpoint_gives_the_uninterrupted_agent(profile, tmp_path):
    app = BenchApp(
        profile, TRACK, "pd", "emulator", learner="eps-miso", episodes=40, checkpoints=tmp_path
    )
    holding = threading.Event()
    shown = app._on_frame_trained

    def hold_in_episode_3(frame, command, state, reward):
        """Hold the first frame of episode 3 until the pause is asked for, so
        that it lands mid-run however fast the other 38 episodes would go."""
        shown(frame, command, state, reward)
        run = app.device_run
        if run.training.done == 2 and command is None and not holding.is_set():
            holding.set()
            run.pause.wait(60)

    app._on_frame_trained = hold_in_episode_3

    async def session():
        async with app.run_test(size=(100, 34)) as pilot:
            await pilot.press("t")
            assert await wait_for(pilot, holding.is_set, 120), app.message
            await pilot.press("p")
            assert await wait_for(pilot, lambda: app.state != "training", 60)
            assert app.state == "paused", app.message
            done = app.device_run.training.done
            assert 2 <= done < 40 and f"paused after {done} episodes" in app.message
            assert load_agent(app.device_run.checkpoint).training.episodes == done
            assert not app.connection.device.server.robot.in_episode  # stopped
            await pilot.press("p")  # resume
            assert await wait_for(pilot, lambda: app.state == "trained", 120)

    asyncio.run(session())
    reference = batched(profile, "eps-miso", 40)
    assert np.array_equal(app.choice.agent.q, reference.agent(0, {}).q)  # the agent's tables
    assert app.curve == reference.curve(0).score.tolist()


def test_the_operator_is_asked_to_place_the_robot_and_the_e_stop_stops_it(profile, tmp_path):
    app = BenchApp(
        profile, TRACK, "pd", "emulator", learner="sa-mimo", episodes=3, checkpoints=tmp_path
    )
    driving = threading.Event()
    shown = app._on_frame_trained
    frames = [0]

    def hold_mid_episode(frame, command, state, reward):
        """Hold episode 2 at its 3rd frame until the e-stop is pressed, so
        that it lands mid-episode (a lockstep robot waits meanwhile; an early
        learner can lose the line within a tenth of a second)."""
        shown(frame, command, state, reward)
        frames[0] = 0 if command is None else frames[0] + 1
        if app.device_run.training.done == 1 and frames[0] == 3:
            driving.set()
            while not app.stop_event.wait(0.05):
                pass

    app._on_frame_trained = hold_mid_episode

    async def session():
        async with app.run_test(size=(100, 34)) as pilot:
            await pilot.press("c")
            assert await wait_for(pilot, lambda: app.connection.connected, 60)
            # a robot whose INFO says a person starts its episodes
            app.connection.info = dataclasses.replace(app.connection.info, operator=True)
            await pilot.press("t")
            assert await wait_for(pilot, lambda: isinstance(app.screen, StartDialog), 60)
            dialog = app.screen
            assert (dialog.episode, dialog.total) == (1, 3)
            assert dialog.direction in (TRACK.direction_label(False), TRACK.direction_label(True))
            await pilot.press("enter")
            assert await wait_for(
                pilot, lambda: isinstance(app.screen, StartDialog) and app.screen.episode == 2, 60
            )
            await pilot.press("escape")  # pause before episode 2
            assert await wait_for(pilot, lambda: app.state == "paused", 60)
            assert app.device_run.training.done == 1
            await pilot.press("p")  # resume: asks again for episode 2
            assert await wait_for(
                pilot, lambda: isinstance(app.screen, StartDialog) and app.screen.episode == 2, 60
            )
            await pilot.press("enter")
            assert await wait_for(pilot, driving.is_set, 120), (app.state, app.message)
            robot = app.connection.device.server.robot
            assert robot.in_episode
            await pilot.press("space")  # the e-stop, mid-episode
            assert await wait_for(pilot, lambda: app.state == "stopped", 60)
            assert "EMERGENCY STOP" in app.message and "p resumes from" in app.message
            assert await wait_for(pilot, lambda: not robot.in_episode and robot.duty == (0.0, 0.0))
            last = app.device_run.last
            assert (last.episode, last.learned, last.result.end) == (2, False, "aborted")
            assert app.device_run.training.done == 1  # the cut-short episode is not learned

    asyncio.run(session())
