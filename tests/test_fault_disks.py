"""The file system refusing the bench's files (issue 28): a read-only file
system under --log-dir, --log or hil sweep --out, --log-dir naming a file,
and a disk that fills during hil eval. Each is one line naming the file and
the OS's cause, exit status 2 where nothing ran and 1 for a run that failed,
and the log written before the disk filled stays.

The small and read-only file systems are real tmpfs mounts in a private
user and mount namespace (unshare -Urm, util-linux): where the kernel or
the distribution does not allow those, the tests that need them say so and
skip; the recorder's own handling of ENOSPC is tested on /dev/full, which
every Linux has."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from cli_output import error_lines

from hil.cli import main
from logs.reader import read_log

SPEC = """
seeds = 10
tries = 1
train_tracks = ["paper-train"]
eval_tracks = ["paper-train"]
[[learner]]
name = "p"
"""


def _namespaces_work() -> bool:
    if not sys.platform.startswith("linux") or shutil.which("unshare") is None:
        return False
    probe = subprocess.run(
        ["unshare", "-Urm", "sh", "-c", "mount -t tmpfs -o size=4k none /mnt"],
        capture_output=True,
        timeout=30,
    )
    return probe.returncode == 0


needs_mounts = pytest.mark.skipif(
    not _namespaces_work(),
    reason="needs unprivileged user and mount namespaces (unshare -Urm) to mount a small tmpfs",
)


def hil_on_tmpfs(tmp_path, setup: str, *argv: str, timeout: float = 600):
    """`hil ARGV` with a tmpfs mounted at tmp_path/mnt by `setup` (a shell
    line; $M is the mount point), in a namespace of its own; what the tmpfs
    holds after the run is copied to tmp_path/kept (the mount ends with it)."""
    mnt, kept = tmp_path / "mnt", tmp_path / "kept"
    mnt.mkdir()
    kept.mkdir()
    script = f'{setup} || exit 99; "$@"; rc=$?; cp -a "$M"/. "$K"/; exit $rc'
    env = {**os.environ, "M": str(mnt), "K": str(kept)}
    return subprocess.run(
        ["unshare", "-Urm", "sh", "-c", script, "sh", sys.executable, "-m", "hil", *argv],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _one_line(done) -> str:
    assert "Traceback" not in done.stderr, done.stderr
    [line] = error_lines(done.stderr)
    return line


@needs_mounts
def test_log_dir_on_a_read_only_file_system_is_one_line(tmp_path):
    done = hil_on_tmpfs(
        tmp_path,
        'mount -t tmpfs -o ro,size=64k none "$M"',
        "eval",
        "--tries",
        "1",
        "--log-dir",
        str(tmp_path / "mnt" / "logs"),
    )
    assert done.returncode == 2
    assert _one_line(done) == (
        f"hil eval: error: --log-dir {tmp_path}/mnt/logs: cannot make the"
        f" folder: Read-only file system"
    )


@needs_mounts
def test_an_existing_log_dir_on_a_read_only_file_system_names_the_log(tmp_path):
    done = hil_on_tmpfs(
        tmp_path,
        'mount -t tmpfs -o size=64k none "$M" && mkdir "$M/logs" && mount -o remount,ro "$M"',
        "eval",
        "--tries",
        "1",
        "--log-dir",
        str(tmp_path / "mnt" / "logs"),
    )
    assert done.returncode == 2
    line = _one_line(done)
    assert line.startswith(f"hil eval: error: {tmp_path}/mnt/logs/")
    assert line.endswith("-eval-pd-paper-complex.mcap: cannot write the log: Read-only file system")


def test_log_dir_naming_a_file_is_one_line(tmp_path, capsys):
    existing = tmp_path / "notes.txt"
    existing.write_text("mine")
    assert main(["eval", "--tries", "1", "--log-dir", str(existing)]) == 2
    assert error_lines(capsys.readouterr().err) == [
        f"hil eval: error: --log-dir {existing}: is a file, not a folder"
    ]
    assert existing.read_text() == "mine"


@needs_mounts
def test_sweep_out_on_a_read_only_file_system_is_one_line(tmp_path):
    (tmp_path / "spec.toml").write_text(SPEC)
    out = tmp_path / "mnt" / "sweep"
    done = hil_on_tmpfs(
        tmp_path, 'mount -t tmpfs -o ro,size=64k none "$M"', "sweep", "spec.toml", "--out", str(out)
    )
    assert done.returncode == 2
    assert _one_line(done) == (
        f"hil sweep: error: --out {out}: cannot make {out}: Read-only file system"
    )


@needs_mounts
def test_a_disk_that_fills_during_eval_is_one_line_and_keeps_the_log(tmp_path):
    # 30 tries of paper-complex log about 4 MB: a 512 KiB tmpfs fills a few tries in
    done = hil_on_tmpfs(
        tmp_path,
        'mount -t tmpfs -o size=512k none "$M"',
        "eval",
        "--tries",
        "30",
        "--log-dir",
        str(tmp_path / "mnt" / "logs"),
    )
    assert done.returncode == 1
    line = _one_line(done)
    assert line.startswith(f"hil eval: log error: {tmp_path}/mnt/logs/")
    assert line.endswith(
        ".mcap: cannot write the log: No space left on device; what was written"
        " before stays readable"
    )
    assert "Broken pipe" not in done.stderr
    [log] = (tmp_path / "kept" / "logs").iterdir()
    assert log.stat().st_size == 512 * 1024  # all the disk took
    contents = read_log(log)  # cut short, read up to the cut
    assert not contents.complete
    assert contents.metadata["track"]["name"] == "paper-complex"
    ends = [e for e in contents.topic("/episode") if e["event"] == "end"]
    assert ends and ends[0]["try"] == 1 and ends[0]["end"] == "complete"  # try 1 is kept whole
    assert len(contents.topic("/sensor")) >= ends[0]["steps"]


@needs_mounts
def test_a_disk_that_fills_during_a_sweep_fails_the_run_in_one_line(tmp_path):
    # ten baseline points of one try: each point's file takes a 4 KiB page
    (tmp_path / "spec.toml").write_text(SPEC)
    out = tmp_path / "mnt" / "sweep"
    done = hil_on_tmpfs(
        tmp_path,
        'mount -t tmpfs -o size=16k none "$M"',
        "sweep",
        "spec.toml",
        "--out",
        str(out),
        "--no-figure",
    )
    assert done.returncode == 1
    line = _one_line(done)
    assert line.startswith(f"hil sweep: write error: cannot write {out}/")
    assert line.endswith(": No space left on device")
    kept = sorted((tmp_path / "kept" / "sweep" / "points").glob("*.json"))
    # the points written before the disk filled are whole (atomic), for --resume
    assert 1 <= len(kept) < 10
    assert all(json.loads(p.read_text())["key"]["learner"] == "p" for p in kept)


def test_the_recorder_process_reports_a_full_device_in_one_answer(tmp_path):
    # /dev/full: every write fails with ENOSPC, as on a full disk
    done = subprocess.run(
        [sys.executable, "-P", "-m", "logs.recorder_process", "/dev/full", "hil"],
        input=b"",
        capture_output=True,
        timeout=60,
        env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])},
    )
    assert (done.returncode, done.stderr) == (1, b"")
    assert json.loads(done.stdout) == {"error": "cannot write the log: No space left on device"}


@needs_mounts
def test_reproduce_out_on_a_read_only_file_system_is_one_line(tmp_path):
    out = tmp_path / "mnt" / "repro"
    done = hil_on_tmpfs(
        tmp_path, 'mount -t tmpfs -o ro,size=64k none "$M"', "reproduce", "--out", str(out)
    )
    assert done.returncode == 2
    assert _one_line(done) == (
        f"hil reproduce: error: --out {out}: cannot make {out}: Read-only file system"
    )


def test_sweep_out_naming_a_file_is_one_line(tmp_path, capsys):
    (tmp_path / "spec.toml").write_text(SPEC)
    existing = tmp_path / "results"
    existing.write_text("mine")
    assert main(["sweep", str(tmp_path / "spec.toml"), "--out", str(existing)]) == 2
    assert error_lines(capsys.readouterr().err) == [
        f"hil sweep: error: --out {existing}: cannot make {existing}/points: Not a directory"
    ]
    assert existing.read_text() == "mine"
