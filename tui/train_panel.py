"""The Train tab: what `t` trains and where, the learning curve (score per
episode, as in Fig. 6), the progress line and bar. It owns them as reactive
attributes; a training's worker posts its progress here as messages."""

from __future__ import annotations

import time

from textual.app import ComposeResult
from textual.containers import Vertical
from textual.message import Message
from textual.reactive import var
from textual.timer import Timer
from textual.widgets import ProgressBar, Sparkline

from hil.learning.trainer import Progress
from tui.readout import Readout
from tui.readouts import escape

CURVE_EVERY_S = 0.5  # drawing the curve costs the training thread the interpreter lock


def time_left(eta_s: float) -> str:
    if eta_s != eta_s:  # not known yet
        return ""
    return f"  about {eta_s / 60:.0f} min left" if eta_s >= 60 else f"  about {eta_s:.0f} s left"


def training_line(
    learner: str,
    episodes: int,
    target: str | None,
    robot: str | None,
    progress: Progress | None,
    track: str,
    train_track: str,
) -> str:
    """What trains where, and how far it is. `target`: the device `t` would
    train on (None while the device panel makes none); `robot`: the device
    a training on a robot runs (or ran) on, None for the batched simulator."""
    where = (
        f"on the robot ({escape(robot)}), track {track}"
        if robot is not None
        else f"on the batched simulator, track {train_track}"
    )
    p = progress
    if p is None:
        if target not in (None, "sim") and robot is None:
            where = f"on the robot ({escape(target)}), track {track}"
        return f"t trains {learner} for {episodes} episodes {where}"
    done = f"{p.episodes_done}/{p.episodes_total} episodes {where}"
    if p.episodes_done:
        done += f"\nmean({min(p.episodes_done, 100)}) {p.recent_mean:6.2f}  best {p.best:6.2f}"
    if robot is not None:
        return done + time_left(p.eta_s) + "\np pauses and resumes, space stops the motors"
    return done + f"  {p.steps_per_s / 1e3:,.0f}k steps/s"


class TrainPanel(Vertical):
    learner: var[str] = var("sa-mimo")
    episodes: var[int] = var(2000)
    target: var[str | None] = var("sim")  # bound to the app's
    robot: var[str | None] = var(None)
    progress: var[Progress | None] = var(None, always_update=True)
    curve: var[list[float]] = var(list, always_update=True)
    line: var[str] = var("")

    class Progressed(Message):
        """A training's report: its progress and the curve so far (a new list)."""

        def __init__(self, progress: Progress | None, curve: list[float]) -> None:
            super().__init__()
            self.progress, self.curve = progress, curve

    class TrainingOn(Message):
        """The device a training on a robot runs on, once connected."""

        def __init__(self, robot: str) -> None:
            super().__init__()
            self.robot = robot

    def __init__(self, track: str, train_track: str, learner: str, episodes: int, **kwargs) -> None:
        super().__init__(**kwargs)
        self.track, self.train_track = track, train_track
        self.set_reactive(TrainPanel.learner, learner)
        self.set_reactive(TrainPanel.episodes, episodes)
        self._curve_at = 0.0
        self._curve_later: Timer | None = None

    def compose(self) -> ComposeResult:
        yield Sparkline([], id="curve")
        yield Readout(id="training").data_bind(text=TrainPanel.line)
        yield ProgressBar(id="progress", total=1)  # determinate: no idle animation

    def on_mount(self) -> None:
        self.query_one("#curve").border_title = "learning curve: score per episode"

    def compute_line(self) -> str:
        return training_line(
            self.learner,
            self.episodes,
            self.target,
            self.robot,
            self.progress,
            self.track,
            self.train_track,
        )

    def begin(self, episodes: int, robot: str | None) -> None:
        """A training starts (or resumes, on a robot): no curve, no progress yet."""
        self.robot, self.curve, self.progress = robot, [], None
        self.query_one("#progress", ProgressBar).update(total=episodes, progress=0)

    def watch_progress(self, p: Progress | None) -> None:
        if p is not None:
            self.query_one("#progress", ProgressBar).update(progress=p.episodes_done)

    def watch_curve(self) -> None:
        # at most twice a second; the newest curve is drawn once the half second is up
        wait = self._curve_at + CURVE_EVERY_S - time.monotonic()
        if wait <= 0:
            self.draw_curve()
        elif self._curve_later is None:
            self._curve_later = self.set_timer(wait, self.draw_curve)

    def draw_curve(self) -> None:
        self._curve_later, self._curve_at = None, time.monotonic()
        self.query_one("#curve", Sparkline).data = self.curve[-400:]

    def on_train_panel_progressed(self, message: Progressed) -> None:
        message.stop()
        self.progress, self.curve = message.progress, message.curve

    def on_train_panel_training_on(self, message: TrainingOn) -> None:
        message.stop()
        self.robot = message.robot
