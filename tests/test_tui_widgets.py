"""The TUI as widgets (issue 30): each tab is a widget holding what it shows
as reactive attributes, and the runs' worker threads reach them only by
messages. Each message is posted from a thread other than the screen's, as
a worker posts it, and the widget's state and text are read back."""

import asyncio
import threading

import pytest
from test_tui import wait_for  # tests/ is on sys.path under pytest
from test_tui_session import _text
from textual.app import App
from textual.widgets import DataTable, ProgressBar, Select, TabPane

from devices.device import GroundTruth, MotorCommand, SensorFrame
from devices.world.tracks import resolve_track
from hil.learning.trainer import Progress
from tui.app import BenchApp
from tui.calibration_panel import CalibrationPanel
from tui.connection import (
    CONNECTED,
    CONNECTING,
    DISCONNECTED,
    FAILED,
    Connection,
    ConnectionView,
)
from tui.controller_panel import ControllerPanel
from tui.device_panel import DevicePanel
from tui.messages import ConnectionChanged, RunStatus
from tui.playback import Moment
from tui.readouts import Pacer
from tui.run_view import RunView, TrackView
from tui.train_panel import TrainPanel, training_line

TRACK = resolve_track("paper-train")


def from_a_thread(target, message):
    """Post `message` to `target` as a worker does: from another thread."""
    thread = threading.Thread(target=target.post_message, args=(message,))
    thread.start()
    thread.join()


class OneWidget(App):
    def __init__(self, widget) -> None:
        super().__init__()
        self.widget = widget

    def compose(self):
        yield self.widget


def test_the_bench_is_one_widget_per_tab(profile):
    app = BenchApp(profile, TRACK, "pd", "sim")

    async def session():
        async with app.run_test(size=(80, 24)):
            tabs = {pane.id: type(pane.children[0]) for pane in app.query(TabPane) if pane.children}
            assert tabs == {
                "run": RunView,
                "train": TrainPanel,
                "device": DevicePanel,
                "controller": ControllerPanel,
                "calibrate": CalibrationPanel,
            }

    asyncio.run(session())


def test_the_run_view_shows_the_moment_and_the_tries_its_messages_bring(profile):
    view = RunView(profile, TRACK, 5)
    frame = SensorFrame(7, 1.5, 0b111, 3, GroundTruth(0.5, -0.25, 1.0, 0.0, 0.0))
    moment = Moment(frame, MotorCommand(7, 0.5, -0.25), 2, 3, 1.5, 0.25)

    async def session():
        async with OneWidget(view).run_test(size=(100, 30)) as pilot:
            assert _text(view, "#episode") == "try 0/5  t   0.00 s  seg 0/8  r +0.000"
            from_a_thread(view, RunView.FrameShown(moment))
            assert await wait_for(pilot, lambda: view.moment is moment, 10)
            assert view.query_one(TrackView).pose == (0.5, -0.25, 1.0)
            assert _text(view, "#episode") == "try 2/5  t   1.50 s  seg 3/8  r +0.250"
            assert _text(view, "#sensors") == "IR ███" + "·" * 29 + " LR"
            motors = _text(view, "#motors")
            assert motors.startswith("L ") and "+0.50  R " in motors and motors.endswith("-0.25")

            class Result:
                direction, segments, time_s, score, end = "ccw", 8, 12.345, 77.5, "complete"

            from_a_thread(view, RunView.TryEnded(1, Result()))
            table = view.query_one("#results", DataTable)
            assert await wait_for(pilot, lambda: table.row_count == 1, 10)
            assert table.get_row_at(0) == ["1", "ccw", "8", "12.35", "77.50", "complete"]
            view.clear()
            assert table.row_count == 0 and view.moment.frame is None

    asyncio.run(session())


def test_the_train_panel_follows_the_progress_its_messages_bring():
    panel = TrainPanel("paper-complex", "paper-train", "sa-miso", 10)
    report = Progress(3, 10, 12.5, 20.0, 0.1, 250_000.0, float("nan"))

    async def session():
        async with OneWidget(panel).run_test(size=(100, 30)) as pilot:
            assert _text(panel, "#training") == (
                "t trains sa-miso for 10 episodes on the batched simulator, track paper-train"
            )
            panel.begin(10, None)
            from_a_thread(panel, TrainPanel.Progressed(report, [1.0, 20.0, 16.5]))
            assert await wait_for(pilot, lambda: panel.progress is report, 10)
            assert panel.curve == [1.0, 20.0, 16.5]
            assert panel.query_one("#progress", ProgressBar).progress == 3
            assert _text(panel, "#training") == (
                "3/10 episodes on the batched simulator, track paper-train\n"
                "mean(3)  12.50  best  20.00  250k steps/s"
            )
            from_a_thread(panel, TrainPanel.TrainingOn("emulator on serial:/dev/pts/9"))
            assert await wait_for(pilot, lambda: panel.robot == "emulator on serial:/dev/pts/9")
            assert _text(panel, "#training").startswith(
                "3/10 episodes on the robot (emulator on serial:/dev/pts/9), track paper-complex"
            )

    asyncio.run(session())


