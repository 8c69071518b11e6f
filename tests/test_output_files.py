"""hil/files.py: output files are checked before the work starts, written
atomically with the usual mode, and every failure is a one-line usage error."""

import errno
import os
import stat
import tempfile
from pathlib import Path

import pytest

import hil.files
from hil.cli import main
from hil.errors import UsageError
from hil.files import OutputError, atomic_write, check_writable
from hil.train import run as training_run


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def unwritable(tmp_path, monkeypatch):
    """A folder no new file can be created in. chmod does that for a user; root
    ignores the mode bits (and CI runs as root), so then creating a file there
    is made to fail the way it does for a user."""
    folder = tmp_path / "locked"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        (folder / "try").touch()
    except PermissionError:
        pass
    else:
        (folder / "try").unlink()
        real = tempfile.mkstemp

        def mkstemp(*args, dir=None, **kwargs):
            if dir is not None and Path(dir) == folder:
                raise PermissionError(errno.EACCES, os.strerror(errno.EACCES))
            return real(*args, dir=dir, **kwargs)

        monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    yield folder
    folder.chmod(0o700)


@pytest.fixture
def umask():
    """Set the umask for one test, and put the old one back."""
    old = os.umask(0o022)
    os.umask(old)
    yield os.umask
    os.umask(old)


# 1. a folder that takes no new files


def test_check_writable_finds_a_folder_it_cannot_write_in(unwritable):
    with pytest.raises(OutputError) as caught:
        check_writable(unwritable / "agent.npz", overwrite=False)
    assert str(caught.value) == f"cannot write in {unwritable}: Permission denied"
    assert os.listdir(unwritable) == []


def test_check_writable_leaves_no_probe_behind(tmp_path):
    folder = tmp_path / "out"
    folder.mkdir()
    check_writable(folder / "agent.npz", overwrite=False)
    assert os.listdir(folder) == []


def test_train_into_an_unwritable_folder_stops_before_training(unwritable, capsys, monkeypatch):
    def no_training(*args, **kwargs):
        raise AssertionError("training started")

    monkeypatch.setattr(training_run, "make_trainer", no_training)
    code, out, err = run(
        capsys,
        "train",
        "--controller",
        "sa-miso",
        "--episodes",
        "5",
        "--out",
        str(unwritable / "agent.npz"),
    )
    assert (code, out) == (2, "")
    assert err == f"hil train: error: cannot write in {unwritable}: Permission denied\n"


def test_atomic_write_into_an_unwritable_folder_is_an_output_error(unwritable):
    path = unwritable / "fig6.csv"
    with pytest.raises(OutputError) as caught:
        with atomic_write(path, "w") as f:
            f.write("never")
    assert str(caught.value) == f"cannot write {path}: Permission denied"
    assert os.listdir(unwritable) == []


def test_atomic_write_failing_while_writing_names_the_path_and_removes_the_temp(tmp_path):
    path = tmp_path / "out" / "agent.npz"
    path.parent.mkdir()
    with pytest.raises(OutputError) as caught:
        with atomic_write(path) as f:
            f.write(b"half")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert str(caught.value) == f"cannot write {path}: No space left on device"
    assert os.listdir(path.parent) == []


def test_atomic_write_failing_at_the_rename_names_the_path_and_removes_the_temp(tmp_path):
    path = tmp_path / "out" / "results.json"
    path.mkdir(parents=True)  # the rename cannot replace a folder
    with pytest.raises(OutputError) as caught:
        with atomic_write(path, "w") as f:
            f.write("{}")
    assert str(caught.value) == f"cannot write {path}: Is a directory"
    assert os.listdir(path.parent) == ["results.json"] and path.is_dir()


def test_atomic_write_lets_other_errors_through_and_removes_the_temp(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        with atomic_write(tmp_path / "a.h") as f:
            f.write(b"half")
            raise KeyboardInterrupt
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".a.h")] == []


# 2. --out names an existing folder


@pytest.mark.parametrize("overwrite", [False, True])
def test_check_writable_refuses_a_folder_whatever_overwrite(tmp_path, overwrite):
    folder = tmp_path / "agent.npz"
    folder.mkdir()
    with pytest.raises(OutputError) as caught:
        check_writable(folder, overwrite)
    assert str(caught.value) == f"{folder} is a folder; give a file name"


