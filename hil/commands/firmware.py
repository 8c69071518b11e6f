"""`hil fil` (the firmware in the loop) and `hil export-policy`."""

from __future__ import annotations

import json
import signal
import sys
from pathlib import Path

from devices.robots.fil.build import BuildError, build, memory_use
from devices.robots.fil.harness import HarnessError
from devices.robots.fil.loop import FirmwareLoop
from devices.robots.fil.rig import Rig
from hil import __version__
from hil.commands.evaluate import TABLE_HEAD, print_results, table_row
from hil.controllers.policy_export import HEADER_MARKER, ExportError, pd_policy, q_policy
from hil.errors import UsageError
from hil.eval.standalone import on_board
from hil.eval.tries import evaluate
from hil.files import atomic_write, check_writable
from hil.learning.agent_file import AgentFileError, load_agent
from hil.options import setup
from hil.options.arguments import (
    MAX_PWM_TOP,
    MAX_TRIES,
    add_robot_options,
    controller_name,
    count,
    robot_name,
)
from hil.options.log import add_log_options, close_log, open_log
from hil.rules import ArrayGeometry, EpisodeRules
from hil.run_log import RunLog, record_setting

POLICY_MARKER = HEADER_MARKER.encode()


def check_policy_header(policy: str) -> None:
    """Refuse a file that is not a header from hil export-policy before
    building: gcc's errors on it would read as a broken toolchain."""
    path = Path(policy)
    if path.is_dir():
        raise UsageError(
            f"--standalone {policy}: is a folder, not a policy header (write one"
            f" with hil export-policy)"
        )
    try:
        with path.open("rb") as f:
            head = f.read(len(POLICY_MARKER))
    except FileNotFoundError:
        raise UsageError(
            f"--standalone {policy}: no such policy header (write one with hil export-policy)"
        ) from None
    except OSError as exc:
        raise UsageError(f"--standalone {policy}: cannot read it: {exc.strerror}") from None
    if head != POLICY_MARKER:
        raise UsageError(
            f"{policy}: not a policy header written by hil export-policy (it does"
            f" not begin with '{POLICY_MARKER.decode()}')"
        )


def _build(policy: str | None, pwm_top: int | None):
    if policy is not None:
        check_policy_header(policy)
    try:
        return build(Path(policy) if policy else None, pwm_top)
    except BuildError as exc:
        raise UsageError(str(exc)) from None


def fil_command(args) -> int:
    profile = setup.robot(args.robot, args.model)
    track = setup.track(args.track)
    firmware = _build(args.standalone, args.pwm_top)
    try:
        if args.standalone:
            return _standalone(args, firmware, profile, track)
        loop = FirmwareLoop(firmware, profile, track, clock=args.clock)
    except (HarnessError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    device = loop.open()
    recorder = open_log(args, "fil", track.name)
    if recorder is not None:
        recorder.metadata(
            "run",
            {
                "command": "fil",
                "device": device,
                "clock": args.clock,
                "perspective": "robot",
                "firmware": str(firmware.elf),
                "hil_version": __version__,
            },
        )
        record_setting(recorder, profile, track, scene=False)
        loop.tap = recorder.wire
    print(device, flush=True)
    print(
        f"hil fil: the firmware ({firmware.elf.name}) on simavr's atmega128 core, {args.clock}"
        f" clock, track {track.name}; pass --device {device} to hil eval; Ctrl-C to stop",
        file=sys.stderr,
        flush=True,
    )
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: loop.stop_event.set())
    try:
        loop.serve()
    finally:
        report = loop.report()
        loop.release()
        if recorder is not None:
            recorder.metadata("firmware_report", report)
            close_log(recorder)
        print("hil fil: " + json.dumps(report), file=sys.stderr, flush=True)
    return 0


def _standalone(args, firmware, profile, track) -> int:
    rig = Rig(firmware, profile, track)
    rules = EpisodeRules.for_run(track, profile)
    geometry = ArrayGeometry.of(profile)
    recorder = open_log(args, "fil-standalone", track.name)
    run_log = None
    if recorder is not None:
        run_log = RunLog(recorder)
        run_log.begin(
            profile,
            track,
            rules,
            geometry,
            {"controller": "on-board policy", "policy": args.standalone},
            "firmware (stand-alone)",
            args.seed,
        )
        recorder.attach(Path(args.standalone).name, Path(args.standalone).read_bytes(), "text/x-c")
    on_try = (
        None if args.json else (lambda k, r: print(table_row(k, r, rules.segments), flush=True))
    )
    if not args.json:
        print(
            f"stand-alone policy {args.standalone} on board | track {track.name} | robot"
            f" {profile.name} | seed {args.seed}"
        )
        print(TABLE_HEAD)
    try:
        results = evaluate(
            on_board(rig, rules, geometry), track, rules, args.tries, args.seed, run_log, on_try
        )
        timing = rig.timing.summary(rig.h.frequency)
    finally:
        rig.close()
        close_log(recorder, discard=run_log is not None and run_log.episode == 0)
    print_results(
        results,
        args.json,
        {"policy": args.standalone, "track": track.name, "seed": args.seed},
        {"firmware_timing": timing},
    )
    return 0


