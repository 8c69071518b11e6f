"""Real logs written by the bench, damaged on purpose, and what the mcap
library itself says was in each chunk: the reference the damaged logs'
reports are checked against (tests/test_logs_damage.py and
tests/test_logs_properties.py)."""

from __future__ import annotations

import io
import json
from dataclasses import dataclass
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk

from hil.cli import main


def write_p_log(path: Path, tries: int = 6) -> Path:
    """A P controller's laps of paper-train on the simulated clock: each
    episode in a chunk of its own, its end event in the next."""
    assert (
        main(
            [
                "eval",
                "--controller",
                "p",
                "--base",
                "1",
                "--kp",
                "3",
                "--track",
                "paper-train",
                "--tries",
                str(tries),
                "--robot",
                "paper",
                "--log",
                str(path),
                "--json",
            ]
        )
        == 0
    )
    return path


@dataclass
class ChunkFacts:
    """One chunk of a log, as the mcap library reads it."""

    start_offset: int
    length: int
    start_ns: int
    end_ns: int
    episodes: set[tuple[int, int]]  # the episodes any message of it belongs to
    parts: set[tuple[tuple[int, int], str]]  # (episode, "start" | "end" | "frames") it holds


@dataclass
class LogFacts:
    path: Path
    origin_ns: int  # the summary's first message time
    chunks: list[ChunkFacts]
    episodes: set[tuple[int, int]]

    def span(self, i: int) -> str:
        c = self.chunks[i]
        return (
            f"{(c.start_ns - self.origin_ns) / 1e9:.2f}-{(c.end_ns - self.origin_ns) / 1e9:.2f} s"
        )

    def whole(self, after: int = 1) -> tuple[int, tuple[int, int]]:
        """A chunk that holds all of one episode's messages and no other's
        (the recorder hands over at each episode's end, and at least every
        0.5 s: on the simulated clock most episodes fit in one), the first
        of an episode numbered above `after`; and that episode."""
        for i, c in enumerate(self.chunks):
            if len(c.episodes) == 1:
                key = next(iter(c.episodes))
                if key[1] > after and sum(key in x.episodes for x in self.chunks) == 1:
                    return i, key
        raise LookupError("no episode in a chunk of its own")

    def holding(self, key: tuple[int, int], part: str) -> list[int]:
        """The chunks that hold the episode's start, end or frames."""
        return [i for i, c in enumerate(self.chunks) if (key, part) in c.parts]


def log_facts(path: Path) -> LogFacts:
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
        topics = {cid: c.topic for cid, c in summary.channels.items()}
        chunks = []
        for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            f.seek(index.chunk_start_offset + 9)  # past the opcode and the length
            chunk = Chunk.read(ReadDataStream(io.BytesIO(f.read(index.chunk_length - 9))))
            parts = set()
            for record in breakup_chunk(chunk, validate_crc=True):
                topic = topics[record.channel_id] if isinstance(record, Message) else ""
                if topic in ("/episode", "/sensor", "/command"):
                    payload = json.loads(record.data)
                    parts.add(
                        (
                            (payload["run"], payload["episode"]),
                            payload["event"] if topic == "/episode" else "frames",
                        )
                    )
            chunks.append(
                ChunkFacts(
                    index.chunk_start_offset,
                    index.chunk_length,
                    index.message_start_time,
                    index.message_end_time,
                    {key for key, _ in parts},
                    parts,
                )
            )
    return LogFacts(
        path,
        summary.statistics.message_start_time,
        chunks,
        set().union(*(c.episodes for c in chunks)),
    )


def flip_in_chunk(
    facts: LogFacts, i: int | list[int], out: Path, at: float = 0.5, mask: int = 0xFF
) -> Path:
    """A bad sector: one byte flipped inside chunk i's compressed records (or
    each of a list of chunks'; `at`: how far into the chunk, 0-1, past its
    header)."""
    data = bytearray(facts.path.read_bytes())
    for k in [i] if isinstance(i, int) else i:
        c = facts.chunks[k]
        head = 64  # the chunk record's own fields come first
        where = c.start_offset + head + int((c.length - head - 1) * at)
        data[where] ^= mask
    out.write_bytes(data)
    return out


def one_message_a_chunk(path: Path, out: Path) -> Path:
    """The log written again by the bench's own writer (logs.mcap_writer, as
    the recorder lays a log out: channels before the chunks) with every
    message in a chunk of its own: an episode's events and each of its
    frames can then be damaged apart."""
    from logs.mcap_writer import McapWriter

    with open(path, "rb") as f:
        reader = make_reader(f)
        library = reader.get_header().library
        metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
        messages = list(reader.iter_messages())
    with open(out, "wb") as f:
        w = McapWriter(f, chunk_size=1, library=library)
        for name, values in metadata:
            w.add_metadata(name, values)
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for schema, channel, message in messages:
            if channel.id not in channels:
                if schema.id not in schemas:
                    schemas[schema.id] = w.register_schema(
                        schema.name, schema.encoding, schema.data
                    )
                channels[channel.id] = w.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id]
                )
            w.add_message(channels[channel.id], message.data, message.log_time)
        w.finish()
    return out


def session_p_log(tmp_path_factory) -> LogFacts:
    """The p-log of this test session, written once for every module that
    damages it (no user's config file read, as the tests' autouse fixture
    ensures for the tests themselves)."""
    import pytest

    path = tmp_path_factory.getbasetemp() / "damage-p.mcap"
    if not path.exists():
        with pytest.MonkeyPatch.context() as mp:
            mp.delenv("HIL_CONFIG", raising=False)
            mp.setenv("XDG_CONFIG_HOME", str(tmp_path_factory.getbasetemp() / "xdg-config"))
            write_p_log(path)
    return log_facts(path)
