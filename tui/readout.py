"""A line (or a few) of text on the screen, held as a reactive attribute:
bound to the state it shows (Textual's data_bind), it redraws when that
state changes and only then (every update lays the screen out again, which
costs a training thread the interpreter lock)."""

from __future__ import annotations

from textual.reactive import reactive
from textual.widgets import Static


class Readout(Static):
    text: reactive[str] = reactive("")

    def watch_text(self, text: str) -> None:
        self.update(text)
