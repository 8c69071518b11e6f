"""The `hil` command line. Exit status: 0 success, 2 bad input, 1 device or run failure."""
from __future__ import annotations

import argparse
import sys

from devices.config import ConfigError
from devices.device import DeviceError
from devices.tracks import builtin_names
from hil import __version__, setup
from hil.commands.evaluate import eval_command
from hil.commands.tracks import tracks_command
from hil.commands.tune import tune_command


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (and exit status 2)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n")


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected at least 1, got {value}")
    return value


def seed_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a seed >= 0, got {value}")
    return value


def add_robot_options(p: argparse.ArgumentParser, default_track: str) -> None:
    p.add_argument("--track", default=default_track, metavar="NAME|FILE",
                   help=f"built-in track name ({', '.join(builtin_names())}) or a track"
                        f" TOML file (default: {default_track})")
    p.add_argument("--robot", metavar="NAME|FILE",
                   help="robot profile: paper (Table I, ideal; the default), paper-real (with"
                        " motor lag, slip and sensor noise) or a profile TOML file")
    p.add_argument("--model", choices=("exact", "paper"),
                   help="kinematic model, overriding the profile's (default: exact)")
    p.add_argument("--seed", type=seed_int, default=0, help="seed for directions and noise (default: 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="hil", description="Hardware-in-the-loop bench for Q-learning"
                           " line followers: simulate, evaluate and tune.")
    parser.add_argument("--version", action="version", version=f"hil {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)

    p = sub.add_parser("eval", help="the paper's five-try evaluation of a controller",
                       description="Run the five-try protocol: one episode per try, each in a"
                       " random direction (from --seed), then a table of the tries and the best"
                       " score. The same seed prints the same output, byte for byte.")
    p.add_argument("--tries", type=positive_int, default=5, help="episodes to run (default: 5)")
    p.add_argument("--controller", default="pd", metavar="p|pd",
                   help="p: the paper's proportional controller; pd: proportional-derivative"
                        " (default: pd)")
    p.add_argument("--device", default="sim", metavar="KIND",
                   help="where the robot is: sim, the in-process simulator (default: sim)")
    add_robot_options(p, "paper-complex")
    p.set_defaults(run=eval_command)

    p = sub.add_parser("tracks", help="list the built-in tracks",
                       description="List the built-in tracks. Any command that takes --track"
                       " also takes a path to a track TOML file (see docs/tracks.md).")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(run=tracks_command)

    p = sub.add_parser("tune", help="grid-search P or PD gains on the batched simulator",
                       description="Try a grid of base speeds and gains, every point in both"
                       " directions, all robots in one batch; rank by the worse direction's score.")
    p.add_argument("--controller", default="pd", choices=("p", "pd"), help="(default: pd)")
    p.add_argument("--top", type=positive_int, default=5, help="rows to show (default: 5)")
    add_robot_options(p, "paper-train")
    p.set_defaults(run=tune_command)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args) or 0
    except (ConfigError, setup.UsageError) as exc:
        print(f"hil {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except DeviceError as exc:
        print(f"hil {args.command}: device error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"hil {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0

