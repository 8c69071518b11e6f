"""`hil tui`: the bench on a terminal.

A view and a remote control over hil: it runs the same five-try protocol as
`hil eval` (hil.episode.five_tries), in a worker thread, and shows what the
frames carry. It holds no logic of its own beyond presentation.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass

from textual import work
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.css.query import NoMatches
from textual.containers import Horizontal, Vertical
from textual.widgets import DataTable, Footer, Header, ProgressBar, Sparkline, Static

from devices.device import DeviceError
from devices.tracks import resolve_track
from hil import setup
from hil.controllers.q_agent import QController
from hil.learning.encoding import StateEncoder
from hil.learning.learners import learner
from hil.learning.trainer import BatchTrainer
from hil.episode import five_tries
from hil.rules import ArrayGeometry, EpisodeRules
from hil.run_log import RunLog
from tui.drawing import TrackCanvas, duty_bar, sensor_row
from tui.playback import Player, timeline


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


class BenchApp(App):
    """Drive the robot through the five-try protocol and watch it."""

    CSS_PATH = "bench.tcss"
    TITLE = "hil bench"
    BINDINGS = [Binding("t", "train", "Train"), Binding("e", "evaluate", "Evaluate"),
                Binding("s", "stop", "Stop"),
                # the emergency stop wins over whatever widget has the focus
                Binding("space", "emergency_stop", "E-stop", priority=True),
                Binding("q", "quit", "Quit")]


    def __init__(self, profile, track, controller: str = "pd", device: str = "sim", seed: int = 0,
                 tries: int = 5, recorder_factory=None, speed: float = 1.0,
                 learner: str = "sa-mimo", episodes: int = 2000, train_track=None) -> None:
        super().__init__()
        self.player: Player | None = None
        self.learner_name, self.episodes = learner, episodes
        self.train_track = train_track or resolve_track("paper-train")
        self.curve: list[float] = []
        self.train_progress = None      # hil.learning.trainer.Progress
        self.trained_agent = None
        self.speed = speed              # simulated seconds per wall second (inf: flat out)
        self._clock = None
        self.profile, self.track = profile, track
        self.controller_spec, self.device_spec = controller, device
        self.seed, self.tries = seed, tries
        self.recorder_factory = recorder_factory      # () -> Recorder | None
        self.stop_event = threading.Event()
        self.latest = Latest()
        self.results: list = []
        self.state = "idle"
        self.message = ""
        self.log_path = None
        self.canvas: TrackCanvas | None = None

    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal(id="body"):
            yield Static(id="track")
            with Vertical(id="side"):
                yield Static(id="sensors", classes="panel")
                yield Static(id="motors", classes="panel")
                yield Static(id="episode", classes="panel")
                yield DataTable(id="results", zebra_stripes=True)
        with Horizontal(id="learning"):
            yield Sparkline([], id="curve")
            yield Static(id="training")
        yield ProgressBar(id="progress", total=1)          # determinate: no idle animation
        yield Static(id="status")
        yield Footer()

    def on_mount(self) -> None:
        table = self.query_one("#results", DataTable)
        table.add_columns("try", "dir", "seg", "time", "score", "end")
        self.sub_title = (f"{self.controller_spec} on {self.track.name}, device {self.device_spec}")
        self.set_interval(0.1, self.refresh_views)       # 10 times a second, whatever runs
        self.refresh_views()

    # -- actions ---------------------------------------------------------------
    def action_evaluate(self) -> None:
        if self.state == "running":
            return
        self.stop_event.clear()
        self.results = []
        self.query_one("#results", DataTable).clear()
        self.state, self.message = "running", ""
        self.run_evaluation()

    def action_train(self) -> None:
        if self.state in ("running", "training"):
            return
        self.stop_event.clear()
        self.curve = []
        self.state, self.message = "training", ""
        self.query_one("#progress", ProgressBar).update(total=self.episodes, progress=0)
        self.run_training()

    def action_stop(self) -> None:
        if self.state in ("running", "training"):
            self.stop_event.set()
            self.message = "stopping at the next frame" if self.state == "running" else \
                "stopping the training at the next report"

    def action_emergency_stop(self) -> None:
        """Zero duty now: the run ends at the next frame and the device is
        commanded to zero on the way out."""
        self.stop_event.set()
        self.message = "EMERGENCY STOP: motors commanded to zero"

    # -- the workers -----------------------------------------------------------
    @work(thread=True, exclusive=True)
    def run_training(self) -> None:
        """hil train's trainer, one agent, reporting ten times a second."""
        config = learner(self.learner_name)
        encoder = StateEncoder.for_profile(self.profile)
        trainer = BatchTrainer(self.profile, self.train_track, [config], [self.seed],
                               self.episodes, encoder)

        def progress(p) -> None:
            if self.stop_event.is_set():
                raise StopRun
            self.train_progress = p
            self.curve = trainer.curve(0).score.tolist()

        try:
            trainer.run(progress, report_every_s=0.1)
            self.state = "trained"
        except StopRun:
            self.state = "stopped"
        self.trained_agent = trainer.agent(0, {"track": self.train_track.name, "from": "hil tui"})
        self.controller_spec = f"trained {config.name}"
        self.message = (f"{config.name}: {trainer.agents.episode[0]} episodes on"
                        f" {self.train_track.name}; e evaluates it")


    @work(thread=True, exclusive=True)
    def run_evaluation(self) -> None:
        recorder = self.recorder_factory() if self.recorder_factory else None
        try:
            controller = (QController(self.trained_agent, label=self.controller_spec)
                          if self.trained_agent is not None
                          else setup.controller(self.controller_spec, self.profile))
            device = setup.device(self.device_spec, self.profile, self.track)
            rules = EpisodeRules.for_run(self.track, self.profile)
            geometry = ArrayGeometry.of(self.profile)
            run_log = RunLog(recorder) if recorder is not None else None
            if run_log is not None:
                device.tap = run_log.wire
                self.log_path = recorder.path
            with device:
                if run_log is not None:
                    run_log.begin(self.profile, self.track, rules, geometry, controller.config(),
                                  self.device_spec, self.seed)
                five_tries(device, controller, rules, geometry, self.track, self.tries,
                           self.seed, on_try=self._on_try, run_log=run_log,
                           on_frame=self._on_frame)
            self.state = "done"
        except StopRun:
            self.state = "stopped"
        except (DeviceError, setup.UsageError, ValueError) as exc:
            self.state, self.message = "error", str(exc)
        finally:
            if recorder is not None:
                recorder.close()

    def _on_frame(self, frame, command, state, reward) -> None:
        if self.stop_event.is_set():
            raise StopRun
        if command is None:
            self.latest.episode += 1
            self._clock = (time.monotonic(), frame.t_s)
        elif self.speed != float("inf") and self.device_spec == "sim":
            # the simulator would run far faster than life: pace it to be watched
            wall0, t0 = self._clock
            ahead = (frame.t_s - t0) / self.speed - (time.monotonic() - wall0)
            if ahead > 0:
                time.sleep(ahead)
        self.latest = Latest(frame, command, int(state.segments[0]), float(state.t[0]), reward,
                             self.latest.episode)

    def _on_try(self, k: int, result) -> None:
        self.results.append(result)
        self.call_from_thread(self._add_result, k, result)

    def _add_result(self, k: int, r) -> None:
        self.query_one("#results", DataTable).add_row(
            str(k), r.direction, f"{r.segments}", f"{r.time_s:.2f}", f"{r.score:.2f}", r.end)
        if len(self.results) == self.tries:
            best = max(range(len(self.results)), key=lambda i: self.results[i].score)
            self.message = f"best score {self.results[best].score:.2f} (try {best + 1}) ★"

    # -- drawing ---------------------------------------------------------------
    def refresh_views(self) -> None:
        try:
            track_view = self.query_one("#track", Static)
        except NoMatches:           # the timer can fire once more while the app closes
            return
        if self.player is not None:
            self.player.tick(0.1)
            m = self.player.current
            if m is not None:
                self.latest = Latest(m.frame, m.command, m.segments, m.t, m.reward, m.episode)
                total = len(self.player.moments)
                self.message = (f"frame {self.player.position + 1}/{total}  x{self.player.speed:g}"
                                + ("  paused" if self.player.paused else ""))
        size = track_view.content_size
        if self.canvas is None or (self.canvas.width, self.canvas.height) != (size.width, size.height):
            self.canvas = TrackCanvas(self.track.centreline(False).xy, size.width, size.height)
        f, c = self.latest.frame, self.latest.command
        pose = (f.truth.x, f.truth.y, f.truth.heading) if f is not None and f.truth else None
        track_view.update(self.canvas.render(pose))
        self.query_one("#sensors", Static).update(
            "sensors  " + (sensor_row(f.sensors, self.profile.sensor_count) if f else "·" * 32)
            + f"\nmarkers  {'L' if f and f.markers & 1 else '-'} {'R' if f and f.markers & 2 else '-'}")
        left = c.left if c else 0.0
        right = c.right if c else 0.0
        self.query_one("#motors", Static).update(
            f"left  {duty_bar(left)} {left:+.2f}\nright {duty_bar(right)} {right:+.2f}")
        self.query_one("#episode", Static).update(
            f"episode {self.latest.episode}/{self.tries}  t {self.latest.t:6.2f} s"
            f"  segments {self.latest.segments}/{len(self.track.segments)}"
            f"\nreward {self.latest.reward:+.3f}")
        self.query_one("#curve", Sparkline).data = self.curve[-400:] or [0.0]
        p = self.train_progress
        self.query_one("#training", Static).update(
            "learning curve (score per episode)" if p is None else
            f"{p.episodes_done}/{p.episodes_total} episodes  mean(100) {p.recent_mean:6.2f}"
            f"  best {p.best:6.2f}  {p.steps_per_s / 1e3:,.0f}k steps/s")
        if p is not None:
            self.query_one("#progress", ProgressBar).update(progress=p.episodes_done)
        rec = f" | log {self.log_path}" if self.log_path else ""
        self.query_one("#status", Static).update(f"{self.state}{rec}  {self.message}")