def test_the_training_line_says_where_and_how_long_is_left():
    on_robot = Progress(4, 10, 5.0, 9.0, 0.1, float("nan"), 150.0)
    assert training_line("sa-mimo", 10, "mock:noisy", None, None, "T", "paper-train") == (
        "t trains sa-mimo for 10 episodes on the robot (mock:noisy), track T"
    )
    assert training_line("sa-mimo", 10, None, None, None, "T", "paper-train").endswith(
        "on the batched simulator, track paper-train"
    )
    assert training_line("sa-mimo", 10, "sim", "mock:[x]", on_robot, "T", "P") == (
        "4/10 episodes on the robot (mock:\\[x]), track T\nmean(4)   5.00  best   9.00"
        "  about 2 min left\np pauses and resumes, space stops the motors"
    )


def test_a_runs_state_bubbles_up_from_its_panel_to_the_status_line(profile):
    app = BenchApp(profile, TRACK, "pd", "sim")

    async def session():
        async with app.run_test(size=(80, 24)) as pilot:
            from_a_thread(app.run_view, RunStatus("running", "compiling x"))
            assert await wait_for(pilot, lambda: app.state == "running", 10)
            assert app.message == "compiling x"
            assert _text(app, "#status") == "running  compiling x"
            # the compile note is cleared only while it is the message; a panel's
            # messages arrive in order, so once the second has, the first has too
            from_a_thread(app.train_panel, RunStatus(message="", replacing="compiling y"))
            from_a_thread(app.train_panel, RunStatus("training"))
            assert await wait_for(pilot, lambda: app.state == "training", 10)
            assert app.message == "compiling x"
            from_a_thread(app.train_panel, RunStatus(message="", replacing="compiling x"))
            assert await wait_for(pilot, lambda: app.message == "", 10)
            app.message = "EMERGENCY STOP"
            from_a_thread(app.run_view, RunStatus("stopped", suffix="; p resumes from a.npz"))
            assert await wait_for(pilot, lambda: app.state == "stopped", 10)
            await pilot.pause(0.1)
            assert _text(app, "#status") == "stopped  EMERGENCY STOP; p resumes from a.npz"

    asyncio.run(session())


def test_a_connection_message_redraws_both_device_lines(profile):
    app = BenchApp(profile, TRACK, "pd", "sim")

    async def session():
        async with app.run_test(size=(80, 24)) as pilot:
            ready = "● sim — ready (in-process simulator)"
            assert await wait_for(pilot, lambda: _text(app, "#connection") == ready, 10)
            view = ConnectionView(CONNECTED, "sim", "sim", "robot [7]", "")
            from_a_thread(app, ConnectionChanged(view))
            assert await wait_for(pilot, lambda: app.connection_view == view, 10)
            assert app.train_target == "sim"
            assert _text(app, "#connection") == "● sim — connected: robot [7]"
            assert _text(app, "#connection-detail") == "● sim — connected: robot [7]"

    asyncio.run(session())


def test_the_connection_reports_each_change(profile):
    views = []
    connection = Connection(profile, TRACK, views.append)
    assert connection.connect("sim")
    assert [v.state for v in views][-2:] == [CONNECTING, CONNECTED] and views[-1].spec == "sim"
    assert views[-1].identity == connection.info.identity
    assert not connection.connect("serial:/dev/ttyNOPE7")
    assert views[-1].state == FAILED and "cannot open the port" in views[-1].message
    connection.disconnect()
    assert (views[-1].state, views[-1].identity, views[-1].message) == (DISCONNECTED, None, "")


def test_choosing_a_learner_changes_what_the_train_tab_says_it_trains(profile):
    app = BenchApp(profile, TRACK, "pd", "sim", learner="sa-mimo", episodes=70)

    async def session():
        async with app.run_test(size=(80, 24)) as pilot:
            assert await wait_for(
                pilot, lambda: _text(app, "#training").startswith("t trains sa-mimo for 70"), 10
            )
            assert _text(app, "#agent-status") == "e evaluates pd\nno agent yet: t trains sa-mimo"
            app.query_one("#controller-kind", Select).value = "eps-miso"
            assert await wait_for(
                pilot, lambda: _text(app, "#training").startswith("t trains eps-miso for 70"), 10
            )
            assert _text(app, "#agent-status") == (
                "e evaluates eps-miso (its agent)\nno agent yet: t trains eps-miso"
            )
            app.query_one("#device-kind", Select).value = "emulator"
            assert await wait_for(pilot, lambda: app.train_target == "emulator", 10)
            await pilot.pause(0.1)
            assert "on the robot (emulator)" in _text(app, "#training")

    asyncio.run(session())


def test_an_evaluation_ends_showing_its_last_frame(profile):
    app = BenchApp(profile, TRACK, "pd", "sim", tries=2, speed=float("inf"))

    async def session():
        async with app.run_test(size=(100, 30)) as pilot:
            await pilot.press("e")
            assert await wait_for(pilot, lambda: app.state == "done")
            await pilot.pause(0.1)
            # the frames shown are paced (ten a second), the last one always
            assert app.latest.episode == 2
            assert app.latest.segments == app.results[-1].segments
            assert app.latest.t == pytest.approx(app.results[-1].time_s, abs=0.011)

    asyncio.run(session())


def test_the_pacer_lets_one_through_every_period():
    now = [0.0]
    pacer = Pacer(0.125, clock=lambda: now[0])  # binary fractions: no rounding at the edges
    seen = []
    for k in range(25):
        now[0] = k / 64
        seen.append(pacer.due())
    assert [k for k, due in enumerate(seen) if due] == [0, 8, 16, 24]
