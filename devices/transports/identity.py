"""What a robot's INFO identity says about the course and the robot profile
it is made for.

The identity is free text of at most 64 bytes (docs/protocol.md, INFO). A
robot that knows which track it is on and which robot profile it is says so
there in clauses `robot NAME` and `track NAME`, each after ': ' or ', ', as
the emulator does: 'hil emulator: robot paper-real, track paper-complex,
lockstep'. The bench checks them against its --robot and --track at the
hello (hil.eval.tries.check_fits_profile); a robot that names neither (the
firmware, a robot of one's own) is not checked for them."""

from __future__ import annotations

import re

IDENTITY_BYTES = 64  # INFO carries at most this much text
_CLAUSE = re.compile(r"(?:^|[:,] )(robot|track) ([^,]+)")


def named(identity: str) -> dict[str, str]:
    """{'robot': NAME, 'track': NAME} for the clauses the identity has."""
    return {kind: name.strip() for kind, name in _CLAUSE.findall(identity)}


def identity_naming(head: str, robot: str, track: str, tail: str) -> str:
    """'HEAD: robot ROBOT, track TRACK, TAIL', leaving out a name that would
    not be read back whole (a comma in it, or too long for the 64 bytes):
    a clause cut short would name another track."""
    clauses = [
        f"robot {robot}" if "," not in robot else "",
        f"track {track}" if "," not in track else "",
    ]
    for drop in (None, 1, 0):
        if drop is not None:
            clauses[drop] = ""
        text = f"{head}: {', '.join(c for c in (*clauses, tail) if c)}"
        if len(text.encode()) <= IDENTITY_BYTES:
            return text
    return head[:IDENTITY_BYTES]
