"""`hil ports`: the serial ports pyserial finds."""

from __future__ import annotations

import json

from serial.tools import list_ports


def ports_command(args) -> int:
    rows = [
        {"device": p.device, "description": p.description, "hwid": p.hwid}
        for p in sorted(list_ports.comports(), key=lambda p: p.device)
    ]
    if args.json:
        print(json.dumps(rows, indent=2))
    elif not rows:
        print(
            "no serial ports found (a pty from `hil emulate` is not listed; use the device"
            " string it prints)"
        )
    else:
        for r in rows:
            print(f"{r['device']:<20} {r['description']}  [{r['hwid']}]")
    return 0


def register(sub) -> None:
    """The `hil ports` subcommand: options, help and run function."""
    p = sub.add_parser("ports", help="list the serial ports pyserial finds")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.epilog = "example:\n  hil ports --json"
    p.set_defaults(run=ports_command)
