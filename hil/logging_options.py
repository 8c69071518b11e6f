"""`--log PATH` / `--no-log` / `--log-dir DIR`, shared by the commands that record."""
from __future__ import annotations

import sys
from pathlib import Path

from hil.arguments import nonempty
from hil.errors import UsageError
from hil.run_log import DEFAULT_FOLDER, default_log_path
from logs.recorder import Recorder, RecorderError


def add_log_options(parser) -> None:
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--log", metavar="PATH.mcap", type=nonempty("a log file path"),
                       help="where to record the run (default: LOG-DIR/DATE-TIME-COMMAND-WHAT.mcap)")
    group.add_argument("--no-log", action="store_true", help="do not record the run")
    parser.add_argument("--log-dir", metavar="DIR", type=nonempty("a folder"),
                        default=str(DEFAULT_FOLDER),
                        help=f"the folder of the default log names (default: {DEFAULT_FOLDER};"
                             " made if missing)")


def open_log(args, command: str, what: str) -> Recorder | None:
    if getattr(args, "no_log", False):
        return None
    if getattr(args, "log", None):
        path = Path(args.log)
    else:
        folder = Path(getattr(args, "log_dir", None) or DEFAULT_FOLDER)
        if folder.exists() and not folder.is_dir():
            raise UsageError(f"--log-dir {folder}: is a file, not a folder")
        if not folder.is_dir() and not folder.parent.is_dir():
            raise UsageError(f"--log-dir {folder}: no folder {folder.parent}")
        try:
            path = default_log_path(command, what, folder=folder)
        except OSError as exc:           # made if missing: a read-only file system says no
            raise UsageError(f"--log-dir {folder}: cannot make the folder:"
                             f" {exc.strerror or exc}") from None
    if path.is_dir():
        raise UsageError(f"--log {path}: is a folder; give a file name")
    if path.exists():
        raise UsageError(f"--log {path}: exists; logs are never overwritten")
    if not path.parent.is_dir():
        raise UsageError(f"--log {path}: no folder {path.parent}")
    try:
        return Recorder(path)
    except RecorderError as exc:         # its process could not write the file's start
        raise UsageError(str(exc)) from None
    except OSError as exc:               # EROFS, EACCES, ENOSPC, ENAMETOOLONG, from the OS
        raise UsageError(f"{path}: cannot write the log: {exc.strerror or exc}") from None


def close_log(recorder: Recorder | None, discard: bool = False) -> None:
    """Finish the log and say where it is (on stderr, so stdout stays the same
    for the same seed); `discard` removes a log of a run that recorded nothing."""
    if recorder is None:
        return
    recorder.close()
    if discard:
        recorder.path.unlink(missing_ok=True)
        return
    print(f"log: {recorder.path} ({recorder.messages} messages, {recorder.size / 1024:.0f} KiB)",
          file=sys.stderr)
