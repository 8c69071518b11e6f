"""`hil tui`: the bench on a terminal.

A view and a remote control over hil: the device and the controller come
from hil.setup, the evaluation is hil.evaluation.evaluate_on_device and the training
hil.training_run, as for `hil eval` and `hil train` (and recorded as they
record), each run in a worker thread; the screen shows what the frames carry.
It holds no logic of its own beyond presentation.
"""

from __future__ import annotations

import asyncio
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from textual import on, work
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.css.query import NoMatches
from textual.widgets import (
    Button,
    DataTable,
    Footer,
    Header,
    Input,
    ProgressBar,
    Select,
    Sparkline,
    Static,
    TabbedContent,
    TabPane,
)

from devices.device import DeviceError
from devices.transports.paced import Paced
from devices.world.tracks import resolve_track
from hil import first_run
from hil.errors import UsageError
from hil.eval.tries import JudgeError, evaluate_on_device
from hil.learning.encoding import StateEncoder
from hil.options.arguments import TRAINING_TRACK
from hil.options.log import close_log
from hil.rules import DEVICE_ENDS
from hil.run_log import DEFAULT_FOLDER, RunLog, default_log_path
from hil.train import run as training_run
from hil.train.on_device import ABORTED
from logs.recorder import RecorderError
from tui.calibration_panel import CalibrationPanel
from tui.connection import CONNECTING, Connection
from tui.controller_choice import ControllerChoice
from tui.controller_panel import ControllerPanel
from tui.device_panel import DevicePanel
from tui.device_status import device_status
from tui.drawing import TrackCanvas, duty_bar, sensor_row
from tui.playback import Player, Timeline
from tui.readouts import RateMeter, escape, link_lines, recording_line
from tui.referee_dialog import SegmentsDialog
from tui.start_dialog import StartDialog
from tui.training_on_device import DeviceTrainingRun, describe

BUSY = ("running", "training")


class StopRun(Exception):
    """Raised from the frame hook to end the run at the next frame."""


@dataclass
class Latest:
    """The newest frame, handed from the worker to the screen."""

    frame: object = None
    command: object = None
    segments: int = 0
    t: float = 0.0
    reward: float = 0.0
    episode: int = 0


def run_view() -> ComposeResult:
    """The track beside the live readouts and the results table."""
    with Horizontal(id="body"):
        yield Static(id="track")
        with Vertical(id="side"):
            with Vertical(id="live"):
                yield Static(id="sensors")
                yield Static(id="motors")
                yield Static(id="episode")
                yield Static(id="link")
            yield DataTable(id="results", zebra_stripes=True)


class ViewsApp(App):
    """The live views, fed from `self.latest` ten times a second."""

    CSS_PATH = "bench.tcss"

    def __init__(self, profile, track, tries: int) -> None:
        super().__init__()
        self.profile, self.track, self.tries = profile, track, tries
        self.latest = Latest()
        self.state, self.message = "idle", ""
        self.canvas: TrackCanvas | None = None
        self._shown: dict[str, str] = {}

    def on_mount(self) -> None:
        self.query_one("#live").border_title = "live"
        table = self.query_one("#results", DataTable)
        table.border_title = "tries"
        table.add_columns("try", "dir", "seg", "time", "score", "end")
        self.mounted()
        self.set_interval(0.1, self.refresh_views)  # 10 times a second, whatever runs
        self.refresh_views()

    def mounted(self) -> None:
        """What a subclass sets up once the views exist (Textual would run
        every class's own on_mount, subclass first)."""

    def show(self, selector: str, text: str) -> None:
        """Put `text` in a Static, only when it changed: every update lays
        the screen out again, which costs the training thread its core."""
        if self._shown.get(selector) != text:
            self._shown[selector] = text
            self.query_one(selector, Static).update(text)

    def refresh_views(self) -> None:
        try:
            self.draw()
        except NoMatches:  # the timer can fire once more while the app closes
            return

    def draw(self) -> None:
        track_view = self.query_one("#track", Static)
        size = track_view.content_size
        if size.width and size.height:  # a hidden tab has no size: keep the last picture
            if self.canvas is None or (self.canvas.width, self.canvas.height) != tuple(size):
                self.canvas = TrackCanvas(self.track.centreline(False).xy, size.width, size.height)
            f = self.latest.frame
            pose = (f.truth.x, f.truth.y, f.truth.heading) if f is not None and f.truth else None
            self.show("#track", self.canvas.render(pose))
        f, c = self.latest.frame, self.latest.command
        markers = f"{'L' if f and f.markers & 1 else '-'}{'R' if f and f.markers & 2 else '-'}"
        sensors = sensor_row(f.sensors, self.profile.sensor_count) if f else "·" * 32
        self.show("#sensors", f"IR {sensors} {markers}")
        left, right = (c.left, c.right) if c else (0.0, 0.0)
        self.show(
            "#motors", f"L {duty_bar(left, 10)}{left:+.2f}  R {duty_bar(right, 10)}{right:+.2f}"
        )
        self.show(
            "#episode",
            f"try {self.latest.episode}/{self.tries}  t {self.latest.t:6.2f} s"
            f"  seg {self.latest.segments}/{len(self.track.segments)}"
            f"  r {self.latest.reward:+.3f}",
        )


