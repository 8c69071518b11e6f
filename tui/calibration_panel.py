"""The calibration panel: `hil calibrate` on the logs of the P and PD runs
this session recorded on the connected robot (and any others typed in), the
fit's progress while it runs, then its report and the profile it wrote."""

from __future__ import annotations

import glob
from datetime import datetime
from pathlib import Path

from textual import work
from textual.app import ComposeResult
from textual.containers import Horizontal, VerticalScroll
from textual.message import Message
from textual.reactive import reactive
from textual.widgets import Button, Input, Label, Static

from devices.world.config import ConfigError
from hil.calibration.fields import DEFAULT_FIT
from hil.calibration.session import fit_and_write, prepare, report_text
from hil.errors import UsageError
from hil.files import OutputError
from logs.reader import LogError


def typed_logs(text: str) -> list[Path]:
    """The logs typed into the field: paths or globs, split on spaces; a
    pattern that matches nothing is an error naming it."""
    out = []
    for word in text.split():
        found = sorted(glob.glob(word)) if any(c in word for c in "*?[") else [word]
        if not found:
            raise UsageError(f"{word}: no log matches")
        out.extend(Path(p) for p in found)
    return out


class CalibrationPanel(VerticalScroll):
    logs: reactive[tuple[Path, ...]] = reactive(tuple)
    status: reactive[str] = reactive("")
    report: reactive[str] = reactive("")
    running: reactive[bool] = reactive(False)

    class LogRecorded(Message):
        """A P or PD evaluation on the robot closed its log (posted by its worker)."""

        def __init__(self, path: Path) -> None:
            super().__init__()
            self.path = path

    def __init__(self, robot: str, folder: Path, **kwargs) -> None:
        super().__init__(**kwargs)
        self.robot, self.folder = robot, Path(folder)
        self.written: Path | None = None

    def compose(self) -> ComposeResult:
        yield Static(id="calibration-logs", classes="detail")
        with Horizontal(classes="row"):
            yield Label("more logs", classes="label")
            yield Input(
                placeholder="LOG.mcap ... (globs too)", compact=True, id="calibration-extra"
            )
        with Horizontal(classes="row"):
            yield Label("fit", classes="label")
            yield Input(placeholder=",".join(DEFAULT_FIT), compact=True, id="calibration-fit")
            yield Button("calibrate", id="run-calibration", compact=True)
        yield Static(id="calibration-status", classes="detail")
        yield Static(id="calibration-report")

    def on_mount(self) -> None:
        self.watch_logs(self.logs)

    def watch_logs(self, logs: tuple[Path, ...]) -> None:
        names = ", ".join(p.name for p in logs[-3:])
        self.query_one("#calibration-logs", Static).update(
            f"P and PD runs recorded on the robot this session: {len(logs)}"
            + (
                f" ({'..., ' if len(logs) > 3 else ''}{names})"
                if logs
                else " (evaluate P or PD on the robot with e, at two or three base duties)"
            )
            + f"; fitted from {self.robot}"
        )

    def watch_status(self, text: str) -> None:
        self.query_one("#calibration-status", Static).update(text)

    def watch_report(self, text: str) -> None:
        self.query_one("#calibration-report", Static).update(text)

    def watch_running(self, running: bool) -> None:
        self.query_one("#run-calibration", Button).disabled = running

    def add_log(self, path: Path) -> None:
        """A log of a P or PD evaluation on the robot, just closed."""
        self.logs = (*self.logs, Path(path))

    def on_calibration_panel_log_recorded(self, message: LogRecorded) -> None:
        message.stop()
        self.add_log(message.path)

    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "run-calibration":
            event.stop()
            self.start()

    def start(self) -> None:
        try:
            logs = [*self.logs, *typed_logs(self.query_one("#calibration-extra", Input).value)]
        except UsageError as exc:
            self.status = f"cannot calibrate: {exc}"
            return
        if not logs:
            self.status = (
                "cannot calibrate: no logs yet: evaluate P or PD on the robot (e), or"
                " type the logs of such runs"
            )
            return
        fit = self.query_one("#calibration-fit", Input).value.strip() or None
        self.running, self.report = True, ""
        self.status = f"calibrating {self.robot} from {len(logs)} log(s)..."
        self.calibrate(logs, fit)

    @work(thread=True, exclusive=True, group="calibration")
    def calibrate(self, logs: list[Path], fit: str | None) -> None:
        set_status = lambda text: self.app.call_from_thread(setattr, self, "status", text)  # noqa: E731
        try:
            prepared = prepare(self.robot, logs, fit)
            self.folder.mkdir(parents=True, exist_ok=True)
            out = (
                self.folder
                / f"{datetime.now():%Y%m%d-%H%M%S}-calibrated-{prepared.base.profile.name}.toml"
            )
            cal = fit_and_write(
                prepared,
                out,
                progress=lambda n, rms: set_status(
                    f"calibrating: simulation {n}, residual RMS {rms:.2f}"
                ),
            )
        except (UsageError, LogError, ConfigError, OutputError) as exc:
            set_status(f"cannot calibrate: {exc}")
        else:
            self.written = out
            self.app.call_from_thread(
                setattr,
                self,
                "report",
                f"{report_text(cal)}\nprofile: {out}\nuse it: hil tui --robot {out}",
            )
            set_status(f"calibrated from {cal.tries} tries")
        finally:
            self.app.call_from_thread(setattr, self, "running", False)
