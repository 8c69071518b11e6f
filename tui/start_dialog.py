"""The operator's start in the UI: before each training episode on a robot
that a person starts, a dialog asks for it to be placed at the start facing
the drawn direction (hil train --device asks the same on a terminal)."""

from __future__ import annotations

from typing import ClassVar

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Label


class StartDialog(ModalScreen[bool]):
    """Dismissed with True (Enter: drive the episode) or False (Escape:
    pause the training; nothing of this episode has been driven)."""

    BINDINGS: ClassVar[list[Binding]] = [
        Binding("enter", "go", "Start"),
        Binding("escape", "pause", "Pause"),
    ]
    DEFAULT_CSS = """
    StartDialog { align: center middle; }
    StartDialog > Vertical { width: 64; height: auto; border: round $warning;
                             background: $surface; padding: 1 2; }
    """

    def __init__(self, episode: int, total: int, direction: str) -> None:
        super().__init__()
        self.episode, self.total, self.direction = episode, total, direction

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Label(
                f"Episode {self.episode}/{self.total}: place the robot at the start"
                f" facing {self.direction}."
            )
            yield Label(
                "Enter, then the robot's start button, drives it; Escape pauses the training."
            )

    def action_go(self) -> None:
        self.dismiss(True)

    def action_pause(self) -> None:
        self.dismiss(False)
