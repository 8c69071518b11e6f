"""`hil tune`: grid search of P/PD gains."""

from __future__ import annotations

import json

from hil.eval.tune import grid, tune
from hil.options import setup
from hil.options.arguments import TRAINING_TRACK, add_robot_options, positive_int
from hil.progress import ProgressDisplay


def tune_command(args) -> int:
    profile = setup.robot(args.robot, args.model)
    track = setup.track(args.track)
    points = len(grid(args.controller))
    limit = int(track.time_limit_s / profile.ts_s)

    # the steps of the batch, to the time limit: the time left is at most what is shown
    with ProgressDisplay("tuning", limit, "steps", quiet=args.json) as display:

        def progress(steps: int, running: int) -> None:
            display.update(steps, info=f"{running} of {2 * points} robots still driving")

        ranked = tune(profile, track, args.controller, args.seed, progress)
    if args.json:
        print(
            json.dumps(
                {
                    "controller": args.controller,
                    "track": track.name,
                    "robot": profile.name,
                    "grid_points": points,
                    "best": ranked[0].as_dict(),
                    "top": [c.as_dict() for c in ranked[: args.top]],
                },
                indent=2,
            )
        )
        return 0
    print(
        f"tuned {args.controller} on {track.name}: {points} gain sets x 2 directions,"
        f" ranked by the worse direction's score"
    )
    print(f"{'base':>5} {'kp':>5} {'kd':>6} {'worst':>8} {'forward':>8} {'reverse':>8}  ends")
    for c in ranked[: args.top]:
        print(
            f"{c.base:>5.2f} {c.kp:>5.2f} {c.kd:>6.3f} {c.worst_score:>8.2f} {c.scores[0]:>8.2f}"
            f" {c.scores[1]:>8.2f}  {'/'.join(c.ends)}"
        )
    return 0


def register(sub) -> None:
    """The `hil tune` subcommand: options, help and run function."""
    p = sub.add_parser(
        "tune",
        help="grid-search P or PD gains on the batched simulator",
        description="Try a grid of base speeds and gains, every point in both"
        " directions, all robots in one batch; rank by the worse direction's score.",
    )
    p.add_argument(
        "--controller", default="pd", choices=tuple(setup.BASELINES), help="(default: pd)"
    )
    p.add_argument("--top", type=positive_int, default=5, help="rows to show (default: 5)")
    add_robot_options(p, TRAINING_TRACK)
    p.epilog = "example:\n  hil tune --controller pd --track paper-complex"
    p.set_defaults(run=tune_command)
