"""A JSON document written field by field, its long lists item by item.

`json.dumps(..., indent=2)` encodes with the standard library's pure-Python
encoder (its C encoder serves only compact output) and needs the whole
document in memory: for `hil replay --json` on a night's training log, whose
list of episodes without frames runs to hundreds of thousands of entries,
that was a third of the command's time. Here the document's fields keep the
indented layout, and each item of a streamed list is one compact line,
encoded by the C encoder as it comes from its iterator.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from typing import IO, Any


class Streamed:
    """A list field whose items come from an iterator, written one a line."""

    def __init__(self, items: Iterable[Any]) -> None:
        self.items = items


def _indented(value: Any, depth: int) -> str:
    text = json.dumps(value, indent=2)
    return text.replace("\n", "\n" + "  " * depth)


def write_document(fields: Iterable[tuple[str, Any]], out: IO[str]) -> None:
    """`{key: value, ...}` to `out`, in the fields' order, as valid JSON; a
    `Streamed` value is written as a list, item after item."""
    out.write("{")
    first = True
    for key, value in fields:
        out.write(("\n" if first else ",\n") + "  " + json.dumps(key) + ": ")
        first = False
        if isinstance(value, Streamed):
            _write_items(value.items, out)
        else:
            out.write(_indented(value, 1))
    out.write("\n}\n" if not first else "}\n")


def _write_items(items: Iterable[Any], out: IO[str]) -> None:
    out.write("[")
    n = 0
    for item in items:
        out.write(("\n" if n == 0 else ",\n") + "    " + json.dumps(item))
        n += 1
    out.write("\n  ]" if n else "]")
