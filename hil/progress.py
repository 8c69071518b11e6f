"""Progress of long work on stderr: one updating line on a terminal, a line
every few seconds otherwise (CI logs), nothing when quiet."""
from __future__ import annotations

import sys
import time


class ProgressLine:
    def __init__(self, quiet: bool = False, every_s: float = 10.0, stream=None) -> None:
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.quiet = quiet
        self.every_s = every_s
        self.last = 0.0
        self.shown = False

    def show(self, text: str, force: bool = False) -> None:
        if self.quiet:
            return
        if self.tty:
            self.stream.write("\r" + text[:200].ljust(100))
            self.stream.flush()
            self.shown = True
            return
        now = time.monotonic()
        if force or now - self.last >= self.every_s:
            self.stream.write(text + "\n")
            self.stream.flush()
            self.last = now

    def done(self) -> None:
        if self.shown and self.tty:
            self.stream.write("\n")
            self.stream.flush()
            self.shown = False


def bar(done: int, total: int, width: int = 24) -> str:
    filled = int(width * done / max(total, 1))
    return "[" + "#" * filled + "-" * (width - filled) + "]"


def duration(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 60}m{seconds % 60:02d}s" if seconds >= 60 else f"{seconds}s"