@pytest.mark.parametrize("force", [[], ["--force"]])
def test_export_policy_out_a_folder_is_a_usage_error(tmp_path, capsys, force):
    folder = tmp_path / "policy.h"
    folder.mkdir()
    code, out, err = run(capsys, "export-policy", "p", "--out", str(folder), *force)
    assert (code, out) == (2, "")
    assert err == f"hil export-policy: error: {folder} is a folder; give a file name\n"
    assert folder.is_dir() and os.listdir(folder) == []


def test_train_force_out_a_folder_stops_before_training(tmp_path, capsys, monkeypatch):
    def no_training(*args, **kwargs):
        raise AssertionError("training started")

    monkeypatch.setattr(training_run, "make_trainer", no_training)
    folder = tmp_path / "agent.npz"
    folder.mkdir()
    code, out, err = run(
        capsys,
        "train",
        "--controller",
        "sa-miso",
        "--episodes",
        "5",
        "--out",
        str(folder),
        "--force",
    )
    assert (code, out) == (2, "")
    assert err == f"hil train: error: {folder} is a folder; give a file name\n"


# 3. the mode of a written file


@pytest.mark.parametrize("mask, expected", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_atomic_write_gives_the_mode_the_umask_asks_for(tmp_path, umask, mask, expected):
    umask(mask)
    path = tmp_path / "curve.csv"
    with atomic_write(path, "w") as f:
        f.write("episode\n")
    assert stat.S_IMODE(path.stat().st_mode) == expected
    assert path.read_text() == "episode\n"
    assert os.umask(mask) == mask  # the umask is left as it was


@pytest.mark.parametrize("mask, expected", [(0o022, 0o644), (0o077, 0o600)])
def test_the_mode_is_right_without_proc_too(tmp_path, umask, monkeypatch, mask, expected):
    monkeypatch.setattr(hil.files, "_STATUS", tmp_path / "no-proc")
    umask(mask)
    path = tmp_path / "agent.npz"
    with atomic_write(path) as f:
        f.write(b"x")
    assert stat.S_IMODE(path.stat().st_mode) == expected
    assert os.umask(mask) == mask


def test_export_policy_writes_a_file_as_readable_as_a_log(tmp_path, capsys, umask):
    umask(0o022)
    header = tmp_path / "policy.h"
    code, _, _ = run(capsys, "export-policy", "p", "--out", str(header))
    assert code == 0 and stat.S_IMODE(header.stat().st_mode) == 0o644


# 4. --log names an existing folder: the message comes from
# hil/options/log.py (open_log), which this change leaves alone


def test_eval_log_a_folder_says_it_is_a_folder(tmp_path, capsys):
    folder = tmp_path / "o"
    folder.mkdir()
    code, out, err = run(capsys, "eval", "--tries", "1", "--log", str(folder))
    assert (code, out) == (2, "")
    assert "is a folder" in err and "never overwritten" not in err


def test_the_library_raises_its_own_errors_and_the_cli_maps_them_to_exit_2(tmp_path, capsys):
    """files and training_run are used by the TUI too: their errors are not the
    command line's UsageError, but the command line reports them as bad input."""
    with pytest.raises(OutputError) as caught:
        check_writable(tmp_path / "missing" / "agent.npz", overwrite=False)
    assert not isinstance(caught.value, UsageError) and isinstance(caught.value, OSError)
    assert str(caught.value) == f"{tmp_path / 'missing'}: no such folder"
    with pytest.raises(training_run.LogFramesError) as caught:
        training_run.log_frames_rule("every:0")
    assert not isinstance(caught.value, UsageError)
    code, out, err = run(
        capsys,
        "train",
        "--controller",
        "sa-miso",
        "--episodes",
        "5",
        "--out",
        str(tmp_path / "missing" / "agent.npz"),
    )
    assert (code, out) == (
        2,
        "",
    ) and err == f"hil train: error: {tmp_path / 'missing'}: no such folder\n"
