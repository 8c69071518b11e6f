"""The command line's value types and limits: each option's value is checked
as it is parsed, so a mistake is one line naming the option (exit status 2)
before any work starts."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Sequence

from devices.transports import registry as transports
from devices.transports.registry import DeviceSpecError
from devices.world.profiles import KINEMATIC_MODELS
from devices.world.tracks import builtin_names
from hil.controllers.pd import PD_DEFAULTS
from hil.errors import UsageError
from hil.learning.actions import ACTION_SETS
from hil.learning.encoding import DEFAULT_BUCKETS, StateEncoder
from hil.learning.learners import LEARNERS
from hil.limits import (  # noqa: F401
    MAX_AGENT_EPISODES,
    MAX_BUCKETS,
    MAX_EPISODES,
    MAX_PWM_TOP,
    MAX_Q_VALUES,
    MAX_SEEDS,
    MAX_SWEEPS,
    MAX_TRIES,
)
from hil.rules import JUDGES


def q_values_per_state(learners: Sequence[tuple[str, str | None]]) -> int:
    """What the trainer holds per state and agent: two tables as wide as the
    batch's largest action set (hil.learning.trainer.make_agents). `learners`
    are (learner, action set or None for its own) pairs."""
    sets = [actions or LEARNERS[name].actions for name, actions in learners]
    return 2 * max(ACTION_SETS[a].size for a in sets)


def _whole(text: str, low: int, expected: str, high: int | None = None) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
    if value < low:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {value}")
    if high is not None and value > high:
        raise argparse.ArgumentTypeError(f"expected at most {high}, got {value}")
    return value


def positive_int(text: str) -> int:
    return _whole(text, 1, "at least 1")


def count(high: int) -> Callable[[str], int]:
    """A positive_int type that also refuses more than `high`."""
    return lambda text: _whole(text, 1, "at least 1", high)


def at_most(high: int) -> Callable[[str], int]:
    """A whole number from 0 to `high` (0: none of it)."""
    return lambda text: _whole(text, 0, "0 or more", high)


def seed_int(text: str) -> int:
    return _whole(text, 0, "a seed >= 0")


def port_number(text: str) -> int:
    """A TCP port; 0 asks the OS for any free one."""
    return _whole(text, 0, "a port number, 0 to 65535", 65535)


def number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got '{text}'") from None


def _finite(text: str, low: float, low_open: bool) -> float:
    value = number(text)
    if not math.isfinite(value) or value < low or (low_open and value == low):
        sign = ">" if low_open else ">="
        raise argparse.ArgumentTypeError(f"expected a finite number {sign} {low:g}, got {text}")
    return value


def non_negative(text: str) -> float:
    return _finite(text, 0.0, low_open=False)


def positive(text: str) -> float:
    return _finite(text, 0.0, low_open=True)


def nonempty(expected: str) -> Callable[[str], str]:
    """A string type refusing '': an empty path would become '.' or the default."""

    def check(text: str) -> str:
        if not text:
            raise argparse.ArgumentTypeError(f"expected {expected}, got an empty string")
        return text

    return check


track_name = nonempty("a track name or file")
robot_name = nonempty("a robot profile name or file")
controller_name = nonempty("p, pd or an agent file")


def add_gain_options(p: argparse.ArgumentParser) -> None:
    """--base, --kp, --kd: the P/PD gains (hil.options.setup.controller checks them)."""
    p.add_argument(
        "--base",
        type=number,
        metavar="DUTY",
        help=f"P/PD base duty, in [-1, 1] (default: {PD_DEFAULTS['base']:g})",
    )
    p.add_argument(
        "--kp",
        type=number,
        help=f"P/PD proportional gain, duty per rad (default: {PD_DEFAULTS['kp']:g})",
    )
    p.add_argument(
        "--kd",
        type=number,
        help=f"PD derivative gain, duty s per rad; pd only (default: {PD_DEFAULTS['kd']:g})",
    )


# The robot the commands drive unless told otherwise: the physical one, whose
# motors and tyres make speed a choice (README, "Which robot"). `hil
# reproduce` keeps the paper's equations (DEFAULT_PAPER_ROBOT).
DEFAULT_ROBOT = "paper-real"
DEFAULT_PAPER_ROBOT = "paper"


# The course a robot is on unless told otherwise: the paper's complex path
# (Fig. 7, on which Table II evaluates). Every command that reaches a robot
# defaults to it (hil eval, emulate, tui, fil, check-robot, and train
# --device), so a bench and the emulator it reaches agree on the track unless
# one is told another (a robot whose hello names another track is refused:
# hil.eval.tries.check_fits_profile). Training on the batched simulator
# defaults to the paper's training path (Fig. 5), as Fig. 6 is trained.
DEFAULT_TRACK = "paper-complex"
TRAINING_TRACK = "paper-train"


def add_robot_options(
    p: argparse.ArgumentParser,
    default_track: str | None = DEFAULT_TRACK,
    default_robot: str = DEFAULT_ROBOT,
    track_default: str | None = None,
) -> None:
    """--track, --robot, --model, --seed, --json: what every robot command
    takes. A `default_track` of None leaves the choice to the command, which
    says it in `track_default`."""
    p.add_argument(
        "--track",
        default=default_track,
        type=track_name,
        metavar="NAME|FILE",
        help=f"built-in track name ({', '.join(builtin_names())}) or a track"
        f" TOML file (default: {track_default or default_track})",
    )
    p.add_argument(
        "--robot",
        type=robot_name,
        metavar="NAME|FILE",
        default=default_robot,
        help="robot profile: paper-real (Table I's robot with DC gearmotors, tyres"
        " that grip by friction and sensor noise), paper (eqs 1-21 as written:"
        " ideal wheels, no tyres) or a profile TOML file (default:"
        f" {default_robot}; docs/model.md)",
    )
    p.add_argument(
        "--model",
        choices=KINEMATIC_MODELS,
        help="kinematic model of a kinematic profile such as paper, overriding the"
        " profile's (default: exact); a profile with motors and tyres has none",
    )
    p.add_argument(
        "--seed", type=seed_int, default=0, help="seed for directions and noise (default: 0)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")


def training_track(args: argparse.Namespace) -> str:
    """hil train's --track: as given (or set by a config file), else the
    training path on the batched simulator and the robots' track on a device."""
    return args.track or (DEFAULT_TRACK if args.device is not None else TRAINING_TRACK)


