"""The Run tab's view, shared by the bench and the replay: the track with
the robot on it, the live readouts (sensors, duties, the try, the link) and
the table of tries. It owns the moment on screen (a reactive attribute);
a run's worker posts it the newest moment and each try's end as messages."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.css.query import NoMatches
from textual.message import Message
from textual.reactive import var
from textual.widgets import DataTable, Static

from tui.drawing import TrackCanvas, duty_bar, sensor_row
from tui.playback import Moment
from tui.readout import Readout

NOTHING = Moment(None, None, 0, 0, 0.0, 0.0)  # no frame yet


def sensors_line(frame, sensor_count: int) -> str:
    """The sensor array lit as it reads, and the marker bits (L, R)."""
    markers = f"{'L' if frame and frame.markers & 1 else '-'}{'R' if frame and frame.markers & 2 else '-'}"
    sensors = sensor_row(frame.sensors, sensor_count) if frame else "·" * 32
    return f"IR {sensors} {markers}"


def motors_line(command) -> str:
    left, right = (command.left, command.right) if command else (0.0, 0.0)
    return f"L {duty_bar(left, 10)}{left:+.2f}  R {duty_bar(right, 10)}{right:+.2f}"


def try_line(m: Moment, tries: int, segments: int) -> str:
    return (
        f"try {m.episode}/{tries}  t {m.t:6.2f} s  seg {m.segments}/{segments}  r {m.reward:+.3f}"
    )


class TrackView(Static):
    """The track in braille dots, the robot an arrow where it drives (from
    the frames' ground truth). A hidden tab has no size: it keeps its picture."""

    pose: var[tuple[float, float, float] | None] = var(None)

    def __init__(self, track, **kwargs) -> None:
        super().__init__(**kwargs)
        self.track = track
        self.canvas: TrackCanvas | None = None

    def watch_pose(self) -> None:
        self.draw()

    def on_resize(self) -> None:
        self.draw()

    def on_show(self) -> None:  # the robot may have moved while the tab was hidden
        self.draw()

    def draw(self) -> None:
        size = self.content_size
        if not (size.width and size.height):
            return
        if self.canvas is None or (self.canvas.width, self.canvas.height) != tuple(size):
            self.canvas = TrackCanvas(self.track.centreline(False).xy, size.width, size.height)
        self.update(self.canvas.render(self.pose))


class RunView(Horizontal):
    moment: var[Moment] = var(NOTHING, always_update=True)
    link: var[str] = var("")  # bound to the app's: the link's readout

    class FrameShown(Message):
        """The newest moment of the run (posted ten times a second at most)."""

        def __init__(self, moment: Moment) -> None:
            super().__init__()
            self.moment = moment

    class TryEnded(Message):
        """Try `k` (from 1) ended with `result` (hil.eval.episode's)."""

        def __init__(self, k: int, result) -> None:
            super().__init__()
            self.k, self.result = k, result

    def __init__(self, profile, track, tries: int, **kwargs) -> None:
        super().__init__(**kwargs)
        self.profile, self.track, self.tries = profile, track, tries

    def compose(self) -> ComposeResult:
        yield TrackView(self.track, id="track")
        with Vertical(id="side"):
            with Vertical(id="live"):
                yield Readout(id="sensors")
                yield Readout(id="motors")
                yield Readout(id="episode")
                yield Readout(id="link").data_bind(text=RunView.link)
            yield DataTable(id="results", zebra_stripes=True)

    def on_mount(self) -> None:
        self.query_one("#live").border_title = "live"
        table = self.query_one("#results", DataTable)
        table.border_title = "tries"
        table.add_columns("try", "dir", "seg", "time", "score", "end")
        self.watch_moment(self.moment)

    def watch_moment(self, m: Moment) -> None:
        f = m.frame
        truth = f.truth if f is not None else None
        try:
            track = self.query_one(TrackView)
            sensors = self.query_one("#sensors", Readout)
            motors = self.query_one("#motors", Readout)
            episode = self.query_one("#episode", Readout)
        except NoMatches:
            # set while the view is composed or taken down: on_mount shows the latest
            return
        track.pose = (truth.x, truth.y, truth.heading) if truth else None
        sensors.text = sensors_line(f, self.profile.sensor_count)
        motors.text = motors_line(m.command)
        episode.text = try_line(m, self.tries, len(self.track.segments))

    def on_run_view_frame_shown(self, message: FrameShown) -> None:
        message.stop()
        self.moment = message.moment

    def on_run_view_try_ended(self, message: TryEnded) -> None:
        message.stop()
        r = message.result
        self.add_row(str(message.k), r.direction, r.segments, r.time_s, r.score, r.end)

    def add_row(self, k: str, direction: str, segments, time_s, score, end: str) -> None:
        self.query_one("#results", DataTable).add_row(
            k, direction, f"{segments}", f"{time_s:.2f}", f"{score:.2f}", end
        )

    def clear(self) -> None:
        """A new run: no tries, no frame."""
        self.query_one("#results", DataTable).clear()
        self.moment = NOTHING
