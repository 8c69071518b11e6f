"""`hil tui`: the bench on a terminal."""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.errors import UsageError
from hil.learning.learners import LEARNERS
from hil.offline.replay import MALFORMED, malformed
from hil.options import setup
from hil.options.arguments import (
    DEFAULT_TRACK,
    MAX_EPISODES,
    MAX_TRIES,
    TRAINING_TRACK,
    add_gain_options,
    add_judge_option,
    add_robot_options,
    controller_name,
    count,
    device_help,
    device_spec,
)
from hil.options.log import add_live_options, add_log_options, open_log, records
from hil.progress import MB, ProgressDisplay
from logs.reader import LogError


def numbered_logs(args):
    """factory(what) -> a recorder for each evaluation and training of the session: the
    default name (never an existing file), or --log PATH first and PATH-2,
    PATH-3, ... after it."""
    runs = 0

    def factory(what: str):
        nonlocal runs
        runs += 1
        if not args.log or runs == 1:
            return open_log(args, "tui", what)
        path = Path(args.log)
        return open_log(
            argparse.Namespace(
                **{**vars(args), "log": str(path.with_name(f"{path.stem}-{runs}{path.suffix}"))}
            ),
            "tui",
            what,
        )

    return factory


def tui_command(args) -> int:
    from tui.app import BenchApp, ReplayApp  # textual is loaded only for this command
    from tui.connection import split_spec
    from tui.playback import Timeline

    if args.json:
        raise UsageError(
            "--json: the terminal UI is interactive and prints no JSON; hil eval,"
            " hil train and hil replay take --json"
        )
    if not args.speed > 0:
        raise UsageError(f"--speed {args.speed}: expected a positive number (inf for flat out)")
    profile = setup.robot(args.robot, args.model)
    track = setup.track(args.track)
    if args.replay:
        try:
            with ProgressDisplay("indexing", None, "MB", delay_s=1.0) as display:
                timeline = Timeline(
                    args.replay,
                    lambda at, size: display.update(at / MB, size / MB, info=args.replay),
                )
        except LogError as exc:  # not a log, or one the judge cannot replay (no rules)
            raise UsageError(str(exc)) from None
        except MALFORMED as exc:
            raise UsageError(malformed(args.replay, exc)) from None
        logged = timeline.metadata.get("track", {}).get("name")
        if logged and logged != track.name and args.track == DEFAULT_TRACK:
            track = setup.track(logged)  # draw the log's own track when it is a built-in
        return run_app(ReplayApp(profile, track, timeline))
    gains = {k: v for k in ("base", "kp", "kd") if (v := getattr(args, k)) is not None}
    setup.controller(args.controller, profile, **gains)  # bad input fails here, not in the UI
    split_spec(args.device)
    factory = numbered_logs(args) if records(args) else None
    return run_app(
        BenchApp(
            profile,
            track,
            args.controller,
            args.device,
            args.seed,
            args.tries,
            factory,
            speed=args.speed,
            learner=args.learner,
            episodes=args.episodes,
            gains=gains,
            judge=args.judge,
            robot_spec=args.robot,
        )
    )


def run_app(app) -> int:
    """Run a Textual app; its exit status. Textual prints an app's crash (a
    stylesheet it cannot read, an exception in a handler) and returns from
    run(), with return_code 1: the command must not say 0 then."""
    app.run()
    return app.return_code or 0


def register(sub) -> None:
    """The `hil tui` subcommand: options, help and run function."""
    p = sub.add_parser(
        "tui",
        help="the bench in a terminal UI (connect, train, evaluate, watch)",
        description="Open the terminal UI: choose and connect the device, choose"
        " and train the controller, run the five tries and watch the track with"
        " the robot on it, the sensor array, the motor commands and the results;"
        " every evaluation and training is recorded as hil eval and hil train"
        " record them. The options are the starting choices. Keys: c connect,"
        " d disconnect, 1-5 show the Run, Train, Device, Controller and Calibrate tabs,"
        " t train (on a robot: p pauses and resumes), e evaluate, s stop, space"
        " emergency stop, escape leave a text field, q quit.",
    )
    p.add_argument(
        "--controller",
        default="pd",
        type=controller_name,
        metavar="p|pd|FILE",
        help="p, pd or an agent file written by hil train (default: pd)",
    )
    add_gain_options(p)
    p.add_argument(
        "--device",
        default="sim",
        type=device_spec,
        metavar="KIND",
        help=device_help("as for hil eval"),
    )
    p.add_argument("--tries", type=count(MAX_TRIES), default=5, help="(default: 5)")
    p.add_argument(
        "--learner",
        default="sa-mimo",
        choices=tuple(LEARNERS),
        help="what the t key trains (default: sa-mimo)",
    )
    p.add_argument(
        "--episodes",
        type=count(MAX_EPISODES),
        default=2000,
        help=f"episodes the t key trains: on {TRAINING_TRACK} on the batched"
        f" simulator, on --track on a robot (default: 2000)",
    )
    p.add_argument(
        "--replay",
        metavar="LOG.mcap",
        help="play a log back in the same views (keys: p pause, . step, [ ] seek 5 s,"
        " + - speed, q quit)",
    )
    p.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="simulated seconds per second on --device sim (default: 1, real time;"
        " inf: as fast as it runs)",
    )
    add_judge_option(p, "asked in a dialog")
    add_robot_options(p)
    add_log_options(p)
    add_live_options(p)
    p.epilog = "example:\n  hil tui --device emulator --learner sa-mimo"
    p.set_defaults(run=tui_command)
