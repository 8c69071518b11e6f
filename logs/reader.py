"""Reading a log back, including one cut short by a crash.

A complete file is read through its index. A file without a summary (the
writer was killed) is read record by record up to the point where it breaks
off; what was lost is reported, not raised.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import orjson
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

MAGIC = b"\x89MCAP0\r\n"


class LogError(ValueError):
    """A file that is not a log we can read."""


@dataclass
class LogContents:
    path: Path
    messages: dict[str, list[tuple[int, dict]]] = field(default_factory=dict)   # topic -> (t_ns, payload)
    metadata: dict[str, dict] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    library: str = ""
    complete: bool = True
    problem: str = ""          # why reading stopped early, if it did

    def topic(self, name: str) -> list[dict]:
        return [p for _, p in self.messages.get(name, [])]


def read_log(path: str | Path) -> LogContents:
    path = Path(path)
    try:
        with open(path, "rb") as f:
            head = f.read(len(MAGIC))
    except FileNotFoundError:
        raise LogError(f"{path}: no such log file") from None
    except IsADirectoryError:
        raise LogError(f"{path}: is a folder, expected an .mcap log") from None
    if head != MAGIC:
        raise LogError(f"{path}: not an MCAP file (it does not start with the MCAP magic bytes)")
    out = LogContents(path)
    with open(path, "rb") as f:
        try:
            reader = make_reader(f)
            summary = reader.get_summary()
        except (McapError, ValueError, EOFError, OSError, AssertionError):
            summary = None
        if summary is not None:
            out.library = reader.get_header().library
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                _add(out, channel.topic, message)
            out.metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            out.attachments = {a.name: a.data for a in reader.iter_attachments()}
        else:
            _stream(f, out)
    if out.library and not out.library.startswith("hil"):
        raise LogError(f"{path}: an MCAP file written by '{out.library}', not by hil")
    return out


def _add(out: LogContents, topic: str, message: Message) -> None:
    try:
        payload = orjson.loads(message.data)
    except orjson.JSONDecodeError:
        out.problem = out.problem or f"a message on {topic} is not JSON"
        return
    out.messages.setdefault(topic, []).append((message.log_time, payload))


def _stream(f, out: LogContents) -> None:
    """Record by record, for a file with no summary (cut short)."""
    f.seek(0)
    channels: dict[int, Channel] = {}
    out.complete = False
    try:
        for record in StreamReader(f, skip_magic=False).records:
            if isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message) and record.channel_id in channels:
                _add(out, channels[record.channel_id].topic, record)
            elif isinstance(record, Metadata):
                out.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Attachment):
                out.attachments[record.name] = record.data
            elif isinstance(record, Schema):
                pass
            elif type(record).__name__ == "Header":
                out.library = record.library
            elif type(record).__name__ == "Footer":
                out.complete = True
    except (McapError, ValueError, EOFError, OSError, AssertionError) as exc:
        out.problem = f"the file breaks off ({type(exc).__name__}: {exc}); read everything before it"
    if not out.complete and not out.problem:
        out.problem = "the file ends without its summary (the run was cut short)"
