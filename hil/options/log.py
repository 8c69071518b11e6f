"""`--log PATH` / `--no-log` / `--log-dir DIR`, shared by the commands that
record, and `--foxglove [PORT]` / `--foxglove-host HOST`, the live view of the
same channels (hil eval, hil train, hil tui)."""

from __future__ import annotations

import sys
from pathlib import Path

from hil.errors import UsageError
from hil.options.arguments import nonempty, port_number
from hil.run_log import DEFAULT_FOLDER, default_log_path
from logs.live import DEFAULT_HOST, DEFAULT_PORT, ws_url
from logs.recorder import Recorder, RecorderError


def add_log_options(parser) -> None:
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--log",
        metavar="PATH.mcap",
        type=nonempty("a log file path"),
        help="where to record the run (default: LOG-DIR/DATE-TIME-COMMAND-WHAT.mcap)",
    )
    group.add_argument("--no-log", action="store_true", help="do not record the run")
    parser.add_argument(
        "--log-dir",
        metavar="DIR",
        type=nonempty("a folder"),
        default=str(DEFAULT_FOLDER),
        help=f"the folder of the default log names (default: {DEFAULT_FOLDER}; made if missing)",
    )


def add_live_options(parser) -> None:
    parser.add_argument(
        "--foxglove",
        nargs="?",
        const=DEFAULT_PORT,
        type=port_number,
        metavar="PORT",
        help=f"also stream the log's channels live to Foxglove (its WebSocket"
        f" protocol, by its SDK: the foxglove extra) on PORT (default"
        f" {DEFAULT_PORT}; 0: any free port); works with --no-log too",
    )
    parser.add_argument(
        "--foxglove-host",
        default=DEFAULT_HOST,
        metavar="HOST",
        type=nonempty("an address"),
        help=f"the address --foxglove listens on (default: {DEFAULT_HOST}, this"
        f" machine only; 0.0.0.0: every network interface)",
    )


def live_address(args) -> tuple[str, int] | None:
    """(host, port) of the live view --foxglove asks for, or None."""
    port = getattr(args, "foxglove", None)
    return None if port is None else (getattr(args, "foxglove_host", DEFAULT_HOST), port)


def records(args) -> bool:
    """Whether a run records at all: to a file, to the live view or both."""
    return not getattr(args, "no_log", False) or live_address(args) is not None


def open_log(args, command: str, what: str) -> Recorder | None:
    live = live_address(args)
    if getattr(args, "no_log", False):
        return None if live is None else _start(None, live)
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
        except OSError as exc:  # made if missing: a read-only file system says no
            raise UsageError(
                f"--log-dir {folder}: cannot make the folder: {exc.strerror or exc}"
            ) from None
    if path.is_dir():
        raise UsageError(f"--log {path}: is a folder; give a file name")
    if path.exists():
        raise UsageError(f"--log {path}: exists; logs are never overwritten")
    if not path.parent.is_dir():
        raise UsageError(f"--log {path}: no folder {path.parent}")
    return _start(path, live)


def _start(path: Path | None, live: tuple[str, int] | None) -> Recorder:
    try:
        recorder = Recorder(path, live=live)
    except RecorderError as exc:  # its process could not write the file's start,
        raise UsageError(str(exc)) from None  # or the live view cannot listen (LiveError)
    except OSError as exc:  # EROFS, EACCES, ENOSPC, ENAMETOOLONG, from the OS
        raise UsageError(f"{path}: cannot write the log: {exc.strerror or exc}") from None
    if live is not None:  # stderr, as the log's line: stdout stays the run's
        print(
            f"foxglove: streaming live on {ws_url(live[0], recorder.live_port)} (in Foxglove:"
            f" Open connection, Foxglove WebSocket)",
            file=sys.stderr,
            flush=True,
        )
    return recorder


def close_log(recorder: Recorder | None, discard: bool = False) -> None:
    """Finish the log and say where it is (on stderr, so stdout stays the same
    for the same seed); `discard` removes a log of a run that recorded nothing."""
    if recorder is None:
        return
    recorder.close()
    if recorder.path is None:  # the live view alone: nothing kept
        print(
            f"foxglove: {recorder.messages} messages streamed; no log kept (--no-log)",
            file=sys.stderr,
        )
        return
    if discard:
        recorder.path.unlink(missing_ok=True)
        return
    print(
        f"log: {recorder.path} ({recorder.messages} messages, {recorder.size / 1024:.0f} KiB)",
        file=sys.stderr,
    )
