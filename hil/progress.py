"""Progress of long work on stderr, drawn by rich: on a terminal one line that
fits its width (what, a bar, done/total, the rate in the work's own unit, the
time so far and the time left), redrawn at most four times a second (a
redraw costs rich about 3 ms: benchmarks/progress_overhead.py); into a
pipe or a CI log a plain line every few seconds; nothing when quiet."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

from rich.console import Console
from rich.progress import (
    BarColumn,
    Progress,
    ProgressColumn,
    Task,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Column
from rich.text import Text

MB = 1e6


def duration(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 60}m{seconds % 60:02d}s" if seconds >= 60 else f"{seconds}s"


def amount(x: float) -> str:
    """A count as a person reads it: 1,234, or 12.3 for a share of a unit (MB)."""
    return f"{x:,.0f}" if float(x).is_integer() or abs(x) >= 100 else f"{x:,.1f}"


def rate(per_s: float | None, unit: str) -> str:
    if per_s is None:
        return f"- {unit}/s"
    digits = 0 if per_s >= 100 else 1 if per_s >= 1 else 2
    return f"{per_s:,.{digits}f} {unit}/s"


class _Done(ProgressColumn):
    def render(self, task: Task) -> Text:
        total = "" if task.total is None else f"/{amount(task.total)}"
        return Text(amount(task.completed) + total)


class _Rate(ProgressColumn):
    def __init__(self, unit: str) -> None:
        self.unit = unit
        super().__init__(table_column=Column(no_wrap=True))

    def render(self, task: Task) -> Text:
        return Text(rate(task.speed, self.unit))


class _Left(TimeRemainingColumn):
    def render(self, task: Task) -> Text:
        return Text("") if task.total is None else super().render(task)  # no total, no end


def _columns(unit: str) -> list[ProgressColumn]:
    # the bar and the extra text give way first on a narrow terminal; the
    # rest never wraps (a wrapped line no longer updates in place)
    fixed = Column(no_wrap=True)
    columns = [
        TextColumn("{task.description}", table_column=fixed),
        # plain colours: rich's own green is drawn grey, as the bar's back, on
        # a 16-colour terminal
        BarColumn(
            bar_width=None,
            complete_style="magenta",
            finished_style="green",
            table_column=Column(ratio=1, min_width=8),
        ),
        _Done(table_column=fixed),
        _Rate(unit),
        TimeElapsedColumn(table_column=fixed),
        _Left(table_column=fixed),
        TextColumn(
            "{task.fields[info]}", table_column=Column(no_wrap=True, overflow="ellipsis", ratio=2)
        ),
    ]
    return columns


class ProgressDisplay:
    """The progress of one long piece of work, of `total` units (None: not
    known, or not yet: no time left then), on `console` (default: stderr).
    `update` is cheap enough for a hot loop: it draws at most every
    `refresh_s`. Nothing shows before `delay_s` (a short piece of work needs
    no progress). Use it as a context manager: on a terminal the display
    hides the cursor until it is closed. `clock`: for tests."""

    def __init__(
        self,
        description: str,
        total: float | None = None,
        unit: str = "episodes",
        quiet: bool = False,
        console: Console | None = None,
        every_s: float = 10.0,
        refresh_s: float = 0.25,
        delay_s: float = 0.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if console is None:
            tty = sys.stderr.isatty()
            console = Console(stderr=True, force_terminal=tty, force_interactive=tty)
        self.console, self.quiet, self.unit, self.clock = console, quiet, unit, clock
        self.terminal = console.is_terminal
        self.every_s, self.refresh_s = every_s, refresh_s
        # stdout on the same terminal: what the program prints goes above the line
        self.progress = Progress(
            *_columns(unit),
            console=console,
            get_time=clock,
            auto_refresh=False,
            transient=False,
            expand=True,
            redirect_stdout=self.terminal and sys.stdout.isatty(),
            redirect_stderr=self.terminal,
        )
        self.task = self.progress.add_task(description, total=total, info="")
        self.shown_from = clock() + delay_s
        self.last_draw = self.last_line = -float("inf")
        self.live = False
        self.latest = None  # the last update, not drawn yet
        self.unprinted = False  # figures drawn that no plain line has shown

    def update(
        self, done: float, total: float | None = None, info: str = "", force: bool = False
    ) -> None:
        """`done` units so far (of `total`, if it changed); `info`, a short
        text after the figures; `force`: show it now (a plain line too)."""
        if self.quiet:
            return
        self.latest = (done, total, info)
        now = self.clock()
        if force or (now - self.last_draw >= self.refresh_s and now >= self.shown_from):
            self._draw(now, force)

    def _draw(self, now: float, force: bool) -> None:
        done, total, info = self.latest
        self.last_draw, self.latest = now, None
        self.progress.update(
            self.task, completed=done, info=info, **({} if total is None else {"total": total})
        )
        if self.terminal:
            if self.live:
                self.progress.refresh()
            else:
                self.progress.start()  # drawn once as it starts
                self.live = True
        elif force or now - self.last_line >= self.every_s:
            self.last_line, self.unprinted = now, False
            self._print(self.line())
        else:
            self.unprinted = True

    def line(self) -> str:
        """The display as one plain line: what a pipe or a log gets."""
        task = self.progress.tasks[0]
        done = amount(task.completed)
        parts = [
            f"{task.description}: {done} {self.unit}"
            if task.total is None
            else f"{task.description}: {done}/{amount(task.total)} {self.unit}"
            f" ({100 * task.completed / max(task.total, 1e-9):.0f}%)",
            rate(task.speed, self.unit),
            f"{duration(task.elapsed or 0.0)} so far",
        ]
        if task.total is not None:
            left = task.time_remaining
            parts.append("- left" if left is None else f"{duration(left)} left")
        return " | ".join(parts + ([task.fields["info"]] if task.fields["info"] else []))

    def say(self, text: str) -> None:
        """A line of its own (a new stage of the work), above the display."""
        if not self.quiet:
            self._print(text)

    def _print(self, text: str) -> None:
        # as it is: no wrapping, no colours, no [markup] or :emoji: read in it
        self.console.print(text, soft_wrap=True, highlight=False, markup=False, emoji=False)

    def close(self) -> None:
        """The last figures, left on the screen or in the log (if any were
        shown: a piece of work over within `delay_s` shows nothing)."""
        shown = self.live or self.last_line > -float("inf")
        if shown and self.latest is not None:
            self._draw(self.clock(), force=True)
        elif shown and self.unprinted:
            self.last_line, self.unprinted = self.clock(), False
            self._print(self.line())
        if self.live:
            self.progress.stop()
            self.live = False

    def __enter__(self) -> ProgressDisplay:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class ReadingProgress:
    """How far the reading of one or more logs has got, in MB, with the
    messages and episodes so far (a log is read front to back)."""

    def __init__(
        self, total_bytes: int, quiet: bool = False, delay_s: float = 1.0, **options
    ) -> None:
        """`options`: ProgressDisplay's (console, clock, ...)."""
        self.before = 0  # bytes of the logs already read
        self.display = ProgressDisplay(
            "reading", total_bytes / MB, "MB", quiet, delay_s=delay_s, **options
        )

    def next_file(self, size: int) -> None:
        self.before += size

    def show(self, name: str, position: int, messages: int, episodes: int) -> None:
        self.display.update(
            (self.before + position) / MB,
            info=f"{name}: {messages:,} messages, {episodes:,} episodes",
        )

    def close(self) -> None:
        self.display.close()

    def __enter__(self) -> ReadingProgress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