def export_policy_command(args) -> int:
    profile = setup.robot(args.robot, None)
    source = args.controller
    try:
        if source in setup.BASELINES:
            header = pd_policy(setup.BASELINES[source](profile.ts_s), profile, source)
        else:
            header = q_policy(load_agent(source), profile, Path(source).name)
    except (AgentFileError, ExportError) as exc:
        raise UsageError(str(exc)) from None
    out = Path(args.out)
    check_writable(out, args.force)
    with atomic_write(out) as f:
        f.write(header.text.encode())
    summary = {"out": str(out), "kind": header.kind, "states": header.states}
    if args.size:
        firmware = _build(str(out), None)
        summary["memory"] = memory_use(firmware.elf)
        summary["memory_protocol_only"] = memory_use(_build(None, None).elf)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        what = f"{header.states}-state table" if header.kind == "q" else "P/PD formula"
        print(
            f"wrote {out}: {what}; build with make -C devices/firmware POLICY={out.resolve()},"
            f" or run it with hil fil --standalone {out}"
        )
        if args.size:
            m, p = summary["memory"], summary["memory_protocol_only"]
            print(
                f"flash {m['flash_bytes']} of {m['flash_of']} bytes (protocol alone"
                f" {p['flash_bytes']}), RAM {m['ram_bytes']} of {m['ram_of']} bytes (protocol"
                f" alone {p['ram_bytes']})"
            )
    return 0


def register(sub) -> None:
    """The `hil fil` and `hil export-policy` subcommands: options, help and run function."""
    p = sub.add_parser(
        "fil",
        help="run the reference firmware on simavr, as a robot on a pty",
        description="Build the reference firmware (devices/firmware/, ATmega64)"
        " and run it on simavr's atmega128 core, its USART0 on a pty and its pins"
        " wired to the simulator. The first line printed is the --device string"
        " for hil eval. With --standalone POLICY.h the firmware drives on board"
        " with an exported policy and this command runs the five tries itself."
        " Needs Debian's gcc-avr, avr-libc, libsimavr-dev and libelf-dev"
        " (docs/firmware.md).",
    )
    p.add_argument(
        "--clock",
        choices=("virtual", "realtime"),
        default="virtual",
        help="virtual: simulated time waits for the bench's answer to each sample, so"
        " runs are reproducible; realtime: it follows the wall clock (default:"
        " virtual)",
    )
    p.add_argument(
        "--pwm-top",
        type=count(MAX_PWM_TOP),
        metavar="N",
        help=f"build with timer 1 counting 0..N, at most {MAX_PWM_TOP} (default 9999:"
        " 1.6 kHz, duty steps of 1e-4; 799: 20 kHz, steps of 1/800)",
    )
    p.add_argument(
        "--standalone",
        metavar="POLICY.h",
        help="build with this policy (from hil export-policy) and run the five tries"
        " on board, with no host",
    )
    p.add_argument(
        "--tries", type=count(MAX_TRIES), default=5, help="with --standalone (default: 5)"
    )
    add_robot_options(p)
    add_log_options(p)
    p.epilog = "example:\n  hil fil --tries 5"
    p.set_defaults(run=fil_command)

    p = sub.add_parser(
        "export-policy",
        help="a controller as C for the firmware's stand-alone mode",
        description="Write a trained agent (its greedy action for every state, with"
        " the state computed on board exactly as the bench computes it) or the P/PD"
        " gains as a C header for devices/firmware (make POLICY=FILE).",
    )
    p.add_argument(
        "controller",
        type=controller_name,
        metavar="AGENT.npz|p|pd",
        help="an agent file written by hil train, or the p or pd controller",
    )
    p.add_argument(
        "--out",
        required=True,
        metavar="FILE.h",
        help="the C header to write (the firmware's policy.h)",
    )
    p.add_argument(
        "--robot",
        type=robot_name,
        metavar="NAME|FILE",
        help="the robot profile the agent was trained with (default: paper)",
    )
    p.add_argument("--force", action="store_true", help="overwrite --out")
    p.add_argument(
        "--size",
        action="store_true",
        help="build the firmware with it and report flash and RAM use (avr-size)",
    )
    p.add_argument("--json", action="store_true", help="print JSON")
    p.epilog = "example:\n  hil export-policy pd --out policy.h"
    p.set_defaults(run=export_policy_command)
