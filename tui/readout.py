"""A line (or a few) of text on the screen, held as a reactive attribute:
bound to the state it shows (Textual's data_bind), it redraws when that
state changes and only then (every update lays the screen out again, which
costs a training thread the interpreter lock).

The TUI's widgets hold their state in Textual's `var`: a reactive attribute
that calls its watchers but does not repaint its widget by itself. A panel
repainted repaints all it holds (the learning curve's 400 bars too), so a
panel leaves the showing to its children, and a Readout to its update()."""

from __future__ import annotations

from textual.reactive import var
from textual.widgets import Static


class Readout(Static):
    text: var[str] = var("")

    def watch_text(self, text: str) -> None:
        self.update(text)
