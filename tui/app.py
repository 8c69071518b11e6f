"""`hil tui`: the bench on a terminal.

A view and a remote control over hil: the device and the controller come
from hil.options.setup, the evaluation is hil.eval.tries.evaluate_on_device and the training
hil.train.run, as for `hil eval` and `hil train` (and recorded as they
record), each run in a worker thread; the screen shows what the frames carry.
It holds no logic of its own beyond presentation.

The app is a composition of widgets, one per tab (tui/run_view.py,
tui/train_panel.py, tui/device_panel.py, tui/controller_panel.py,
tui/calibration_panel.py), each holding what it shows as reactive
attributes. The runs' workers (tui/runs.py) tell the screen what happens
with messages (tui/messages.py): the frames and the tries to the Run tab,
the training's reports to the Train tab, and the run's state, the link,
the connection and the recording up to the app, whose reactive attributes
the lines under the tabs (and the Device tab's) are bound to (data_bind).
Nothing is polled; the replay's clock is the one timer.
"""

from __future__ import annotations

import asyncio
import threading
from pathlib import Path
from typing import ClassVar, TypeVar

from textual import on
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal
from textual.reactive import var
from textual.widget import Widget
from textual.widgets import Button, Footer, Header, Input, Select, TabbedContent, TabPane

from devices.world.tracks import resolve_track
from hil.errors import UsageError
from hil.learning.encoding import StateEncoder
from hil.options.arguments import TRAINING_TRACK
from hil.run_log import DEFAULT_FOLDER, default_log_path
from tui.calibration_panel import CalibrationPanel
from tui.connection import CONNECTED, CONNECTING, Connection, ConnectionView
from tui.controller_choice import ControllerChoice
from tui.controller_panel import ControllerPanel
from tui.device_panel import DevicePanel
from tui.device_status import device_status
from tui.messages import ConnectionChanged, LinkUpdated, RecordingUpdated, RunStatus
from tui.playback import Moment, Player, Timeline
from tui.readout import Readout
from tui.readouts import Pacer, RateMeter, escape, link_lines
from tui.run_view import NOTHING, RunView
from tui.runs import RunWorkers
from tui.train_panel import TrainPanel
from tui.training_on_device import DeviceTrainingRun

BUSY = ("running", "training")
W = TypeVar("W", bound=Widget)


class ViewsApp(App):
    """The Run tab's view and the status line, with the run's state."""

    CSS_PATH = "bench.tcss"
    state: var[str] = var("idle")
    message: var[str] = var("")
    status_line: var[str] = var("")
    link: var[str] = var("")  # the link's readout, in the Run and Device tabs

    def __init__(self, profile, track, tries: int) -> None:
        super().__init__()
        self.profile, self.track, self.tries = profile, track, tries
        self._panels: dict[type, Widget] = {}

    def compute_status_line(self) -> str:
        return f"{self.state}  {escape(self.message)}"

    def run_view_widget(self) -> RunView:
        return RunView(self.profile, self.track, self.tries, id="body").data_bind(
            link=ViewsApp.link
        )

    def panel(self, kind: type[W]) -> W:
        """The screen's widget of this kind, found once: its state can still
        be read once the app has closed (a run's results, a benchmark's figure)."""
        found = self._panels.get(kind)
        if found is None:
            found = self._panels[kind] = self.query_one(kind)
        return found

    @property
    def run_view(self) -> RunView:
        return self.panel(RunView)

    @property
    def latest(self) -> Moment:
        """The moment on screen (the Run tab's)."""
        return self.run_view.moment

    def on_run_status(self, status: RunStatus) -> None:
        if status.state is not None:
            self.state = status.state
        if status.message is not None and status.replacing in (None, self.message):
            self.message = status.message
        if status.suffix:
            self.message += status.suffix

    def on_link_updated(self, update: LinkUpdated) -> None:
        self.link = update.text


