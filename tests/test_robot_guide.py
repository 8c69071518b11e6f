"""docs/robot.md runs as shown: every ```sh block preceded by
`<!-- runs-in-test -->` is run, in order, in one scratch folder (with the
checkout's devices/ linked in, as the guide's commands run from the
checkout's root), and must exit 0 and print the result lines of the output
block that follows it. The blocks drive the firmware on simavr
(`--device firmware`), so the runner is a firmware test (tests/conftest.py).

`python tests/test_robot_guide.py` runs the blocks and prints what each
printed, to paste into the guide when its outputs change."""

import os
import re
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
GUIDE = REPO / "docs" / "robot.md"
MARK = "<!-- runs-in-test -->"
BLOCK = re.compile(
    r"^" + re.escape(MARK) + r"\n```sh\n(.*?)```\n\n```\n(.*?)```", re.DOTALL | re.MULTILINE
)
# the lines of an output block that a run must print verbatim: results, not
# timings, sizes, dates or paths
RESULT = re.compile(
    r"^(\s*\d+(\s+\d+)*\s+(cw|ccw)\s|episode\s+\d+/\d+\s|best score |kept\s|broken\s"
    r"|not applicable\s|\d+ clauses kept|\s+\S+\.npz: seed |avrdude -p m64 )"
)
# the guide's path, in this order: build, flash, check, a baseline, training in
# simulation then on the device (from the simulated agent), the trained agent, replay
STEPS = (
    "make -C devices/firmware hex",
    "hil flash ",
    "hil check-robot ",
    "hil eval ",
    "hil train ",
    "hil train ",
    "hil eval --controller",
    "hil replay ",
)


def runnable_blocks(text: str) -> list[tuple[str, str]]:
    """(commands, the output shown) of each runnable block, in order."""
    blocks = BLOCK.findall(text)
    marks = re.findall(r"^" + re.escape(MARK) + "$", text, re.MULTILINE)
    assert len(blocks) == len(marks), (
        f"a {MARK} block in {GUIDE.name} is not a ```sh block followed by its output block"
    )
    return blocks


def run_block(commands: str, folder: Path, timeout_s: float = 900) -> subprocess.CompletedProcess:
    bin_folder = str(Path(sys.executable).parent)  # where this venv's `hil` is
    environment = dict(os.environ)
    environment["PATH"] = bin_folder + ":" + environment.get("PATH", "")
    return subprocess.run(
        ["bash", "-e", "-o", "pipefail", "-c", commands],
        cwd=folder,
        env=environment,
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )


def scratch_folder(folder: Path) -> Path:
    (folder / "devices").symlink_to(REPO / "devices")
    return folder


def test_the_guide_has_a_runnable_block_for_each_step_and_each_parses():
    from hil.cli import build_parser

    blocks = runnable_blocks(GUIDE.read_text())
    lines = [line for commands, _ in blocks for line in commands.splitlines() if line.strip()]
    at = -1
    for step in STEPS:  # each after the one before
        at = next((i for i in range(at + 1, len(lines)) if lines[i].startswith(step)), None)
        assert at is not None, f"no runnable '{step.strip()}' in its place in the guide"
    assert any(
        line.startswith("hil train ") and "--device firmware" in line and "--init" in line
        for line in lines
    ), "no runnable training on the device from a simulated agent"
    parser = build_parser()
    for line in lines:
        if line.startswith("hil "):
            parser.parse_args(shlex.split(line)[1:])  # an unknown option exits here
    for _, shown in blocks:
        assert shown.strip(), "a runnable block without the output it printed"


@pytest.mark.firmware
def test_every_runnable_block_of_the_guide_runs_and_prints_what_it_shows(tmp_path):
    folder = scratch_folder(tmp_path)
    for commands, shown in runnable_blocks(GUIDE.read_text()):
        done = run_block(commands, folder)
        printed = done.stdout + done.stderr
        assert done.returncode == 0, f"{commands.strip()}: exit status {done.returncode}\n{printed}"
        for line in shown.splitlines():
            if RESULT.match(line):
                assert line in printed.splitlines(), (
                    f"{commands.strip()}: the guide shows\n{line}\nbut it printed\n{printed}"
                )


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as scratch:
        folder = scratch_folder(Path(scratch))
        for commands, _ in runnable_blocks(GUIDE.read_text()):
            done = run_block(commands, folder)
            print(
                f"$ {commands.strip()}\n{done.stdout}{done.stderr}(exit status {done.returncode})\n",
                flush=True,
            )
