"""The operator judge in the UI: after each try a dialog asks how many
segments the robot completed, as a referee would (hil.eval.referee asks the same
on a terminal)."""

from __future__ import annotations

from textual import on
from textual.app import ComposeResult
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Input, Label

from hil.eval.referee import not_a_count, read_segments
from hil.judge import EpisodeResult


class SegmentsDialog(ModalScreen[int]):
    """Dismissed with the count typed (0..total); Enter on an empty field
    takes the markers' count."""

    DEFAULT_CSS = """
    SegmentsDialog { align: center middle; }
    SegmentsDialog > Vertical { width: 60; height: auto; border: round $warning;
                                background: $surface; padding: 1 2; }
    SegmentsDialog #problem { color: $error; }
    """

    def __init__(self, k: int, result: EpisodeResult, total: int) -> None:
        super().__init__()
        self.k, self.result, self.total = k, result, total
        self.suggested = min(result.marker_segments, total)

    def compose(self) -> ComposeResult:
        r = self.result
        with Vertical():
            yield Label(
                f"Try {self.k} ended: {r.end} after {r.time_s:.2f} s."
                f" The markers counted {r.marker_segments}."
            )
            yield Label(f"Segments completed, 0-{self.total} (Enter: {self.suggested}):")
            yield Input(placeholder=str(self.suggested), id="segments")
            yield Label("", id="problem")

    @on(Input.Submitted)
    def submitted(self, event: Input.Submitted) -> None:
        segments = read_segments(event.value, self.total, self.suggested)
        if segments is not None:
            self.dismiss(segments)
        else:
            self.query_one("#problem", Label).update(not_a_count(event.value, self.total))