class BenchApp(RunWorkers, ViewsApp):
    """Connect to a robot, choose a controller, train, run the five-try
    protocol and watch it."""

    TITLE = "hil bench"
    BINDINGS: ClassVar[list[Binding]] = [
        Binding("t", "train", "Train"),
        Binding("e", "evaluate", "Evaluate"),
        Binding("s", "stop", "Stop"),
        # the emergency stop wins over whatever widget has the focus while a run goes
        Binding("space", "emergency_stop", "E-stop", priority=True),
        Binding("c", "connect", "Connect"),
        Binding("d", "disconnect", "Disconnect"),
        Binding("q", "quit", "Quit"),
        # pause and resume a training on a robot (the Train tab says so)
        Binding("p", "pause", "Pause", show=False),
        Binding("1", "show_tab('run')", "Run", show=False),
        Binding("2", "show_tab('train')", "Train", show=False),
        Binding("3", "show_tab('device')", "Device", show=False),
        Binding("4", "show_tab('controller')", "Controller", show=False),
        Binding("5", "show_tab('calibrate')", "Calibrate", show=False),
        Binding("escape", "leave_field", "Leave field", show=False),
    ]
    # the device panel's choice: (the device string it makes, '') or (None, what it lacks)
    selection: var[tuple[str | None, str]] = var((None, ""))
    connection_view: var[ConnectionView] = var(ConnectionView())
    device_line: var[str] = var("")  # under the tabs and in the Device tab
    train_target: var[str | None] = var(None)  # the device `t` would train on
    recording: var[str] = var("")

    def __init__(
        self,
        profile,
        track,
        controller: str = "pd",
        device: str = "sim",
        seed: int = 0,
        tries: int = 5,
        recorder_factory=None,
        speed: float = 1.0,
        learner: str = "sa-mimo",
        episodes: int = 2000,
        train_track=None,
        gains: dict | None = None,
        judge: str | None = None,
        checkpoints: Path = DEFAULT_FOLDER,
        robot_spec: str | None = None,
    ) -> None:
        super().__init__(profile, track, tries)
        # what the calibration starts from: the --robot given (a built-in's name by default)
        self.robot_spec = robot_spec or profile.name
        self.judge = judge  # None: truth where the device sends it, else markers
        self.train_track = train_track or resolve_track(TRAINING_TRACK)
        self.checkpoints = checkpoints  # where a training on a robot keeps its agent
        self.device_run: DeviceTrainingRun | None = None  # the training on a robot, if any
        self.speed = speed  # simulated seconds per wall second (inf: flat out)
        self.device_spec, self.seed = device, seed
        self.choice = ControllerChoice(
            controller if controller in ("p", "pd") else "pd", learner, episodes, gains
        )
        if controller not in ("p", "pd"):
            self.choice.load(controller)
        self.connection = Connection(profile, track, self._connection_changed)
        self.recorder_factory = recorder_factory  # (what) -> Recorder | None
        self.recorder = None  # the current or last run's log
        self.stop_event = threading.Event()
        self.results: list = []
        # the worker's own: the run's panel, its frames and what it shows of them
        self._channel: RunView | TrainPanel | None = None
        self._moment = NOTHING
        self._pacer = Pacer(0.1)  # the frames shown: ten a second
        self.frames_seen = 0
        self.rate = RateMeter()
        self._note = ""  # the first run's compile line, while it is the message

    def compose(self) -> ComposeResult:
        yield Header()
        with TabbedContent(initial="run", id="tabs"):
            with TabPane("Run [1]", id="run"):
                yield self.run_view_widget()
            with TabPane("Train [2]", id="train"):
                yield TrainPanel(
                    self.track.name,
                    self.train_track.name,
                    self.choice.learner_name,
                    self.choice.episodes,
                    id="train-panel",
                ).data_bind(target=BenchApp.train_target)
            with TabPane("Device [3]", id="device"):
                yield DevicePanel(self.device_spec, id="device-panel").data_bind(
                    status=BenchApp.device_line, link=ViewsApp.link
                )
            with TabPane("Controller [4]", id="controller"):
                yield ControllerPanel(self.choice, id="controller-panel")
            with TabPane("Calibrate [5]", id="calibrate"):
                yield CalibrationPanel(self.robot_spec, self.checkpoints, id="calibration-panel")
        yield Readout(id="status").data_bind(text=ViewsApp.status_line)
        with Horizontal(id="info"):
            yield Readout(id="connection").data_bind(text=BenchApp.device_line)
            yield Readout(id="recording").data_bind(text=BenchApp.recording)
        yield Footer(show_command_palette=False)  # ctrl+p still opens it; 80 columns are few

    def on_mount(self) -> None:
        self.sub_title = f"track {self.track.name}, robot {self.profile.name}"
        self.selection = self._selected_device()
        self.link = link_lines(self.connection.link_summary(), None)
        self.recording = self.recording_text()

    # -- what the lines show ---------------------------------------------------
    def compute_device_line(self) -> str:
        v = self.connection_view
        return device_status(*self.selection, v.state, v.spec, v.where, v.identity, v.message)

    def compute_train_target(self) -> str | None:
        """The connected device, else the panel's choice (None while the
        panel's fields do not make a device string)."""
        v = self.connection_view
        return v.spec if v.state == CONNECTED else self.selection[0]

    def on_connection_changed(self, changed: ConnectionChanged) -> None:
        self.connection_view = changed.view

    def on_recording_updated(self, update: RecordingUpdated) -> None:
        self.recording = update.text

    def on_controller_panel_changed(self, changed: ControllerPanel.Changed) -> None:
        panel = self.train_panel
        panel.learner, panel.episodes = changed.learner, changed.episodes

    @on(Select.Changed, "#device-kind, #port")
    @on(Input.Changed, "#address")
    def _panel_changed(self) -> None:
        self.selection = self._selected_device()

    def _selected_device(self) -> tuple[str | None, str]:
        try:
            return self.device_panel.spec(), ""
        except UsageError as exc:
            return None, str(exc)

    @property
    def device_panel(self) -> DevicePanel:
        return self.panel(DevicePanel)

    @property
    def controller_panel(self) -> ControllerPanel:
        return self.panel(ControllerPanel)

    @property
    def train_panel(self) -> TrainPanel:
        return self.panel(TrainPanel)

    @property
    def curve(self) -> list[float]:
        """The learning curve on the Train tab."""
        return self.train_panel.curve

    @property
    def train_progress(self):
        """The training's last report on the Train tab (hil.learning.trainer.Progress)."""
        return self.train_panel.progress

    def check_action(self, action: str, parameters: tuple) -> bool | None:
        # the space bar is an emergency stop only while something runs; else it
        # goes to the focused widget (a checkbox, a field)
        if action == "emergency_stop" and self.state not in BUSY:
            return None
        return True

    def fail(self, exc: Exception) -> None:
        self.state, self.message = "error", str(exc)

    # -- actions ---------------------------------------------------------------
    def action_show_tab(self, tab: str) -> None:
        self.query_one("#tabs", TabbedContent).active = tab

    def action_leave_field(self) -> None:
        self.set_focus(None)

    def action_evaluate(self) -> None:
        if self.state in BUSY or self.connection.state == CONNECTING:
            return
        try:
            self.controller_panel.read_into(self.choice)
            controller = self.choice.controller(self.profile)
            spec = None if self.connection.connected else self.device_panel.spec()
        except UsageError as exc:
            self.fail(exc)
            return
        agent_file = self.choice.agent_path if self.choice.evaluates_agent else None
        self.action_show_tab("run")
        self.stop_event.clear()
        self.results = []
        self.run_view.clear()
        self._moment = NOTHING
        self._channel = self.run_view
        self.state, self.message = "running", ""
        self.run_evaluation(controller, spec, agent_file)

    def action_train(self) -> None:
        """Train the chosen learner: on the batched simulator when the device
        is `sim`, else on the device, episode by episode."""
        if self.state in BUSY or self.connection.state == CONNECTING:
            return
        try:
            self.controller_panel.read_into(self.choice)
            config = self.choice.learner_config()
            target = self.connection.spec if self.connection.connected else self.device_panel.spec()
        except UsageError as exc:
            self.fail(exc)
            return
        if target == "sim":
            self.device_run = None
            self._start_training(None)
            self.run_training(config, self.choice.episodes)
            return
        path = default_log_path("tui", f"{config.name}-{self.track.name}", ".npz", self.checkpoints)
        self.device_run = DeviceTrainingRun(
            config,
            StateEncoder.for_profile(self.profile),
            self.seed,
            self.choice.episodes,
            path,
            self.track,
            self.profile,
        )
        self._resume(None if self.connection.connected else target)

    def action_pause(self) -> None:
        """Pause a training on a robot (the try in progress is driven again),
        or resume a paused or stopped one from its checkpoint."""
        run = self.device_run
        if run is None:
            return
        if self.state == "training":
            run.pause.set()
            self.message = "pausing: the try in progress is cut short and driven again"
        elif self.state in ("paused", "stopped") and run.resumable:
            if self.connection.state == CONNECTING:
                return
            spec = None
            if not self.connection.connected:
                try:
                    spec = self.device_panel.spec()
                except UsageError as exc:
                    self.fail(exc)
                    return
            self._resume(spec)

    def _resume(self, spec: str | None) -> None:
        self._start_training(spec or self.connection.spec or "")
        self.run_device_training(spec)

    def _start_training(self, robot: str | None) -> None:
        """`robot`: the device a training on a robot goes to; None: the batched simulator."""
        self.action_show_tab("train")
        self.stop_event.clear()
        self.train_panel.begin(self.choice.episodes, robot)
        self._channel = self.train_panel
        self.state, self.message = "training", ""

    def action_stop(self) -> None:
        if self.state in BUSY:
            self.stop_event.set()
            self.message = (
                "stopping at the next frame"
                if self.state == "running"
                else "stopping the training at the next report"
            )

    def action_emergency_stop(self) -> None:
        """Zero duty now: the run ends at the next frame and the device is
        commanded to zero on the way out."""
        self.stop_event.set()
        self.message = "EMERGENCY STOP: motors commanded to zero"

    def action_connect(self) -> None:
        if self.state in BUSY or self.connection.state == CONNECTING:
            self.message = "stop the run before changing the device"
            return
        try:
            spec = self.device_panel.spec()
        except UsageError as exc:
            self.fail(exc)
            return
        self.connection.begin(spec)
        self.run_connect(spec)

    def action_disconnect(self) -> None:
        if self.state in BUSY or self.connection.state == CONNECTING:
            self.message = "stop the run before changing the device"
            return
        self.run_connect(None)

    @on(Button.Pressed, "#connect")
    def _connect_pressed(self) -> None:
        self.action_connect()

    @on(Button.Pressed, "#disconnect")
    def _disconnect_pressed(self) -> None:
        self.action_disconnect()

    @on(Button.Pressed, "#load")
    def action_load_agent(self) -> None:
        if self.state in BUSY:
            return
        path = self.controller_panel.agent_file
        try:
            self.choice.load(path)
        except UsageError as exc:
            self.fail(exc)
            return
        self.controller_panel.show_kind(self.choice.kind)
        self.controller_panel.show_choice()
        self.state, self.message = "idle", f"loaded {self.choice.kind} agent from {path.strip()}"

    @on(Button.Pressed, "#save")
    def action_save_agent(self) -> None:
        if self.state in BUSY:
            return
        path = self.controller_panel.agent_file
        try:
            written = self.choice.save(path, self.controller_panel.overwrite)
        except (UsageError, OSError) as exc:
            self.fail(exc)
            return
        self.controller_panel.show_choice()
        self.message = "saved " + " and ".join(str(p) for p in written)

    async def action_quit(self) -> None:
        await self.shut_down()
        self.exit()

    async def on_unmount(self) -> None:
        await self.shut_down()

    async def shut_down(self) -> None:
        """Stop what runs, then release the device (STOP on a wire, the emulator)."""
        self.stop_event.set()
        try:
            await asyncio.wait_for(self.workers.wait_for_complete(), 3.0)
        except TimeoutError:
            pass
        self.connection.disconnect()


