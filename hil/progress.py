"""Progress of long work on stderr: one updating line on a terminal, a line
every few seconds otherwise (CI logs), nothing when quiet."""
from __future__ import annotations

import shutil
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
            # one column short of the terminal's width, read each time (it may
            # be resized): a line as wide as the terminal wraps, and a wrapped
            # line no longer updates in place
            width = max(shutil.get_terminal_size((80, 24)).columns - 1, 20)
            self.stream.write("\r" + text[:width].ljust(width))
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


class ReadingProgress:
    """How far the reading of one or more logs has got: messages, episodes
    and the time left, from the bytes read (a log is read front to back)."""

    def __init__(self, line: ProgressLine, total_bytes: int, every_s: float = 0.2,
                 after_s: float = 1.0) -> None:
        self.line, self.total = line, max(total_bytes, 1)
        self.before = 0                 # bytes of the logs already read
        self.started = time.monotonic()
        # nothing for a read shorter than after_s: a small log needs no progress
        self.every_s, self.last = every_s, self.started + after_s - every_s

    def next_file(self, size: int) -> None:
        self.before += size

    def show(self, name: str, position: int, messages: int, episodes: int) -> None:
        now = time.monotonic()
        if now - self.last < self.every_s:
            return
        self.last = now
        done = self.before + position
        elapsed = now - self.started
        left = elapsed * (self.total - done) / done if done > 0 else 0.0
        self.line.show(f"  reading {name} {bar(done, self.total)} {100 * done / self.total:3.0f}%"
                       f"  {messages:,} messages, {episodes:,} episodes, {duration(left)} left")
