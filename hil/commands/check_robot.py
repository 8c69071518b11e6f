"""`hil check-robot`: a robot checked against docs/protocol.md, clause by clause."""

from __future__ import annotations

import json

from devices.device import DeviceInFront
from devices.transports.protocol_device import ProtocolDevice
from hil.conformance import check_robot
from hil.errors import UsageError
from hil.options import setup
from hil.options.arguments import add_robot_options, device_help, device_spec, positive_seconds


def check_robot_command(args) -> int:
    profile = setup.robot(args.robot, args.model)
    track = setup.track(args.track)
    device = setup.device(args.device, profile, track)
    inner = device
    while isinstance(inner, DeviceInFront):  # a served robot, a pace: the wire behind
        inner = inner.device
    if not isinstance(inner, ProtocolDevice):
        raise UsageError(
            f"--device {args.device}: hil check-robot checks a robot that speaks the"
            " wire protocol (serial:PORT, can:..., emulator, firmware, mock:...);"
            " this one has no wire"
        )
    try:
        verdicts = check_robot(device, args.start_wait)
    finally:
        device.stop()
        device.close()
    broken = [v for v in verdicts if v.outcome == "broken"]
    if args.json:
        print(
            json.dumps(
                {
                    "device": args.device,
                    "clauses": [v.as_dict() for v in verdicts],
                    "kept": sum(v.outcome == "kept" for v in verdicts),
                    "broken": len(broken),
                },
                indent=2,
            )
        )
    else:
        for v in verdicts:
            detail = f" ({v.detail})" if v.detail else ""
            where = (
                f" [docs/protocol.md: {v.section}]" if v.section and v.outcome == "broken" else ""
            )
            print(f"{v.outcome:<14} {v.clause}{detail}{where}")
        kept = sum(v.outcome == "kept" for v in verdicts)
        print(
            f"{kept} clauses kept, {len(broken)} broken, {len(verdicts) - kept - len(broken)}"
            f" not applicable"
        )
    return 1 if broken else 0


def register(sub) -> None:
    """The `hil check-robot` subcommand: options, help and run function."""
    p = sub.add_parser(
        "check-robot",
        help="check a robot against the wire protocol's clauses",
        description="Drive a robot through the hello, an episode's start, a step,"
        " a resent command, a stale command, garbage on the line, the watchdog"
        " and a stop, and print which clauses of docs/protocol.md it keeps and"
        " which it breaks. Exit status 1 if any is broken. The robot is commanded"
        " zero duty except once, at 0.1 duty, for the watchdog to stop (about"
        " 0.2 s): lift its wheels or give it room.",
    )
    p.add_argument(
        "--device",
        required=True,
        type=device_spec,
        metavar="KIND",
        help=device_help("the robot to check", default=None),
    )
    p.add_argument(
        "--start-wait",
        type=positive_seconds,
        default=30.0,
        metavar="SECONDS",
        help="how long to wait for a person to start a robot that needs its operator (default: 30)",
    )
    add_robot_options(p)
    p.epilog = "example:\n  hil check-robot --device serial:/dev/ttyUSB0"
    p.set_defaults(run=check_robot_command)
