"""The `hil` command line. Exit status: 0 success, 2 bad input, 1 device or run failure.

Each command is a module of hil/commands/ that registers its own subparser
(options, help, run function); this file lists them, in the order `hil
--help` shows them, and maps errors to exit statuses."""

from __future__ import annotations

import argparse
import sys
import traceback

from devices.device import DeviceError
from devices.world.config import ConfigError
from hil import __version__, first_run, interrupts, user_config
from hil.commands import (
    calibrate,
    check_robot,
    emulate,
    evaluate,
    firmware,
    flash,
    offline,
    ports,
    replay,
    reproduce,
    sweep,
    tracks,
    train,
    tui,
    tune,
)
from hil.errors import UsageError
from hil.files import OutputError, StorageError
from hil.train.run import LogFramesError
from logs.recorder import RecorderError

COMMANDS = (
    evaluate,
    train,
    reproduce,
    sweep,
    emulate,
    firmware,
    flash,
    ports,
    replay,
    offline,
    tui,
    tracks,
    tune,
    calibrate,
    check_robot,
)


class HelpFormatter(argparse.HelpFormatter):
    """argparse's, except that a command's examples (its epilog) keep their lines."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if text.startswith("example"):
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (and exit status 2)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser(with_config: bool = True) -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="hil",
        description="Hardware-in-the-loop bench for Q-learning"
        " line followers: train and evaluate controllers on the simulator, the"
        " emulated robot, the firmware on simavr or a robot on a serial port or"
        " CAN bus, and replay, retrain from and export what they record.",
    )
    parser.add_argument("--version", action="version", version=f"hil {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    for command in COMMANDS:
        command.register(sub)
    if not with_config:
        return parser
    # the lab's defaults (hil/user_config.py): a bad file is bad input for every
    # command, but not for a question about hil itself (main, ASKS_ABOUT_HIL)
    loaded = user_config.load()
    user_config.apply(sub.choices, loaded)
    if loaded.path is not None:
        parser.epilog = f"defaults from {user_config.shown(loaded.path)} (docs/config.md)"
    return parser


# bad input, whoever found it: the command line's checks, the configuration
# files' loaders, the output files' writer, the training run's settings
BAD_INPUT = (ConfigError, UsageError, OutputError, LogFramesError)


# options that ask about hil rather than run it: a broken config file must not
# keep a user from the help that says how to write one. Exact spellings only:
# argparse's abbreviations (--he, --vers) would need the parser being built.
ASKS_ABOUT_HIL = ("-h", "--help", "--version")


def asks_about_hil(argv: list[str]) -> bool:
    """Whether `argv` asks for help or the version (before any `--`)."""
    words = argv[: argv.index("--")] if "--" in argv else argv
    return any(word in ASKS_ABOUT_HIL for word in words)


def main(argv: list[str] | None = None) -> int:
    try:
        parser = build_parser()
    except ConfigError as exc:  # the config file, before any command is chosen
        if not asks_about_hil(sys.argv[1:] if argv is None else argv):
            print(f"hil: error: {exc}", file=sys.stderr)
            return 2
        print(
            f"hil: warning: {exc}; the file is ignored for --help and --version, and"
            f" other commands refuse it",
            file=sys.stderr,
        )
        parser = build_parser(with_config=False)
    args = parser.parse_args(argv)
    # Ctrl-C and SIGTERM both end a command as KeyboardInterrupt (every device
    # loop commands zero duty on the way out), but never halfway through a
    # compile nor while a training's work is written (hil/interrupts.py)
    with (
        interrupts.installed(f"hil {args.command}"),
        first_run.announcing(first_run.stage_of(args), _say(args.command)),
    ):
        return _run(args)


def _say(command: str):
    """A line on stderr, headed as the command's errors are (stdout stays --json's)."""
    return lambda text: print(f"hil {command}: {text}", file=sys.stderr, flush=True)


def _run(args: argparse.Namespace) -> int:
    try:
        if getattr(args, "check", None) is not None:  # checks across options (hil train's batch)
            args.check(args)
        return args.run(args) or 0
    except StorageError as exc:  # an OutputError, but the run's failure, not the input's
        print(f"hil {args.command}: write error: {exc}", file=sys.stderr)
        return 1
    except BAD_INPUT as exc:
        print(f"hil {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except DeviceError as exc:
        print(f"hil {args.command}: device error: {exc}", file=sys.stderr)
        return 1
    except RecorderError as exc:
        print(
            f"hil {args.command}: log error: {exc}; what was written before stays readable",
            file=sys.stderr,
        )
        return 1
    except KeyboardInterrupt:
        print(f"hil {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except Exception:  # every expected error is mapped above
        # anything else is a bug of ours, not the user's input: its traceback,
        # and a line that says so (docs/faults.md)
        traceback.print_exc()
        print(
            f"hil {args.command}: this is a bug in hil {__version__}, not a fault in your input"
            " or your robot; please report it with the traceback above",
            file=sys.stderr,
        )
        return 1
