"""`hil tracks`: the built-in tracks."""

from __future__ import annotations

import json
import math

from devices.world.tracks import builtin_names, resolve_track
from devices.world.tracks.loader import builtin_path


def tracks_command(args) -> int:
    rows = []
    for name in builtin_names():
        t = resolve_track(name)
        rows.append(
            {
                "name": name,
                "segments": len(t.segments),
                "length_m": round(t.length_m, 3),
                "closed": t.closed,
                "min_radius_m": min(
                    (s.radius_m for s in t.segments if s.kind == "arc"), default=math.inf
                ),
                "time_limit_s": t.time_limit_s,
                "description": t.description,
                "file": str(builtin_path(name)),
            }
        )
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"{'name':<16} {'segments':>8} {'length':>8} {'min radius':>10}  description")
    for r in rows:
        print(
            f"{r['name']:<16} {r['segments']:>8} {r['length_m']:>7.2f}m"
            f" {r['min_radius_m']:>9.2f}m  {r['description']}"
        )
    print("Any --track also takes a path to a track file; the format is in docs/tracks.md.")
    return 0


def register(sub) -> None:
    """The `hil tracks` subcommand: options, help and run function."""
    p = sub.add_parser(
        "tracks",
        help="list the built-in tracks",
        description="List the built-in tracks. Any command that takes --track"
        " also takes a path to a track TOML file (see docs/tracks.md).",
    )
    p.add_argument("--json", action="store_true", help="print JSON")
    p.epilog = "example:\n  hil tracks --json"
    p.set_defaults(run=tracks_command)