class ReplayApp(ViewsApp):
    """A log played back in the bench's views: pause, step, seek, speed."""

    TITLE = "hil bench"
    BINDINGS: ClassVar[list[Binding]] = [
        Binding("p", "pause", "Pause"),
        Binding("full_stop", "step", "Step"),
        Binding("left_square_bracket", "seek(-5)", "-5 s"),
        Binding("right_square_bracket", "seek(5)", "+5 s"),
        Binding("plus", "speed(2)", "Faster"),
        Binding("minus", "speed(0.5)", "Slower"),
        Binding("q", "quit", "Quit"),
    ]

    def __init__(self, profile, track, timeline: Timeline) -> None:
        # the played episodes' recorded ends (training's episodes without frames are not played)
        self.ends = [e.end for e in timeline.episodes if e.end is not None]
        super().__init__(profile, track, tries=len(self.ends))
        self.replay_log = timeline
        self.player = Player(timeline, profile.ts_s)
        self.links = timeline.links  # one per evaluated episode, as logged

    def compose(self) -> ComposeResult:
        yield Header()
        yield self.run_view_widget()
        yield Readout(id="status").data_bind(text=ViewsApp.status_line)
        yield Footer()

    def on_mount(self) -> None:
        self.sub_title = f"replay of {self.replay_log.path.name}"
        self.state = "replay"
        for e in self.ends:
            self.run_view.add_row(
                str(e["try"] if e["try"] is not None else e["episode"]),
                e["direction"],
                e["segments"],
                e["time_s"],
                e["score"],
                e["end"],
            )
        self.set_interval(0.1, self.play)  # the playback's clock
        self.play()

    def play(self) -> None:
        """A tenth of a second of the log: the moment it reaches, and the
        link's statistics logged with its episode."""
        self.player.tick(0.1)
        m = self.player.current
        if m is not None:
            self.run_view.moment = m
            self.message = (
                f"frame {self.player.position + 1}/{len(self.player.moments)}"
                f"  x{self.player.speed:g}" + ("  paused" if self.player.paused else "")
            )
        episode = max(self.latest.episode, 1)
        link = self.links[min(episode, len(self.links)) - 1] if self.links else None
        self.link = link_lines(link, None) if link is not None else "link  none logged (in-process)"

    def action_pause(self) -> None:
        self.player.paused = not self.player.paused

    def action_step(self) -> None:
        self.player.step(1)

    def action_seek(self, seconds: float) -> None:
        self.player.seek(float(seconds))

    def action_speed(self, factor: float) -> None:
        self.player.faster() if float(factor) > 1 else self.player.slower()