class ReplayApp(BenchApp, inherit_bindings=False):
    """A log played back in the bench's views: pause, step, seek, speed."""

    BINDINGS = [Binding("p", "pause", "Pause"), Binding("full_stop", "step", "Step"),
                Binding("left_square_bracket", "seek(-5)", "-5 s"),
                Binding("right_square_bracket", "seek(5)", "+5 s"),
                Binding("plus", "speed(2)", "Faster"), Binding("minus", "speed(0.5)", "Slower"),
                Binding("q", "quit", "Quit")]

    def __init__(self, profile, track, log) -> None:
        super().__init__(profile, track, "replay", "log")
        self.replay_log = log
        self.player = Player(timeline(log), profile.ts_s)

    def on_mount(self) -> None:
        super().on_mount()
        self.state = "replay"
        self.sub_title = f"replay of {self.replay_log.path.name}"
        table = self.query_one("#results", DataTable)
        for e in self.replay_log.topic("/episode"):
            if e["event"] == "end":
                table.add_row(str(e["try"] if e["try"] is not None else e["episode"]),
                              e["direction"], str(e["segments"]), f"{e['time_s']:.2f}",
                              f"{e['score']:.2f}", e["end"])

    def action_pause(self) -> None:
        self.player.paused = not self.player.paused

    def action_step(self) -> None:
        self.player.step(1)

    def action_seek(self, seconds: float) -> None:
        self.player.seek(float(seconds))

    def action_speed(self, factor: float) -> None:
        self.player.faster() if float(factor) > 1 else self.player.slower()
