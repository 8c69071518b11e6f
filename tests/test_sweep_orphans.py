"""hil sweep --workers 2 killed with SIGKILL leaves no worker behind (issue
28, item 5): each pool worker watches its parent and ends when it dies."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

# eight points of real training: the workers are busy when the sweep is killed
SPEC = """
seeds = 2
episodes = 3000
tries = 1
train_tracks = ["paper-train"]
eval_tracks = ["paper-train"]
[[learner]]
name = "eps-miso"
epsilon = [0.05, 0.1, 0.2, 0.3]
"""


def children(pid: int) -> list[int]:
    """The live processes whose parent is `pid` (from /proc: Linux)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:  # gone meanwhile
                continue
            state, ppid = stat[stat.rindex(")") + 2 :].split()[:2]
            if int(ppid) == pid and state != "Z":
                found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2] != "Z"  # a zombie has exited


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc for the workers")
def test_killing_the_sweep_ends_its_workers_within_5_s(tmp_path):
    (tmp_path / "spec.toml").write_text(SPEC)
    workers: list[int] = []
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hil",
            "sweep",
            "spec.toml",
            "--workers",
            "2",
            "--out",
            "out",
            "--no-figure",
        ],
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            # the pool's two workers (and multiprocessing's resource tracker)
            workers = [
                p
                for p in children(proc.pid)
                if b"spawn_main" in Path(f"/proc/{p}/cmdline").read_bytes()
            ]
            if len(workers) == 2:
                break
            time.sleep(0.05)
        assert len(workers) == 2, "the sweep never started two workers"
        time.sleep(1.0)  # at work: compiling or training
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        killed = time.monotonic()
        while time.monotonic() - killed < 5 and any(alive(p) for p in workers):
            time.sleep(0.1)
        assert not any(alive(p) for p in workers), (
            f"workers left: {[p for p in workers if alive(p)]}"
        )
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for p in workers:  # this test's own, if any are left
            if alive(p):
                os.kill(p, signal.SIGKILL)
