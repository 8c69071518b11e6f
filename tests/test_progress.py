"""The progress display (hil/progress.py): plain lines with the rate and the
time left into a pipe, one line that fits the terminal and updates in place
on a terminal, nothing when quiet. Time is a fake clock the tests advance."""

import io
import re

from rich.console import Console

from hil.progress import MB, ProgressDisplay, ReadingProgress

# what a terminal is sent besides text: colours, and moves of the cursor or erasures
COLOUR = re.compile(r"\x1b\[[0-9;]*m")
MOVE = re.compile(r"\r|\n|\x1b\[[0-9;?]*[A-Za-z]")


class Clock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def plain_console() -> Console:
    return Console(file=io.StringIO(), force_terminal=False, width=80)


def terminal(width: int = 80) -> Console:
    return Console(file=io.StringIO(), force_terminal=True, width=width, record=True)


def ten_a_second(display: ProgressDisplay, clock: Clock, seconds: int, info: str = "") -> None:
    """10 units done each second, for `seconds` seconds, an update every 0.5 s."""
    for half in range(2 * seconds + 1):
        display.update(5 * half, info=info)
        clock.t += 0.5
    clock.t -= 0.5


def test_into_a_pipe_a_line_every_few_seconds_with_the_rate_and_the_time_left():
    clock, console = Clock(), plain_console()
    display = ProgressDisplay(
        "training", 100, "episodes", console=console, every_s=2.0, clock=clock
    )
    ten_a_second(display, clock, 5, info="best 78.80")
    display.close()
    lines = console.file.getvalue().splitlines()
    # t = 0 (at once), 2, 4, and at close the figures at the end (t = 5)
    assert lines == [
        "training: 0/100 episodes (0%) | - episodes/s | 0s so far | - left | best 78.80",
        "training: 20/100 episodes (20%) | 10.0 episodes/s | 2s so far | 8s left | best 78.80",
        "training: 40/100 episodes (40%) | 10.0 episodes/s | 4s so far | 6s left | best 78.80",
        "training: 50/100 episodes (50%) | 10.0 episodes/s | 5s so far | 5s left | best 78.80",
    ]


def test_the_rate_leaves_out_the_time_before_the_first_update():
    # compiling the kernels takes the first 60 s; the rate is the work's own
    clock, console = Clock(), plain_console()
    display = ProgressDisplay("training", 2000, console=console, every_s=0.0, clock=clock)
    clock.t += 60
    display.update(100)
    clock.t += 4
    display.update(900)
    assert (
        console.file.getvalue().splitlines()[-1]
        == "training: 900/2,000 episodes (45%) | 200 episodes/s | 1m04s so far | 6s left"
    )


def test_an_unknown_total_shows_the_count_and_the_rate_but_no_time_left():
    clock, console = Clock(), plain_console()
    with ProgressDisplay(
        "calibrating", None, "simulations", console=console, every_s=0.0, clock=clock
    ) as display:
        for k in range(4):
            display.update(30 * k, info="residual RMS 1.25")
            clock.t += 1
    assert (
        console.file.getvalue().splitlines()[-1]
        == "calibrating: 90 simulations | 30.0 simulations/s | 3s so far | residual RMS 1.25"
    )


def test_updates_closer_than_the_refresh_are_drawn_once_and_the_last_at_close():
    clock, console = Clock(), plain_console()
    display = ProgressDisplay(
        "sweep", 1000, "points", console=console, every_s=0.0, refresh_s=0.1, clock=clock
    )
    for k in range(1000):  # 1000 updates in 0.05 s: only the first is drawn
        display.update(k)
        clock.t += 0.00005
    display.close()
    lines = console.file.getvalue().splitlines()
    assert [line.split(" |")[0] for line in lines] == [
        "sweep: 0/1,000 points (0%)",
        "sweep: 999/1,000 points (100%)",
    ]


def test_a_short_piece_of_work_within_the_delay_shows_nothing():
    clock = Clock()
    for console in (plain_console(), terminal()):
        display = ProgressDisplay("reading", 10, "MB", console=console, delay_s=1.0, clock=clock)
        display.update(5)
        clock.t += 0.5
        display.update(10)
        display.close()
        assert console.file.getvalue() == ""


def rendered_lines(console: Console) -> list[str]:
    """What the terminal shows on each redraw: the text between the cursor moves."""
    return [part for part in MOVE.split(COLOUR.sub("", console.file.getvalue())) if part.strip()]


def test_on_an_80_column_terminal_one_line_that_fits_updates_in_place_with_rate_and_eta():
    clock, console = Clock(), terminal(80)
    display = ProgressDisplay("training", 2000, "episodes", console=console, clock=clock)
    ten_a_second(display, clock, 5, info="mean(last 100) 78.80, best 79.10, T 0.01, 434k steps/s")
    raw = console.file.getvalue()
    assert "\n" not in raw  # updated in place: no line fed yet
    display.close()
    assert console.file.getvalue().count("\n") == 1  # the last figures stay, one line
    lines = rendered_lines(console)
    assert len(lines) >= 5
    for line in lines:
        assert len(line) <= 80, line
    last = lines[-1]
    assert "training" in last and "50/2,000" in last
    assert "10.0 episodes/s" in last
    assert "0:00:05" in last  # elapsed
    assert "0:03:15" in last  # left: 1950 episodes at 10 a second
    assert "━" in last  # the bar


def test_a_narrow_terminal_gives_way_in_the_bar_and_the_extra_text_not_in_the_figures():
    clock, console = Clock(), terminal(60)
    with ProgressDisplay("training", 2000, "episodes", console=console, clock=clock) as display:
        ten_a_second(display, clock, 5, info="mean(last 100) 78.80, best 79.10, T 0.01")
    for line in rendered_lines(console):
        assert len(line) <= 60, line
    last = rendered_lines(console)[-1]
    assert "50/2,000" in last and "10.0 episodes/s" in last and "0:03:15" in last


def test_say_prints_a_line_above_the_display():
    clock, console = Clock(), terminal(80)
    with ProgressDisplay("training", 10, console=console, clock=clock) as display:
        display.update(1)
        display.say("driving P and PD")
        clock.t += 1
        display.update(2)
    assert "driving P and PD" in rendered_lines(console)


def test_quiet_prints_nothing_on_a_terminal_or_into_a_pipe():
    clock = Clock()
    for console in (plain_console(), terminal()):
        with ProgressDisplay(
            "training", 100, console=console, quiet=True, every_s=0.0, clock=clock
        ) as display:
            display.say("a stage")
            ten_a_second(display, clock, 3)
        assert console.file.getvalue() == ""


def test_reading_counts_megabytes_over_several_logs_and_names_the_one_being_read():
    clock, console = Clock(), plain_console()
    with ReadingProgress(
        int(30 * MB), delay_s=0.0, console=console, every_s=0.0, clock=clock
    ) as reading:
        reading.show("a.mcap", 0, 0, 0)
        clock.t += 1
        reading.show("a.mcap", int(10 * MB), 5_000, 12)
        reading.next_file(int(10 * MB))
        clock.t += 1
        reading.show("b.mcap", int(5 * MB), 7_500, 20)
    assert console.file.getvalue().splitlines()[-1] == (
        "reading: 15/30 MB (50%) | 5.0 MB/s | 2s so far | 3s left | b.mcap: 7,500 messages,"
        " 20 episodes"
    )
