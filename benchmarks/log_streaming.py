"""Reading a night's log: peak memory and messages per second of each command
that reads logs, on a log of about --size-mb megabytes (issue 17).

    .venv/bin/python benchmarks/log_streaming.py [--size-mb 1024] [--rounds 1] [--keep DIR]

1. Writes the log with `hil train --controller sa-mimo --log-frames all` on
   paper-train (every frame of every episode: /tf, /sensor, /command and
   /telemetry for each), stopped as Ctrl-C stops it once the log has the
   size (or reuses DIR/night.mcap with --keep).
2. Runs, each in a process of its own so that its peak resident memory is
   its own (os.wait4): `hil replay --json`, `hil retrain --sweeps 1`,
   `hil export` to .npz and to Minari, the TUI's replay index
   (tui.playback.Timeline) with 200 frames played from episodes spread over
   the log, and the mcap library's own `iter_messages` over every message
   of the same file (the baseline the issue names).
Prints, for each, the median wall time over --rounds, messages per second
(the file's message count over that time) and peak memory (RSS), and each
command's rate as a ratio against iter_messages measured in the same run.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HIL = [sys.executable, "-m", "hil"]

ITER_MESSAGES = """
import sys
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    n = sum(1 for _ in make_reader(f).iter_messages())
print(n)
"""

TIMELINE = """
import sys
from tui.playback import Timeline
t = Timeline(sys.argv[1])
n = len(t)
for k in range(200):
    t[(k * 7919 * 1013) % n]
print(n)
"""


def run(argv: list[str], cwd: Path) -> tuple[float, int]:
    """Wall seconds and peak RSS (bytes) of one command in its own process."""
    start = time.perf_counter()
    proc = subprocess.Popen(argv, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    err = proc.stderr.read().decode()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed ({proc.returncode}):\n{err[-2000:]}")
    return wall, usage.ru_maxrss * 1024  # Linux: ru_maxrss is in kilobytes


def write_log(log: Path, size: float, work: Path) -> None:
    """Train until the log is `size` bytes, then stop it as Ctrl-C does: the
    log is closed whole (its episodes grow longer as the agent learns, so
    the episodes it takes are not known in advance)."""
    print(
        f"writing {log}: SA-MIMO on paper-train, every frame, to {size / 1e6:,.0f} MB ...",
        flush=True,
    )
    start = time.perf_counter()
    proc = subprocess.Popen(
        [
            *HIL,
            "train",
            "--controller",
            "sa-mimo",
            "--episodes",
            "1000000",
            "--track",
            "paper-train",
            "--log",
            str(log),
            "--log-frames",
            "all",
            "--out",
            str(work / "night-agent.npz"),
            "--no-figure",
            "--json",
        ],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    while proc.poll() is None and (not log.exists() or log.stat().st_size < size):
        time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    proc.wait()
    print(f"  written in {time.perf_counter() - start:.0f} s", flush=True)


def message_count(path: Path) -> int:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return make_reader(f).get_summary().statistics.message_count


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size-mb", type=float, default=1024)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument(
        "--keep", type=Path, default=None, help="keep the log (and reuse it) in this folder"
    )
    ap.add_argument("--skip", nargs="*", default=[], help="commands not to run (by name)")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="hil-logs-"))
    folder = args.keep or work
    folder.mkdir(parents=True, exist_ok=True)
    log = folder / "night.mcap"
    if not log.exists():
        write_log(log, args.size_mb * 1e6, work)
    size, messages = log.stat().st_size, message_count(log)
    print(f"{log}: {size / 1e6:,.0f} MB, {messages:,} messages")
    commands = {
        "hil replay": [*HIL, "replay", str(log), "--json"],
        "hil retrain": [
            *HIL,
            "retrain",
            str(log),
            "--controller",
            "sa-mimo",
            "--sweeps",
            "1",
            "--out",
            str(work / "retrained.npz"),
            "--force",
            "--json",
        ],
        "hil export npz": [
            *HIL,
            "export",
            str(log),
            "--out",
            str(work / "data.npz"),
            "--force",
            "--json",
        ],
        "hil export minari": [
            *HIL,
            "export",
            str(log),
            "--format",
            "minari",
            "--out",
            "bench/night-v0",
            "--datasets-path",
            str(work / "minari"),
            "--json",
        ],
        "tui replay index": [sys.executable, "-c", TIMELINE, str(log)],
        "mcap iter_messages": [sys.executable, "-c", ITER_MESSAGES, str(log)],
    }
    results: dict[str, list[tuple[float, int]]] = {}
    for _ in range(args.rounds):
        for name, argv in commands.items():
            if name in args.skip:
                continue
            shutil.rmtree(work / "minari", ignore_errors=True)
            results.setdefault(name, []).append(run(argv, ROOT))
            wall, rss = results[name][-1]
            print(
                f"  {name:<20} {wall:8.1f} s  {messages / wall:>10,.0f} msg/s"
                f"  peak {rss / 1e6:7.0f} MB",
                flush=True,
            )
    base = (
        statistics.median(w for w, _ in results["mcap iter_messages"])
        if "mcap iter_messages" in results
        else None
    )
    print(f"\nmedians over {args.rounds} round(s), {messages:,} messages, {size / 1e6:,.0f} MB:")
    for name, rows in results.items():
        wall = statistics.median(w for w, _ in rows)
        rss = max(r for _, r in rows)
        ratio = f"  {base / wall:5.1f}x iter_messages' rate" if base else ""
        print(
            f"  {name:<20} {wall:8.1f} s  {messages / wall:>10,.0f} msg/s"
            f"  peak {rss / 1e6:7.0f} MB{ratio}"
        )
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
