"""What a command printed on stderr, less the first run's compile line.

On a machine whose numba cache is empty (a fresh clone, CI), the first
command of a test session that compiles a kernel says so in one line before
the compile (hil/first_run.py), even when it then stops on a bad option.
The tests that hold an error to one line allow exactly that line beside it."""

import re

FIRST_RUN = re.compile(r"(hil [\w-]+: )?compiling .+ \(first run, about \d+ s; cached after\)")


def error_lines(err: str) -> list[str]:
    lines = err.strip().splitlines()
    kept = [line for line in lines if not FIRST_RUN.fullmatch(line)]
    assert len(lines) - len(kept) <= 1, err
    return kept
