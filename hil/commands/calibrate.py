"""`hil calibrate`: fit a robot profile's physical fields to logs of a real robot."""
from __future__ import annotations

import json
from pathlib import Path

from hil import setup
from hil.arguments import count, positive_int, robot_name, track_name
from hil.calibration.candidate import BaseProfile
from hil.calibration.fields import DEFAULT_FIT, FIELDS, parse_fields
from hil.calibration.fit import Calibration, calibrate
from hil.calibration.logged import read_tries
from hil.calibration.profile_file import calibrated_text
from hil.commands.offline import reading
from hil.errors import UsageError
from hil.files import atomic_write, check_writable
from hil.progress import ProgressDisplay


def _report(cal: Calibration) -> str:
    rows = [f"{'field':<26} {'base':>8} {'fitted':>9} {'95% interval':>21}  identified"]
    for f in cal.fields:
        interval = f"{f.low:.4g} to {f.high:.4g}" if f.identified else "-"
        rows.append(f"{f.field.name:<26} {f.base:>8.4g} {f.value:>9.4g} {interval:>21}  "
                    + ("yes" if f.identified else "no: left at the base's value"))
    rows.append(f"residual RMS {cal.rms_base:.2f} -> {cal.rms_fit:.2f} (in the logs' own scatter);"
                f" median segment-time error {100 * cal.segment_error_base:.1f}% ->"
                f" {100 * cal.segment_error_fit:.1f}%; {cal.tries} tries, {cal.evaluations}"
                f" simulations, {cal.starts} starting points")
    if not cal.replicated:
        rows.append("warning: no try repeats another (one controller, one direction), so the"
                    " logs' scatter is a guess (two frames, 5 mrad) and the intervals with it")
    return "\n".join(rows)


def calibrate_command(args) -> int:
    try:
        fields = parse_fields(args.fit) if args.fit else tuple(FIELDS[n] for n in DEFAULT_FIT)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    base = BaseProfile.load(args.robot)
    try:
        for f in fields:
            base.value(f)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    out = Path(args.out)
    check_writable(out, args.force)
    logs = [Path(p) for p in args.logs]
    track = setup.track(args.track) if args.track else None
    with reading(args.logs):
        runs = read_tries(logs, track)
    profile = base.profile
    if runs.geometry.lateral_m.size != profile.sensor_count:
        raise UsageError(f"the logs' robot has {runs.geometry.lateral_m.size} sensors and the base"
                         f" profile {profile.name} {profile.sensor_count}: give --robot the profile"
                         f" the runs were logged with")
    # the fit stops when it converges: the number of simulations is not known beforehand
    with ProgressDisplay("calibrating", None, "simulations", quiet=args.json) as display:
        def progress(evaluations: int, rms: float) -> None:
            display.update(evaluations, info=f"residual RMS {rms:.2f}")

        cal = calibrate(base, runs, fields, replicas=args.replicas, starts=args.starts,
                        progress=progress, seed=args.seed)
    name = args.name or out.stem
    with atomic_write(out, "w") as f:
        f.write(calibrated_text(base, cal, logs, name))
    if args.json:
        print(json.dumps({"profile": str(out), "base": profile.name, "tries": cal.tries,
                          "skipped": runs.skipped, "fields": [f.as_dict() for f in cal.fields],
                          "rms_base": cal.rms_base, "rms_fit": cal.rms_fit,
                          "segment_error_base": cal.segment_error_base,
                          "segment_error_fit": cal.segment_error_fit,
                          "evaluations": cal.evaluations, "replicated": cal.replicated}, indent=2))
        return 0
    print(f"calibrated {profile.name} from {cal.tries} tries on {runs.track.name}"
          + (f" ({len(runs.skipped)} not usable: {'; '.join(runs.skipped)})" if runs.skipped else ""))
    print(_report(cal))
    print(f"profile: {out}")
    return 0


def register(sub) -> None:
    """The `hil calibrate` subcommand: options, help and run function."""
    p = sub.add_parser(
        "calibrate", help="fit a robot profile to logs of P/PD runs on a real robot",
        description="Drive the logged P and PD tries again in the simulator, closed loop with"
        " their own gains, and fit the named fields of --robot until the simulated tries'"
        " segment times and tracking errors match the logged ones (no ground truth needed:"
        " the markers judge both). Fields the logs cannot pin down are left at --robot's"
        " values and said to be. Writes a profile file for --robot everywhere else."
        " docs/calibration.md.")
    p.add_argument("logs", nargs="+", metavar="LOG.mcap", help="logs of hil eval runs of P or PD")
    p.add_argument("--robot", type=robot_name, default="paper-real", metavar="NAME|FILE",
                   help="the profile to start from and to fill in the fields not fitted"
                        " (default: paper-real)")
    p.add_argument("--fit", metavar="FIELD,...",
                   help=f"fields to fit (default: {','.join(DEFAULT_FIT)}); any of"
                        f" {', '.join(FIELDS)}")
    p.add_argument("--out", required=True, metavar="PROFILE.toml", help="the profile to write")
    p.add_argument("--name", help="the profile's name (default: the file's stem)")
    p.add_argument("--track", type=track_name, metavar="NAME|FILE",
                   help="the course the runs drove (default: the one the logs name)")
    p.add_argument("--replicas", type=count(64), default=8,
                   help="simulated tries per logged one, averaged (default: 8)")
    p.add_argument("--starts", type=count(16), default=2,
                   help="fits from different starting points, compared (default: 2)")
    p.add_argument("--seed", type=positive_int, default=1, help="noise and starts (default: 1)")
    p.add_argument("--force", action="store_true", help="overwrite --out")
    p.add_argument("--json", action="store_true", help="the report as JSON")
    p.epilog = ("example:\n  hil calibrate p45.mcap p75.mcap pd.mcap --robot paper-real --out my-robot.toml\n"
                "  hil calibrate p.mcap --fit motors.max_rpm,tyres.mu,motors.dead_band"
                " --out my-robot.toml --force")
    p.set_defaults(run=calibrate_command)
