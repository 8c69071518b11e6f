"""What the progress display costs a training run: `hil train` with its
stderr on an 80x24 terminal (a pty: the rich line, redrawn up to ten times a
second), into a pipe (a plain line every 10 s) and with --json (no display),
in agent-steps per second of the trainer (the summary's own figure).

    .venv/bin/python benchmarks/progress_overhead.py [--episodes 2000] [--seeds 10] [--repeats 3]
    .venv/bin/python benchmarks/progress_overhead.py --draw-only

First, in this process, what one redraw of the line on an 80-column
terminal costs and what an update between redraws costs (the upper bound of
the display's share of a run: draws per second x the cost of one).

The three kinds of run alternate, each first in turn, so a load that comes and goes on a shared
machine falls on each; a ratio is the median of each round's ratio to the
--json run of the same round. The kernels are
compiled (or loaded from the cache) by a first run that is not counted.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import os
import re
import statistics
import struct
import subprocess
import sys
import tempfile
import termios
import threading
from pathlib import Path

HIL = str(Path(sys.executable).parent / "hil")
RATE = re.compile(r"steps in [0-9.]+ s \(([0-9,]+)k steps/s\)")


def drain(fd: int, into: list[bytes]) -> None:
    """Read the terminal's side until it closes (a full pty would block the run)."""
    while True:
        try:
            chunk = os.read(fd, 65536)
        except OSError:
            return
        if not chunk:
            return
        into.append(chunk)


def train(command: list[str], where: str) -> tuple[float, bytes]:
    """One run's agent-steps per second, and what its stderr got."""
    if where == "json":
        done = subprocess.run(command + ["--json"], capture_output=True, text=True, check=True)
        return json.loads(done.stdout)["steps_per_s"], done.stderr.encode()
    if where == "pipe":
        done = subprocess.run(command, capture_output=True, text=True, check=True)
        return float(RATE.search(done.stdout).group(1).replace(",", "")) * 1e3, done.stderr.encode()
    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 80, 0, 0))
    got: list[bytes] = []
    reader = threading.Thread(target=drain, args=(master, got))
    reader.start()
    try:
        done = subprocess.run(command, stdout=subprocess.PIPE, stderr=slave, text=True, check=True)
    finally:
        os.close(slave)
        reader.join()
        os.close(master)
    return float(RATE.search(done.stdout).group(1).replace(",", "")) * 1e3, b"".join(got)


def draw_cost() -> None:
    import io
    import time

    from rich.console import Console

    from hil.progress import ProgressDisplay

    console = Console(file=io.StringIO(), force_terminal=True, width=80)
    info = "mean(last 100) 62.85, best 79.05, T 0.0167, 1,056k steps/s"
    with ProgressDisplay("training", 2000, console=console, refresh_s=0.0) as display:
        t0 = time.perf_counter()
        for k in range(500):
            display.update(k, info=info)
        drawn = (time.perf_counter() - t0) / 500
    with ProgressDisplay("training", 2000, console=console) as display:
        t0 = time.perf_counter()
        for k in range(200_000):
            display.update(k, info=info)
        between = (time.perf_counter() - t0) / 200_000
    print(
        f"one redraw: {drawn * 1e3:.2f} ms (at 4 a second at most, the default: {drawn * 4:.1%}"
        f" of a run); an update between redraws: {between * 1e6:.2f} us"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=2000)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--draw-only", action="store_true", help="only the in-process redraw cost")
    args = ap.parse_args()
    draw_cost()
    if args.draw_only:
        return
    with tempfile.TemporaryDirectory() as scratch:
        command = [
            HIL,
            "train",
            "--controller",
            "sa-mimo",
            "--episodes",
            str(args.episodes),
            "--seeds",
            str(args.seeds),
            "--no-log",
            "--no-figure",
            "--force",
            "--out",
            str(Path(scratch) / "a.npz"),
        ]
        train(command[:5] + ["20"] + command[6:], "json")  # compile or load the kernels
        rates: dict[str, list[float]] = {"terminal": [], "pipe": [], "json": []}
        drawn = b""
        kinds = list(rates)
        for round_no in range(args.repeats):
            # each kind first in turn: no kind always runs after the same one
            for where in kinds[round_no % 3 :] + kinds[: round_no % 3]:
                rate, stderr = train(command, where)
                rates[where].append(rate)
                drawn = stderr if where == "terminal" else drawn
    redraws = drawn.count(b"\r")
    median = {where: statistics.median(r) for where, r in rates.items()}
    print(
        f"hil train --controller sa-mimo --episodes {args.episodes} --seeds {args.seeds},"
        f" median of {args.repeats}, agent-steps/s"
    )
    for where, value in median.items():
        ratio = statistics.median(r / j for r, j in zip(rates[where], rates["json"]))
        print(
            f"{where:<9} {value:>12,.0f}  {ratio:.3f}x of --json"
            f"  (runs: {', '.join(f'{r:,.0f}' for r in rates[where])})"
        )
    print(f"the last terminal run was redrawn {redraws} times")


if __name__ == "__main__":
    main()
