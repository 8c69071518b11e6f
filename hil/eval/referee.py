"""The operator judge on a terminal: after each try a person, as a referee
would, says how many segments the robot completed."""

from __future__ import annotations

import sys
from typing import TextIO

from hil.eval.tries import JudgeError
from hil.judge import EpisodeResult


def ask_segments(
    k: int,
    result: EpisodeResult,
    total: int,
    answer: TextIO | None = None,
    prompt: TextIO | None = None,
) -> int:
    """Ask until the answer is a count between 0 and `total`; Enter takes
    what the markers counted. End of input (a closed stdin) is refused: a
    verdict nobody gave is not recorded as one."""
    answer = answer or sys.stdin  # looked up now: a test or a caller may swap them
    prompt = prompt or sys.stderr
    suggested = min(result.marker_segments, total)
    while True:
        print(
            f"try {k} ended: {result.end} after {result.time_s:.2f} s; the markers counted"
            f" {result.marker_segments}. Segments completed, 0-{total} [{suggested}]: ",
            end="",
            file=prompt,
            flush=True,
        )
        line = answer.readline()
        if not line:
            raise JudgeError(
                f"no answer for try {k}: the operator judge needs a person at the terminal"
            )
        segments = read_segments(line, total, suggested)
        if segments is not None:
            return segments
        print(not_a_count(line, total), file=prompt)


def read_segments(text: str, total: int, suggested: int) -> int | None:
    """A person's answer as segments completed: '' takes `suggested`; None
    for anything but a count between 0 and `total`."""
    text = text.strip()
    if not text:
        return suggested
    return int(text) if text.isdigit() and int(text) <= total else None


def not_a_count(text: str, total: int) -> str:
    return f"'{text.strip()}' is not a count of segments between 0 and {total}"


def terminal_referee(total: int):
    """A referee (hil.eval.tries.Referee) asking on this terminal."""
    return lambda k, result: ask_segments(k, result, total)
