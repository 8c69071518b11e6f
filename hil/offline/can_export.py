"""A run's CAN frames (its log's /wire channel) in the log formats CAN tools
read: Vector ASC and BLF, and can-utils' candump log, each written by
python-can's own writer, so `can.LogReader`, `python -m can.player`,
`canplayer`, CANalyzer and the like replay them.

A record is one frame as the bench logged it: (t_ns, direction, can_id,
data), the log time in nanoseconds since the epoch, "rx" (the robot sent
it) or "tx" (the bench sent it), the 11-bit arbitration id and the bytes.
Records stream through: the writers buffer no more than a container."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import IO

import can

from hil.errors import UsageError
from hil.files import atomic_write, check_writable

Record = tuple[int, str, int, bytes]

# name: (suffix, python-can writer, the file's open mode)
FORMATS = {
    "asc": (".asc", can.ASCWriter, "w"),
    "blf": (".blf", can.BLFWriter, "w+b"),  # BLF writes its header last, seeking back
    "candump": (".log", can.CanutilsLogWriter, "w"),
}


def can_log_formats() -> dict[str, str]:
    """The formats write_can_log writes, each with its file suffix."""
    return {name: suffix for name, (suffix, _, _) in FORMATS.items()}


def can_format_for(path: str | Path) -> str:
    """The format an output path's suffix names (.asc, .blf, .log); a
    UsageError naming the suffixes for any other."""
    suffix = Path(path).suffix.lower()
    for name, (known, _, _) in FORMATS.items():
        if suffix == known:
            return name
    choices = ", ".join(f"{s} ({name})" for name, s in can_log_formats().items())
    raise UsageError(
        f"{path}: cannot tell the CAN log format from the suffix '{suffix}' (expected {choices})"
    )


class _Unclosed:
    """The file as a writer sees it: its stop() closes the file, and the
    atomic write must still flush and rename it afterwards."""

    def __init__(self, file: IO) -> None:
        self._file = file

    def __getattr__(self, name: str):
        return getattr(self._file, name)

    def close(self) -> None:
        self._file.flush()


def write_can_log(
    records: Iterable[Record],
    out_path: str | Path,
    fmt: str | None = None,
    channel: str = "can0",
    overwrite: bool = False,
) -> int:
    """Write `records` to `out_path` in `fmt` (asc, blf, candump; None: by the
    path's suffix), atomically; returns the number of frames written.

    Each frame keeps its time (seconds since the epoch; ASC and BLF store
    them from the first frame on) and its direction (rx: received by the
    bench, is_rx True; tx: sent). `channel` is the bus's name as candump
    logs it; ASC and BLF number channels, and python-can writes a name's
    trailing digits plus 1 there (can0 is channel 1)."""
    fmt = fmt or can_format_for(out_path)
    if fmt not in FORMATS:
        raise UsageError(f"unknown CAN log format '{fmt}' (expected {', '.join(FORMATS)})")
    _, writer_class, mode = FORMATS[fmt]
    out_path = Path(out_path)
    check_writable(out_path, overwrite)
    count = 0
    with atomic_write(out_path, mode) as f:
        writer = (
            writer_class(_Unclosed(f), channel=channel)
            if fmt == "candump"
            else writer_class(_Unclosed(f))
        )
        try:
            for count, record in enumerate(records, 1):
                writer.on_message_received(_message(record, channel, count))
        finally:
            writer.stop()
    return count


def _message(record: Record, channel: str, number: int) -> can.Message:
    t_ns, direction, can_id, data = record
    if direction not in ("rx", "tx"):
        raise UsageError(f"wire record {number}: direction {direction!r} (expected 'rx' or 'tx')")
    if can_id is None:
        raise UsageError(
            f"wire record {number} has no CAN id: the log holds serial bytes, not"
            f" CAN frames (a CAN log comes from a run on --device can:...)"
        )
    return can.Message(
        timestamp=t_ns / 1e9,
        arbitration_id=can_id,
        is_extended_id=can_id > 0x7FF,
        data=data,
        is_rx=direction == "rx",
        channel=channel,
    )
