"""`hil eval`: the five-try protocol on any device."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from hil.errors import UsageError
from hil.eval.referee import terminal_referee
from hil.eval.tries import JudgeError, choose_judge, evaluate_on_device
from hil.judge import EpisodeResult
from hil.options import setup
from hil.options.arguments import (
    MAX_TRIES,
    add_gain_options,
    add_judge_option,
    add_operator_wait_option,
    add_robot_options,
    controller_name,
    count,
    device_help,
    device_spec,
)
from hil.options.log import add_live_options, add_log_options, close_log, open_log
from hil.rules import DEVICE_ENDS
from hil.run_log import RunLog, describe_link, link_summary


def eval_command(args) -> int:
    profile = setup.robot(args.robot, args.model)
    track = setup.track(args.track)
    controller = setup.controller(args.controller, profile, args.base, args.kp, args.kd)
    device = setup.device(args.device, profile, track)
    device.operator_wait_s = args.operator_wait
    header = (
        f"controller {describe(controller)} | track {track.name} ({len(track.segments)}"
        f" segments, {track.length_m:.2f} m) | robot {profile.name}"
        f" ({profile.motion}) | device {args.device} | seed {args.seed}"
    )
    total = len(track.segments)
    on_try = None if args.json else (lambda k, r: print(table_row(k, r, total), flush=True))
    recorder = open_log(args, "eval", f"{controller.name}-{track.name}")
    run_log = None
    if recorder is not None:
        run_log = RunLog(recorder)
        device.set_tap(run_log.wire)  # from the hello on
    agent = Path(args.controller) if args.controller.endswith(".npz") else None
    try:
        with device:
            judge = choose_judge(args.judge, device.info, track)
            if device.info.operator:
                print(
                    f"hil eval: the robot waits for its operator before each try: place it on"
                    f" the start line and press its start button (each try waits up to"
                    f" {args.operator_wait:g} s; --operator-wait)",
                    file=sys.stderr,
                )
            if not args.json:
                print(f"{header} | judge {judge}")
                print(TABLE_HEAD)
            rules, results = evaluate_on_device(
                device,
                controller,
                profile,
                track,
                args.tries,
                args.seed,
                judge,
                run_log,
                args.device,
                agent,
                on_try,
                referee=terminal_referee(total) if judge == "operator" else None,
            )
    except JudgeError as exc:
        raise UsageError(f"--judge {args.judge}: {exc}") from None
    finally:
        # a run that never reached its first episode recorded nothing worth keeping
        close_log(recorder, discard=run_log is not None and run_log.episode == 0)
    link = link_summary(device)
    print_results(
        results,
        args.json,
        {
            "controller": controller.config(),
            "track": track.name,
            "robot": profile.name,
            "kinematics": profile.motion,
            "device": args.device,
            "seed": args.seed,
            "judge": rules.judge,
            "segments_total": rules.segments,
        },
        {"link": link},
    )
    if link is not None and not args.json:
        print(describe_link(link))
    if device.refused:
        print(
            f"hil eval: the robot refused the session in try {len(results)}; tries"
            f" {len(results) + 1}-{args.tries} were not run",
            file=sys.stderr,
        )
    return report_device_ends(results, "hil eval")


def report_device_ends(results: list[EpisodeResult], prog: str) -> int:
    """Each try that the device ended, and why, on stderr; exit status 1 if any."""
    ended = [(k, r) for k, r in enumerate(results, 1) if r.end in DEVICE_ENDS]
    for k, r in ended:
        print(f"{prog}: try {k} ended {r.end}: {r.detail}", file=sys.stderr)
    return 1 if ended else 0


def print_results(
    results: list[EpisodeResult], as_json: bool, context: dict, after: dict | None = None
) -> None:
    """The tries and the best of them: one JSON object (`context`, the tries,
    the best, then `after`), or the table's closing line. A try the device
    ended (the link, a fault, the protocol) has no valid score: the best is
    of the others, and there is none when every try was."""
    valid = [i for i, r in enumerate(results) if r.end not in DEVICE_ENDS]
    best = max(valid, key=lambda i: results[i].score) if valid else None
    if as_json:
        print(
            json.dumps(
                {
                    **context,
                    "tries": [{"try": k, **r.as_dict()} for k, r in enumerate(results, 1)],
                    "best_score": None if best is None else results[best].score,
                    "best_try": None if best is None else best + 1,
                    **(after or {}),
                },
                indent=2,
            )
        )
        return
    if best is None:
        ends = sorted({r.end for r in results})
        print(f"no valid score: the device ended every try ({', '.join(ends)})")
    else:
        print(f"best score {results[best].score:.2f} (try {best + 1} of {len(results)})")
    for k, r in enumerate(results, 1):
        if r.disagreement:
            print(
                f"try {k}: the counts disagree ({r.disagreement}); the {r.judge} count is credited"
            )


TABLE_HEAD = f"{'try':>3}  {'direction':<9}  {'segments':>8}  {'time [s]':>8}  {'score':>8}  end"


def table_row(k: int, r: EpisodeResult, total: int) -> str:
    return (
        f"{k:>3}  {r.direction:<9}  {f'{r.segments}/{total}':>8}  {r.time_s:>8.2f}"
        f"  {r.score:>8.2f}  {r.end}"
    )


def describe(controller) -> str:
    cfg = controller.config()
    params = ", ".join(
        f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}"
        for k, v in cfg.items()
        if k != "controller"
    )
    return f"{cfg['controller']} ({params})"


def register(sub) -> None:
    """The `hil eval` subcommand: options, help and run function."""
    p = sub.add_parser(
        "eval",
        help="the paper's five-try evaluation of a controller, on the simulator or a robot",
        description="Run the five-try protocol on --device (the in-process"
        " simulator, the emulator, the firmware on simavr, a robot on a serial port"
        " or CAN bus): one episode per try, each in a"
        " random direction (from --seed), then a table of the tries and the best"
        " score. The same seed prints the same output, byte for byte.",
    )
    p.add_argument(
        "--tries",
        type=count(MAX_TRIES),
        default=5,
        help=f"episodes to run (default: 5, at most {MAX_TRIES:,})",
    )
    p.add_argument(
        "--controller",
        default="pd",
        type=controller_name,
        metavar="p|pd|FILE",
        help="p: the paper's proportional controller; pd: proportional-derivative;"
        " or an agent file written by hil train (default: pd)",
    )
    add_gain_options(p)
    p.add_argument(
        "--device",
        default="sim",
        type=device_spec,
        metavar="KIND",
        help=device_help("where the robot is"),
    )
    add_judge_option(p)
    add_operator_wait_option(p)
    add_robot_options(p)
    add_log_options(p)
    add_live_options(p)
    p.epilog = (
        "examples:\n  hil eval --tries 5\n"
        "  hil eval --controller sa-mimo-s0.npz --device serial:/dev/ttyUSB0 --judge markers"
    )
    p.set_defaults(run=eval_command)
