"""`hil calibrate`: fit a robot profile's physical fields to logs of a real robot."""

from __future__ import annotations

import json
from pathlib import Path

from hil.calibration.fields import DEFAULT_FIT, FIELDS
from hil.calibration.session import fit_and_write, prepare, report_text
from hil.commands.offline import reading
from hil.files import check_writable
from hil.options import setup
from hil.options.arguments import at_most, count, positive_int, robot_name, track_name
from hil.progress import ProgressDisplay


def calibrate_command(args) -> int:
    out = Path(args.out)
    check_writable(out, args.force)
    logs = [Path(p) for p in args.logs]
    track = setup.track(args.track) if args.track else None
    with reading(args.logs):
        prepared = prepare(args.robot, logs, args.fit, track)
    # the fit stops when it converges: the number of simulations is not known beforehand
    with ProgressDisplay("calibrating", None, "simulations", quiet=args.json) as display:

        def progress(evaluations: int, rms: float) -> None:
            display.update(evaluations, info=f"residual RMS {rms:.2f}")

        cal = fit_and_write(
            prepared, out, args.name, args.replicas, args.starts, args.search, args.seed, progress
        )
    runs = prepared.runs
    if args.json:
        print(
            json.dumps(
                {
                    "profile": str(out),
                    "base": prepared.base.profile.name,
                    "tries": cal.tries,
                    "skipped": runs.skipped,
                    "fields": [f.as_dict() for f in cal.fields],
                    "rms_base": cal.rms_base,
                    "rms_fit": cal.rms_fit,
                    "segment_error_base": cal.segment_error_base,
                    "segment_error_fit": cal.segment_error_fit,
                    "evaluations": cal.evaluations,
                    "replicated": cal.replicated,
                },
                indent=2,
            )
        )
        return 0
    print(
        f"calibrated {prepared.base.profile.name} from {cal.tries} tries on {runs.track.name}"
        + (f" ({len(runs.skipped)} not usable: {'; '.join(runs.skipped)})" if runs.skipped else "")
    )
    print(report_text(cal))
    print(f"profile: {out}")
    return 0


def register(sub) -> None:
    """The `hil calibrate` subcommand: options, help and run function."""
    p = sub.add_parser(
        "calibrate",
        help="fit a robot profile to logs of P/PD runs on a real robot",
        description="Drive the logged P and PD tries again in the simulator, closed loop with"
        " their own gains, and fit the named fields of --robot until the simulated tries'"
        " segment times and tracking errors match the logged ones (no ground truth needed:"
        " the markers judge both). Fields the logs cannot pin down are left at --robot's"
        " values and said to be. Writes a profile file for --robot everywhere else."
        " docs/calibration.md.",
    )
    p.add_argument("logs", nargs="+", metavar="LOG.mcap", help="logs of hil eval runs of P or PD")
    p.add_argument(
        "--robot",
        type=robot_name,
        default="paper-real",
        metavar="NAME|FILE",
        help="the profile to start from and to fill in the fields not fitted (default: paper-real)",
    )
    p.add_argument(
        "--fit",
        metavar="FIELD,...",
        help=f"fields to fit (default: {','.join(DEFAULT_FIT)}); any of {', '.join(FIELDS)}",
    )
    p.add_argument("--out", required=True, metavar="PROFILE.toml", help="the profile to write")
    p.add_argument("--name", help="the profile's name (default: the file's stem)")
    p.add_argument(
        "--track",
        type=track_name,
        metavar="NAME|FILE",
        help="the course the runs drove (default: the one the logs name)",
    )
    p.add_argument(
        "--replicas",
        type=count(64),
        default=8,
        help="simulated tries per logged one, averaged (default: 8)",
    )
    p.add_argument(
        "--starts",
        type=count(16),
        default=2,
        help="local fits, from the best of the base and the search's points, compared (default: 2)",
    )
    p.add_argument(
        "--search",
        type=at_most(1024),
        default=32,
        help="points spread over the fields' ranges, whose best start the fits (default: 32; 0: from the base only)",
    )
    p.add_argument("--seed", type=positive_int, default=1, help="noise and starts (default: 1)")
    p.add_argument("--force", action="store_true", help="overwrite --out")
    p.add_argument("--json", action="store_true", help="the report as JSON")
    p.epilog = (
        "example:\n  hil calibrate p45.mcap p75.mcap pd.mcap --robot paper-real --out my-robot.toml\n"
        "  hil calibrate p.mcap --fit motors.max_rpm,tyres.mu,motors.dead_band"
        " --out my-robot.toml --force"
    )
    p.set_defaults(run=calibrate_command)
