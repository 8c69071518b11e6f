"""The installed console entry point, run as a user runs it (issue 27): the
`hil` script beside this Python, from a folder that is not the checkout.

The terminal UI runs under a real pseudo-terminal: Textual's run_test would
run the app in this process, where a stylesheet missing from the install
never gets read from the install's own folder.
"""

from __future__ import annotations

import argparse
import fcntl
import os
import re
import runpy
import select
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import pytest

HIL = Path(sys.executable).parent / "hil"
ROWS, COLUMNS = 30, 100
# ANSI control sequences (CSI, OSC, two-byte escapes): what is left is the text shown
CONTROL = re.compile(rb"\x1b\[[0-?]*[ -/]*[@-~]|\x1b\][^\x07\x1b]*(?:\x07|\x1b\\)|\x1b[ -/]*[0-~]")
# the main screen is up once its title, its first tab and its quit key are drawn
MAIN_SCREEN = ("hil bench", "Run [1]", "Quit")
# the first run compiles numba's kernels (tens of seconds on a loaded machine)
SLOW_S = 600


def hil() -> str:
    if not HIL.is_file():
        pytest.fail(
            f"no {HIL}: the tests run against an install of hil, as the README's test"
            " command makes",
            pytrace=False,
        )
    return str(HIL)


def subcommands() -> list[str]:
    from hil.cli import build_parser

    (sub,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    return list(sub.choices)


def test_the_installed_script_starts(tmp_path):
    done = subprocess.run(
        [hil(), "--help"], cwd=tmp_path, capture_output=True, text=True, timeout=SLOW_S, check=False
    )
    assert done.returncode == 0 and done.stderr == "", done.stderr
    assert done.stdout.startswith("usage: hil "), done.stdout


def test_every_command_helps_through_the_installed_script(monkeypatch, capsys):
    # the script's own code, run here: a process apiece would add a second
    # of imports each (the test above starts it as a process); the commands
    # are listed after conftest's fixture has put the user's config aside
    names = subcommands()
    assert "eval" in names and "tui" in names
    for name in names:
        monkeypatch.setattr(sys, "argv", [hil(), name, "--help"])
        with pytest.raises(SystemExit) as exited:
            runpy.run_path(hil(), run_name="__main__")
        out, err = capsys.readouterr()
        assert exited.value.code == 0 and err == "", (
            f"hil {name} --help: {exited.value.code}\n{err}"
        )
        assert out.startswith(f"usage: hil {name} "), f"hil {name} --help:\n{out}"


def test_eval_runs_a_try_from_the_installed_script(tmp_path):
    done = subprocess.run(
        [hil(), "eval", "--tries", "1"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=SLOW_S,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr, done.stderr
    lines = done.stdout.splitlines()
    header = [i for i, line in enumerate(lines) if line.split()[:2] == ["try", "direction"]]
    assert header, done.stdout
    row = lines[header[0] + 1].split()
    assert row[0] == "1" and len(row) == len(lines[header[0]].split()) - 1, done.stdout
    # the table's score is the best of one try (the header's "time [s]" is two words)
    assert f"best score {row[4]} (try 1 of 1)" in done.stdout, done.stdout
    assert len(list((tmp_path / "runs").glob("*.mcap"))) == 1  # and it recorded the try


class Terminal:
    """A pseudo-terminal of ROWS x COLUMNS and what was written to it, as text."""

    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        fcntl.ioctl(self.slave, termios.TIOCSWINSZ, struct.pack("HHHH", ROWS, COLUMNS, 0, 0))
        self.written = b""
        self.closed = False

    @property
    def text(self) -> str:
        return CONTROL.sub(b"", self.written).decode("utf-8", "replace")

    def read(self, wait_s: float) -> None:
        if self.closed or not select.select([self.master], [], [], wait_s)[0]:
            return
        try:
            chunk = os.read(self.master, 65536)
        except OSError:  # EIO: every process holding the terminal has ended
            chunk = b""
        self.written += chunk
        self.closed = not chunk

    def wait_for(self, condition, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                return False
            self.read(0.1)
        return True


def test_tui_shows_its_main_screen_and_quits_from_the_installed_script(tmp_path):
    terminal = Terminal()
    env = {**os.environ, "TERM": "xterm-256color", "COLUMNS": str(COLUMNS), "LINES": str(ROWS)}
    tui = subprocess.Popen(
        [hil(), "tui", "--no-log"],
        cwd=tmp_path,
        env=env,
        stdin=terminal.slave,
        stdout=terminal.slave,
        stderr=terminal.slave,
        start_new_session=True,
    )
    os.close(terminal.slave)  # the child's only: EIO once it has gone
    try:
        shown = terminal.wait_for(
            lambda: all(t in terminal.text for t in MAIN_SCREEN) or tui.poll() is not None, SLOW_S
        )
        assert shown and tui.poll() is None, (
            f"hil tui did not show its main screen (status {tui.poll()}):\n{terminal.text[-3000:]}"
        )
        os.write(terminal.master, b"q")
        assert terminal.wait_for(lambda: tui.poll() is not None, 60), (
            f"hil tui did not quit on q:\n{terminal.text[-3000:]}"
        )
        terminal.wait_for(lambda: terminal.closed, 10)  # what it wrote on its way out
    finally:
        if tui.poll() is None:
            tui.kill()
            tui.wait()
        os.close(terminal.master)
    assert tui.returncode == 0, f"status {tui.returncode}:\n{terminal.text[-3000:]}"
    for word in ("Traceback", "Error"):
        assert word not in terminal.text, terminal.text[-3000:]