def device_help(intro: str, default: str | None = "sim") -> str:
    """--device's help: `intro`, then every kind in the table of transports
    with its help line, then the names of installed ones not loaded yet; and
    the default, unless there is none (a required --device)."""
    kinds = ", ".join(f"{t.syntax} ({t.help})" for t in transports.transports())
    plugins = transports.plugin_names()
    return (
        f"{intro}: {kinds}"
        + (f"; installed: {', '.join(plugins)}" if plugins else "")
        + (f" (default: {default})" if default is not None else " (required)")
    )


def device_spec(text: str) -> str:
    """--device: a kind from the table of transports, with the text its
    transport checks before any work starts (a serial port's @BAUD); what
    only the constructor can check (a mock scenario) hil.options.setup.device reports."""
    try:
        transports.resolve(text)
    except DeviceSpecError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def check_batch(
    args: argparse.Namespace, learners: Sequence[tuple[str, str | None]] | None = None
) -> None:
    """Refuse a train or reproduce batch whose curves or Q-tables would not fit:
    `learners` x --seeds agents, each a (learner, action set or None) pair;
    by default the one learner of --controller and --actions."""
    if learners is None:
        learners = [(args.controller, getattr(args, "actions", None))]
    agents = len(learners) * args.seeds
    what = (
        f"{len(learners)} learners x --seeds {args.seeds}"
        if len(learners) > 1
        else f"--seeds {args.seeds}"
    )
    episodes = agents * args.episodes
    if episodes > MAX_AGENT_EPISODES:
        raise UsageError(
            f"{what} x --episodes {args.episodes} = {episodes:,} episodes: expected"
            f" at most {MAX_AGENT_EPISODES:,} (the learning curves are held in memory)"
        )
    encoder = StateEncoder(
        getattr(args, "buckets", DEFAULT_BUCKETS), getattr(args, "previous", False)
    )
    q_values = agents * encoder.states * q_values_per_state(learners)
    if q_values > MAX_Q_VALUES:
        raise UsageError(
            f"{what} with {encoder.describe()}: {q_values:,} Q-values, expected at"
            f" most {MAX_Q_VALUES:,} (the Q-tables are held in memory)"
        )


def positive_seconds(text: str) -> float:
    return _finite(text, 0.0, True)


def add_operator_wait_option(parser) -> None:
    """--operator-wait, for the commands that start episodes on a device."""
    parser.add_argument(
        "--operator-wait",
        type=positive_seconds,
        default=300.0,
        metavar="SECONDS",
        help="how long each try waits for a person to start a robot that needs"
        " its operator (one whose hello sets capability bit 2, such as the"
        " reference firmware) (default: 300)",
    )


def add_judge_option(parser, operator_asked: str = "asked after each try") -> None:
    """--judge, for the commands that judge tries (hil.rules.JUDGES)."""
    parser.add_argument(
        "--judge",
        choices=JUDGES,
        default=None,
        help="who credits the segments: truth (the robot's true progress along"
        " the course; only where the device sends ground truth: sim,"
        " emulator, mock), markers (the marker sensors' count), or operator"
        f" (you, {operator_asked}). Default: truth where there is ground"
        " truth, else markers; see docs/episode.md",
    )