class BenchApp(ViewsApp):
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
        self.curve: list[float] = []
        self.train_progress = None  # hil.learning.trainer.Progress
        self.checkpoints = checkpoints  # where a training on a robot keeps its agent
        self.device_run: DeviceTrainingRun | None = None  # the training on a robot, if any
        self.training_on = "the batched simulator"
        self.speed = speed  # simulated seconds per wall second (inf: flat out)
        self.device_spec, self.seed = device, seed
        self.choice = ControllerChoice(
            controller if controller in ("p", "pd") else "pd", learner, episodes, gains
        )
        if controller not in ("p", "pd"):
            self.choice.load(controller)
        self.connection = Connection(profile, track)
        self.recorder_factory = recorder_factory  # (what) -> Recorder | None
        self.recorder = None  # the current or last run's log
        self.stop_event = threading.Event()
        self.results: list = []
        self.frames_seen = 0
        self.rate = RateMeter()
        self._curve_shown: list[float] | None = None
        self._selection: tuple[str | None, str] | None = None  # the device panel's choice
        self._curve_at = 0.0
        self._note = ""  # the first run's compile line, while it is the message

    def compose(self) -> ComposeResult:
        yield Header()
        with TabbedContent(initial="run", id="tabs"):
            with TabPane("Run [1]", id="run"):
                yield from run_view()
            with TabPane("Train [2]", id="train"):
                yield Sparkline([], id="curve")
                yield Static(id="training")
                yield ProgressBar(id="progress", total=1)  # determinate: no idle animation
            with TabPane("Device [3]", id="device"):
                yield DevicePanel(self.device_spec, id="device-panel")
            with TabPane("Controller [4]", id="controller"):
                yield ControllerPanel(self.choice, id="controller-panel")
            with TabPane("Calibrate [5]", id="calibrate"):
                yield CalibrationPanel(self.robot_spec, self.checkpoints, id="calibration-panel")
        yield Static(id="status")
        with Horizontal(id="info"):
            yield Static(id="connection")
            yield Static(id="recording")
        yield Footer(show_command_palette=False)  # ctrl+p still opens it; 80 columns are few

    def mounted(self) -> None:
        self.query_one("#curve").border_title = "learning curve: score per episode"
        self.sub_title = f"track {self.track.name}, robot {self.profile.name}"

    @property
    def device_panel(self) -> DevicePanel:
        return self.query_one(DevicePanel)

    @property
    def controller_panel(self) -> ControllerPanel:
        return self.query_one(ControllerPanel)

    def check_action(self, action: str, parameters: tuple) -> bool | None:
        # the space bar is an emergency stop only while something runs; else it
        # goes to the focused widget (a checkbox, a field)
        if action == "emergency_stop" and self.state not in BUSY:
            return None
        return True

    def fail(self, exc: Exception) -> None:
        self.state, self.message = "error", str(exc)

    def _compiling(self, line: str) -> None:
        """The first run's compile, said in the status line until the run shows progress."""
        self.message = self._note = line

    def _compiled(self) -> None:
        if self._note:
            if self.message == self._note:
                self.message = ""
            self._note = ""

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
        self.query_one("#results", DataTable).clear()
        self.latest = Latest()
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
        self.curve, self.train_progress = [], None
        self.query_one("#progress", ProgressBar).update(total=self.choice.episodes, progress=0)
        if target == "sim":
            self.device_run, self.training_on = None, "the batched simulator"
            self._start_training()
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
        self._start_training()
        self.training_on = spec or self.connection.spec or ""
        self.run_device_training(spec)

    def _start_training(self) -> None:
        self.action_show_tab("train")
        self.stop_event.clear()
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

    # -- the workers -----------------------------------------------------------
    @work(thread=True, exclusive=True, group="device")
    def run_connect(self, spec: str | None) -> None:
        """Connect to `spec`, or disconnect (None); blocking, so off the screen's thread."""
        if spec is None:
            self.connection.disconnect()
            self.message = "disconnected"
        elif self.connection.connect(spec):
            self.message = f"connected to {spec}"
        else:
            self.message = f"cannot connect to {spec}"

    @work(thread=True, exclusive=True, group="run")
    def run_training(self, config, episodes: int) -> None:
        try:
            with first_run.announcing(first_run.TRAINER, self._compiling):
                self._train(config, episodes)
        except RecorderError as exc:  # the log failed (disk full, ...): say so, stay up
            self.fail(exc)

    @work(thread=True, exclusive=True, group="run")
    def run_device_training(self, spec: str | None) -> None:
        try:
            with first_run.announcing(first_run.SIMULATOR, self._compiling):
                self._train_on_device(spec)
        except RecorderError as exc:
            self.fail(exc)

    @work(thread=True, exclusive=True, group="run")
    def run_evaluation(self, controller, spec: str | None, agent_file: Path | None) -> None:
        try:
            with first_run.announcing(first_run.SIMULATOR, self._compiling):
                self._evaluate(controller, spec, agent_file)
        except RecorderError as exc:
            self.fail(exc)

    def _train(self, config, episodes: int) -> None:
        """hil train's training run, one agent, reporting ten times a second,
        recorded as hil train records it."""
        encoder = StateEncoder.for_profile(self.profile)
        try:
            recorder = self.recorder = (
                self.recorder_factory(f"{config.name}-{self.train_track.name}")
                if self.recorder_factory
                else None
            )
        except UsageError as exc:  # the log cannot be written (--log exists, ...)
            self.fail(exc)
            return
        trainer = training_run.make_trainer(
            self.profile,
            self.train_track,
            [config],
            [self.seed],
            episodes,
            encoder,
            training_run.DEFAULT_LOG_FRAMES if recorder is not None else None,
        )

        def progress(p) -> None:
            if self.stop_event.is_set():
                raise StopRun
            self._compiled()
            self.train_progress = p
            self.curve = trainer.curve(0).score.tolist()

        try:
            outcome = training_run.train(
                trainer,
                recorder,
                progress,
                report_every_s=0.1,
                stop=(StopRun,),
                say=self._compiling,
            )
            meta = training_run.agent_meta(
                self.profile, self.train_track, encoder, episodes, outcome.interrupted, "hil tui"
            )
            label = f"{config.name}-trained"
            agent = trainer.agent(0, meta)
            if recorder is not None:
                training_run.attach_agent(recorder, f"{label}.npz", agent)
        finally:
            close_log(recorder)
        self.state = "stopped" if outcome.interrupted else "trained"
        done = int(trainer.agents.episode[0])
        labels = (self.train_track.direction_label(False), self.train_track.direction_label(True))
        self.choice.adopt(agent, label, trainer.curve(0), labels)
        self.call_from_thread(self.controller_panel.show_kind, config.name)
        self.message = (
            f"{config.name}: {done} episodes on {self.train_track.name};"
            f" e evaluates it, save writes it" + "".join(f"; {w}" for w in outcome.warnings)
        )

    def _train_on_device(self, spec: str | None) -> None:
        """hil train --device's run on the connected device (connecting to
        `spec` first), recorded as it records, until done, paused or stopped."""
        conn, run = self.connection, self.device_run
        if spec is not None and not conn.connect(spec):
            self.state, self.message = "error", conn.message
            return
        self.training_on = conn.where or ""
        recorder = run_log = None
        done = False
        try:
            recorder = self.recorder = (
                self.recorder_factory(f"{run.config.name}-{self.track.name}")
                if self.recorder_factory
                else None
            )
            if recorder is not None:
                run_log = RunLog(recorder)
                conn.set_tap(run_log.wire)
            ask = self._ask_start if conn.info.operator else None
            done = run.run(
                conn.device,
                conn.spec,
                self.judge,
                run_log,
                ask,
                self._on_frame_trained,
                self.stop_event,
                self._on_attempt,
            )
        except (DeviceError, UsageError, JudgeError, ValueError) as exc:
            self.fail(exc)
            return
        finally:
            self._close_log(recorder, run_log)
        if run.training.done:
            self.choice.adopt(
                run.agent(),
                f"{run.config.name}-on-device",
                run.training.curve(),
                run.training.labels,
            )
            self.call_from_thread(self.controller_panel.show_kind, run.config.name)
        last = run.last
        if last is not None and not last.learned and last.result.end != ABORTED:
            conn.lost(last.result.detail)
            self.state, self.message = "error", f"link lost: {last.result.detail}"
        elif done:
            self.state, self.message = (
                "trained",
                (
                    f"{run.config.name}: {run.training.done}"
                    f" episodes on {conn.spec}; agent"
                    f" {run.checkpoint}; e evaluates it"
                ),
            )
        elif self.stop_event.is_set():
            self.state = "stopped"
            self.message = (
                f"{self.message}; p resumes from {run.checkpoint}"
                if run.resumable
                else self.message
            )
        else:
            self.state, self.message = (
                "paused",
                (f"paused after {run.training.done} episodes; p resumes from {run.checkpoint}"),
            )

    def _close_log(self, recorder, run_log) -> None:
        """Untap the link and close the run's log; a log of no episode is removed."""
        self.connection.set_tap(None)
        discard = run_log is not None and run_log.episode == 0
        close_log(recorder, discard)
        if discard:
            self.recorder = None

    def _on_frame_trained(self, frame, command, state, reward) -> None:
        self.frames_seen += 1
        if self._note:
            self._compiled()
        run = self.device_run
        self.latest = Latest(
            frame, command, int(state.segments[0]), float(state.t[0]), reward, run.training.done + 1
        )

    def _on_attempt(self, attempt) -> None:
        run = self.device_run
        self.curve, self.train_progress = run.curve, run.progress
        if not attempt.learned and not run.pause.is_set() and not self.stop_event.is_set():
            self.message = describe(attempt)

    def _ask_start(self, episode: int, direction: str) -> bool:
        """The operator's start, as a dialog; the training's thread waits
        for it (a stop ends the wait; Escape pauses)."""
        answered, go = self._ask(StartDialog(episode, self.choice.episodes, direction))
        if answered and not go:
            self.device_run.pause.set()
        return bool(answered and go)

    def _evaluate(self, controller, spec: str | None, agent_file: Path | None) -> None:
        conn = self.connection
        if spec is not None and not conn.connect(spec):
            self.state, self.message = "error", conn.message
            return
        recorder = run_log = None
        device = conn.device
        if conn.spec == "sim" and self.speed != float("inf"):
            device = Paced(device, self.speed)  # the simulator at a pace to be watched
        try:
            recorder = self.recorder = (
                self.recorder_factory(f"{controller.name}-{self.track.name}")
                if self.recorder_factory
                else None
            )
            run_log = None
            if recorder is not None:
                run_log = RunLog(recorder)
                conn.set_tap(run_log.wire)
            evaluate_on_device(
                device,
                controller,
                self.profile,
                self.track,
                self.tries,
                self.seed,
                self.judge,
                run_log,
                conn.spec,
                agent_file,
                self._on_try,
                self._on_frame,
                self._ask_segments,
            )
            finished = "done"
        except StopRun:
            finished = "stopped"
        except (DeviceError, UsageError, JudgeError, ValueError) as exc:
            self.fail(exc)
            finished = None
        finally:
            self._close_log(recorder, run_log)
        if finished is not None:  # only once the log is closed and whole
            self.state = finished
        if (
            finished == "done"
            and recorder is not None
            and conn.spec != "sim"
            and getattr(controller, "name", "") in ("p", "pd")
        ):
            # a P or PD run on the robot: what the calibration panel fits to
            self.call_from_thread(self.query_one(CalibrationPanel).add_log, recorder.path)
        lost = [r for r in self.results if r.end in DEVICE_ENDS]
        if lost:
            conn.lost(lost[0].detail)
            self.state, self.message = "error", f"{lost[0].end}: {lost[0].detail}"

    def _on_frame(self, frame, command, state, reward) -> None:
        if self.stop_event.is_set():
            raise StopRun
        self.frames_seen += 1
        if self._note:
            self._compiled()
        if command is None:
            self.latest.episode += 1
        self.latest = Latest(
            frame, command, int(state.segments[0]), float(state.t[0]), reward, self.latest.episode
        )

    def _ask_segments(self, k: int, result) -> int:
        """The operator judge's question, as a dialog; the evaluation's thread
        waits for the answer (a stop ends the wait and the run)."""
        answered, segments = self._ask(SegmentsDialog(k, result, len(self.track.segments)))
        if not answered:
            raise StopRun
        return segments

    def _ask(self, dialog) -> tuple[bool, object]:
        """Show `dialog` from a worker thread and wait for its answer:
        (True, answer), or (False, None) once a stop closes it unanswered."""
        answer: list = []
        given = threading.Event()

        def take(value) -> None:
            answer.append(value)
            given.set()

        self.call_from_thread(self.push_screen, dialog, take)
        while not given.wait(0.1):
            if self.stop_event.is_set():
                self.call_from_thread(self.pop_screen)
                return False, None
        return True, answer[0]

    def _on_try(self, k: int, result) -> None:
        self.results.append(result)
        self.call_from_thread(self._add_result, k, result)
        if result.end in DEVICE_ENDS:  # the next tries would only wait for a dead link
            raise StopRun

    def _add_result(self, k: int, r) -> None:
        self.query_one("#results", DataTable).add_row(
            str(k), r.direction, f"{r.segments}", f"{r.time_s:.2f}", f"{r.score:.2f}", r.end
        )
        if len(self.results) == self.tries:
            best = max(range(len(self.results)), key=lambda i: self.results[i].score)
            self.message = f"best score {self.results[best].score:.2f} (try {best + 1}) ★"

    # -- drawing ---------------------------------------------------------------
    def train_target(self) -> str | None:
        """The device `t` would train on: the connected one, else the panel's
        choice (None while the panel's fields do not make a device string)."""
        if self.connection.connected:
            return self.connection.spec
        try:
            return self.device_panel.spec()
        except UsageError:
            return None

    def _selected_device(self) -> tuple[str | None, str]:
        """(the device string the panel makes, '') or (None, what it lacks)."""
        try:
            return self.device_panel.spec(), ""
        except UsageError as exc:
            return None, str(exc)

    @on(Select.Changed)
    @on(Input.Changed)
    def _panel_changed(self) -> None:
        # worked out again at the next draw, not ten times a second: making the
        # device string reads the table of transports (ms, the training's GIL)
        self._selection = None

    def training_line(self, p) -> str:
        """What trains where, and how far it is."""
        on_device = self.device_run is not None
        where = (
            f"on the robot ({escape(self.training_on)}), track {self.track.name}"
            if on_device
            else f"on the batched simulator, track {self.train_track.name}"
        )
        if p is None:
            target = self.train_target()
            if target not in (None, "sim") and not on_device:
                where = f"on the robot ({escape(target)}), track {self.track.name}"
            return (
                f"t trains {self.choice.learner_name} for {self.choice.episodes} episodes {where}"
            )
        done = f"{p.episodes_done}/{p.episodes_total} episodes {where}"
        if p.episodes_done:
            done += f"\nmean({min(p.episodes_done, 100)}) {p.recent_mean:6.2f}  best {p.best:6.2f}"
        if on_device:
            left = (
                f"  about {p.eta_s / 60:.0f} min left"
                if p.eta_s == p.eta_s and p.eta_s >= 60
                else f"  about {p.eta_s:.0f} s left"
                if p.eta_s == p.eta_s
                else ""
            )
            return done + left + "\np pauses and resumes, space stops the motors"
        return done + f"  {p.steps_per_s / 1e3:,.0f}k steps/s"

    def draw(self) -> None:
        super().draw()
        conn = self.connection
        rate = self.rate.update(self.frames_seen) if self.state == "running" else None
        link = link_lines(conn.link_summary(), rate)
        self.show("#link", link)
        identity = conn.info.identity if conn.info else None
        if self._selection is None:  # the device panel's choice changed
            self._selection = self._selected_device()
        # one line for the device, on the main screen and in the Device tab alike
        status = device_status(
            *self._selection, conn.state, conn.spec, conn.where, identity, conn.message
        )
        self.show("#connection", status)
        self.show("#connection-detail", status)
        self.show("#link-detail", link)
        # a new list each report; twice a second is enough for a curve, and
        # drawing it costs the training thread the interpreter lock
        now = time.monotonic()
        if self.curve is not self._curve_shown and (
            now - self._curve_at >= 0.5 or self.state not in BUSY
        ):
            self._curve_shown, self._curve_at = self.curve, now
            self.query_one("#curve", Sparkline).data = self.curve[-400:]
        p = self.train_progress
        self.show("#training", self.training_line(p))
        if p is not None:
            self.query_one("#progress", ProgressBar).update(progress=p.episodes_done)
        c = self.choice
        agent = (
            f"agent: {c.agent.config.name} ({c.agent_label}, seed {c.agent.seed})"
            if c.agent is not None
            else f"no agent yet: t trains {c.learner_name}"
        )
        what = f"e evaluates {c.kind}{' (its agent)' if c.evaluates_agent else ''}"
        self.show("#agent-status", f"{what}\n{escape(agent)}")
        rec = self.recorder
        if rec is not None:
            size = rec.size if rec.path is not None and rec.path.exists() else None
            self.show("#recording", recording_line(rec.path, size, rec.messages, not rec.closed))
        else:
            self.show(
                "#recording", "not recording" if self.recorder_factory is None else "no log yet"
            )
        self.show("#status", f"{self.state}  {escape(self.message)}")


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
        super().__init__(profile, track, tries=0)
        self.replay_log = timeline
        self.player = Player(timeline, profile.ts_s)
        self.links = timeline.links  # one per evaluated episode, as logged
        # the played episodes' recorded ends (training's episodes without frames are not played)
        ends = [e.end for e in timeline.episodes if e.end is not None]
        self.tries = len(ends)
        self.ends = ends
        self.state = "replay"

    def compose(self) -> ComposeResult:
        yield Header()
        yield from run_view()
        yield Static(id="status")
        yield Footer()

    def mounted(self) -> None:
        self.sub_title = f"replay of {self.replay_log.path.name}"
        table = self.query_one("#results", DataTable)
        for e in self.ends:
            table.add_row(
                str(e["try"] if e["try"] is not None else e["episode"]),
                e["direction"],
                str(e["segments"]),
                f"{e['time_s']:.2f}",
                f"{e['score']:.2f}",
                e["end"],
            )

    def draw(self) -> None:
        self.player.tick(0.1)
        m = self.player.current
        if m is not None:
            self.latest = Latest(m.frame, m.command, m.segments, m.t, m.reward, m.episode)
            self.message = (
                f"frame {self.player.position + 1}/{len(self.player.moments)}"
                f"  x{self.player.speed:g}" + ("  paused" if self.player.paused else "")
            )
        super().draw()
        episode = max(self.latest.episode, 1)
        link = self.links[min(episode, len(self.links)) - 1] if self.links else None
        self.show(
            "#link",
            link_lines(link, None) if link is not None else "link  none logged (in-process)",
        )
        self.show("#status", f"{self.state}  {self.message}")

    def action_pause(self) -> None:
        self.player.paused = not self.player.paused

    def action_step(self) -> None:
        self.player.step(1)

    def action_seek(self, seconds: float) -> None:
        self.player.seek(float(seconds))

    def action_speed(self, factor: float) -> None:
        self.player.faster() if float(factor) > 1 else self.player.slower()
