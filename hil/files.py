"""Writing files the bench produces: atomically, and never over an existing
file unless asked to."""

from __future__ import annotations

import errno
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO


class OutputError(OSError):
    """A file the bench would write cannot be: the path is a folder, exists,
    or its folder is missing or refuses new files. An OSError, as the
    failures it reports are; the command line reports it in one line with
    exit status 2, the TUI in its status line."""


class StorageError(OutputError):
    """The storage refused data it had room for when the run began: the disk
    or the quota filled, an I/O error. The run failed (exit status 1), the
    input was not bad; what was written before stays."""


# the errors of a write that mean the storage, not the path, failed
STORAGE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EFBIG})


def output_error(what: str, exc: OSError) -> OutputError:
    """`exc` as the error of writing `what`: a StorageError if the storage
    failed, else an OutputError (the path cannot be written)."""
    kind = StorageError if exc.errno in STORAGE_ERRNOS else OutputError
    return kind(f"{what}: {exc.strerror or exc}")


def make_folders(option: str, out: Path, *folders: Path) -> None:
    """Make `folders` (and their parents) for the output folder `out` that
    `option` names: a read-only or full file system, or a file in the way,
    is one error naming the folder and the cause."""
    try:
        for folder in folders:
            Path(folder).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise output_error(f"{option} {out}: cannot make {exc.filename or out}", exc) from None


# where Linux shows the umask without changing it
_STATUS = Path("/proc/self/status")


def check_writable(path: Path, overwrite: bool, hint: str = "pass --force to overwrite it") -> None:
    """A OutputError unless `path` can be written: it is not a folder, its
    folder exists and takes new files, and it does not exist (or `overwrite`).
    `hint` says how to overwrite, in the words of the interface that asked."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{path} is a folder; give a file name")
    if path.exists() and not overwrite:
        raise OutputError(f"{path} exists; {hint}")
    folder = path.parent
    if not folder.is_dir():
        raise OutputError(f"{folder}: no such folder")
    # create a file for real: os.access says yes to root and to immutable folders
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".probe", dir=folder)
    except OSError as exc:
        raise OutputError(f"cannot write in {folder}: {exc.strerror or exc}") from None
    os.close(fd)
    os.unlink(probe)


def _umask() -> int:
    # os.umask can only be read by setting it, and that is process-wide (other
    # threads may be creating files), so ask /proc first
    try:
        for line in _STATUS.read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o077)  # the strictest mask for the moment it is set
    os.umask(mask)
    return mask


@contextmanager
def atomic_write(path: Path, mode: str = "wb") -> Iterator[IO]:
    """Write to a temporary file beside `path`, then rename it into place, so a
    crash leaves either the old file or the complete new one. The file gets
    the mode any other new file would (0666 less the umask); an OSError
    becomes a OutputError naming `path`."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise output_error(f"cannot write {path}", exc) from None
    try:
        with os.fdopen(fd, mode) as f:
            if hasattr(os, "fchmod"):  # POSIX: mkstemp makes 0600 whatever the umask
                os.fchmod(f.fileno(), 0o666 & ~_umask())
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise output_error(f"cannot write {path}", exc) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
