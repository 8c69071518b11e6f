"""`hil emulate`: the virtual robot on a pty, a TCP port or a CAN bus."""

from __future__ import annotations

import json
import signal
import sys

import can

from devices.robots.can_emulator import CanEmulator
from devices.robots.emulator import Emulator
from devices.robots.endpoint import Faults
from devices.transports.can import parse_can
from devices.transports.emulator import MODES as EMULATOR_MODES
from devices.transports.serial import MAX_BAUD
from hil import __version__
from hil.errors import UsageError
from hil.options import setup
from hil.options.arguments import add_robot_options, count, non_negative, positive
from hil.options.log import add_log_options, close_log, open_log
from hil.run_log import record_setting


def emulate_command(args) -> int:
    profile = setup.robot(args.robot, args.model)
    track = setup.track(args.track)
    for name in ("ber", "drop", "duplicate"):
        value = getattr(args, name)
        if not 0 <= value <= 1:
            raise UsageError(f"--{name} {value}: expected a probability between 0 and 1")
    faults = Faults(
        bit_error_rate=args.ber,
        drop=args.drop,
        duplicate=args.duplicate,
        latency_s=args.latency_ms / 1000,
        disconnect_after_s=args.disconnect_after,
        seed=args.seed,
    )
    robot = setup.emulated_robot(profile, track, args.mode, faults)
    if args.transport.startswith("can:"):
        try:
            interface, channel, _ = parse_can(args.transport[4:])
            emulator = CanEmulator(robot, interface, channel)
            device = emulator.open()
        except (ValueError, OSError, can.CanError, ImportError) as exc:
            raise UsageError(f"--transport {args.transport}: {exc}") from None
    else:
        emulator = Emulator(robot, args.transport, args.baud)
        try:
            device = emulator.open()
        except (ValueError, OSError) as exc:
            raise UsageError(str(exc)) from None
    recorder = open_log(args, "emulate", f"{args.mode}-{track.name}")
    if recorder is not None:
        # the robot's side of the link: rx is what the bench sent, tx what the robot sent
        recorder.metadata(
            "run",
            {
                "command": "emulate",
                "device": device,
                "mode": args.mode,
                "perspective": "robot",
                "hil_version": __version__,
                "log_clock": "wall",
            },
        )
        record_setting(recorder, profile, track, scene=False)
        emulator.tap = recorder.wire  # serial: byte chunks; CAN: frames with their id
    print(device, flush=True)
    print(
        f"hil emulate: {args.mode} robot on {track.name}; {how_to_reach(device)}; Ctrl-C to stop",
        file=sys.stderr,
        flush=True,
    )
    # Ctrl-C and SIGTERM end the loop between two messages, not inside a
    # write to the log, so the log closes whole
    previous = {
        sig: signal.signal(sig, lambda *_: emulator.stop_event.set())
        for sig in (signal.SIGINT, signal.SIGTERM)
    }
    try:
        emulator.serve()
    except KeyboardInterrupt:
        pass
    finally:
        emulator.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        report = robot.report()
        if recorder is not None:
            recorder.metadata("robot_report", report)
            close_log(recorder)
        print("hil emulate: " + json.dumps(report), file=sys.stderr, flush=True)
    return 0


def how_to_reach(device: str) -> str:
    """What a bench does to reach the robot on `device`. python-can's virtual
    bus lives in one process's memory: a hil eval elsewhere would find no
    robot on a bus of the same name, so say what does work."""
    if not device.startswith("can:virtual:"):
        return f"pass --device {device} to hil eval"
    return (
        f"{device} is python-can's virtual bus, which only this process sees: a hil eval in"
        f" another process cannot reach it. Across processes use --transport can:serial:pty"
        f" (python-can's serial interface on a pty pair; it prints the can:serial:/dev/pts/N to"
        f" pass to hil eval --device) or a real bus (can:socketcan:can0); hil eval --device"
        f" emulator serves this robot in its own process"
    )


def register(sub) -> None:
    """The `hil emulate` subcommand: options, help and run function."""
    p = sub.add_parser(
        "emulate",
        help="serve the simulated robot over the wire protocol (pty, TCP or CAN)",
        description="Run the simulator behind the wire protocol of"
        " docs/protocol.md on a pty (a real tty), a TCP port or a CAN bus. The first line"
        " printed is the --device string for hil eval. Faults can be injected on"
        " what the robot sends.",
    )
    p.add_argument(
        "--transport",
        default="pty",
        metavar="pty|tcp:PORT|can:IFACE:CHANNEL",
        help="pty (default), tcp:PORT (tcp:0 picks a free port), or a python-can"
        " bus: can:serial:pty (python-can's serial interface on a pty pair this"
        " command makes; prints the can:serial:/dev/pts/N for hil eval),"
        " can:socketcan:can0; can:virtual:NAME reaches only benches in this"
        " process",
    )
    p.add_argument(
        "--mode",
        choices=EMULATOR_MODES,
        default="lockstep",
        help="lockstep: step when a command arrives (scores equal --device sim);"
        " realtime: run on its own clock at Ts (default: lockstep)",
    )
    p.add_argument(
        "--baud",
        type=count(MAX_BAUD),
        help=f"pace both directions to this baud rate (8N1, at most {MAX_BAUD})",
    )
    p.add_argument("--ber", type=float, default=0.0, help="bit error rate on what the robot sends")
    p.add_argument("--drop", type=float, default=0.0, help="probability of dropping a frame")
    p.add_argument(
        "--duplicate", type=float, default=0.0, help="probability of sending a frame twice"
    )
    p.add_argument("--latency-ms", type=non_negative, default=0.0, help="added latency per frame")
    p.add_argument(
        "--disconnect-after",
        type=positive,
        metavar="S",
        help="the link goes dead S seconds after the bench's first byte",
    )
    add_robot_options(p)
    add_log_options(p)
    p.epilog = "example:\n  hil emulate --mode realtime --ber 1e-5"
    p.set_defaults(run=emulate_command)
