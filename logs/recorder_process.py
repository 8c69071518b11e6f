"""The recorder's own process: it owns the log file and does all the JSON and
MCAP work, so that recording costs the bench's loop little more than putting
values aside (logs.recorder sends them here in blocks).

    python -m logs.recorder_process PATH LIBRARY [--live HOST PORT]

PATH is the log file, created (empty, exclusively) by the parent; an empty
PATH writes no file (`--no-log --foxglove`: the live view alone). --live also
streams every message to Foxglove (logs.live). The parent writes ops
to our stdin; we answer on stdout: one JSON line when ready (the channel
ids, and the live view's port; or why the live view cannot start), one after
each FLUSH and CLOSE (the message count). Every op that
arrives is written and flushed to the OS before we wait for the next, so a
killed parent loses nothing it had sent; at its end of file (the parent died
without CLOSE) we flush what we have and exit without the summary: the file
then reads as a run cut short, which it was.
"""

from __future__ import annotations

import argparse
import os
import queue
import signal
import struct
import sys
import threading
from typing import BinaryIO

import orjson

from logs import frame_json as fj
from logs.live import LiveError, LiveServer
from logs.mcap_writer import McapWriter
from logs.schemas import TOPICS, schema_bytes

HEAD = struct.Struct("<BI")  # op, body length
MESSAGE = struct.Struct("<BIHQ")  # op, body length, then channel id, log time
(
    OP_MESSAGE,
    OP_METADATA,
    OP_ATTACHMENT,
    OP_FRAMES,
    OP_TRAINING,
    OP_EPISODES,
    OP_FLUSH,
    OP_CLOSE,
) = range(1, 9)
CHUNK_BYTES = 1024 * 1024  # a chunk closes at this size, or at a flush
ZSTD_LEVEL = 3  # zstd's default: as fast as level 1 on these messages, 1.5x smaller
# the header's profile: none ("" in the MCAP spec; "ros1" and "ros2" are the
# registered ones, and ours is neither); readers know our files by the library
PROFILE = ""
# topic -> channel id, as the writer numbers them (registered in TOPICS's
# order); the live view uses the same ids, with a file or without
CHANNELS = {topic: k for k, topic in enumerate(TOPICS, 1)}


class Session:
    """One log: the ops applied to an McapWriter, to the live view, or to both."""

    def __init__(self, file: BinaryIO | None, library: str, live: LiveServer | None = None) -> None:
        self.file, self.live = file, live
        self.writer = (
            None
            if file is None
            else McapWriter(self.file, CHUNK_BYTES, ZSTD_LEVEL, PROFILE, library)
        )
        self.channels = CHANNELS
        if self.writer is not None:
            schemas = {}
            for topic, schema in TOPICS.items():
                if schema not in schemas:  # one record per schema, shared by its channels
                    schemas[schema] = self.writer.register_schema(
                        schema, "jsonschema", schema_bytes(schema)
                    )
                channel = self.writer.register_channel(topic, "json", schemas[schema])
                assert channel == CHANNELS[topic], (topic, channel)
            self.writer.flush()
        self.add = self._adder()
        self.closed = False

    def _adder(self):
        """add(channel, data, t_ns): one message to the file, the live view or both
        (without the live view, the writer's own method: no call in between)."""
        if self.live is None:
            return self.writer.add_message
        if self.writer is None:
            return self.live.send
        write, send = self.writer.add_message, self.live.send

        def both(channel: int, data: bytes, t_ns: int) -> None:
            write(channel, data, t_ns)
            send(channel, data, t_ns)

        return both

    @property
    def messages(self) -> int:
        return self.writer.sequence if self.writer is not None else self.live.messages

    def flush(self) -> None:
        if self.writer is not None:
            self.writer.flush()

    def apply(self, op: int, body: memoryview) -> bytes | None:
        """One op; returns the answer line for FLUSH and CLOSE. Metadata and
        attachments go to the file only (Foxglove's live protocol has neither)."""
        w, add = self.writer, self.add
        if op == OP_MESSAGE:
            channel, t_ns = struct.unpack_from("<HQ", body)
            add(channel, bytes(body[10:]), t_ns)
        elif op == OP_FRAMES:
            fj.write_frames(add, self.channels, orjson.loads(body))
        elif op == OP_TRAINING:
            (size,) = struct.unpack_from("<I", body)
            head = orjson.loads(body[4 : 4 + size])
            fj.write_training(add, self.channels, head, body[4 + size :])
        elif op == OP_EPISODES:
            doc = orjson.loads(body)
            channel, t_ns = self.channels["/episode"], doc["t_ns"]
            for event in fj.training_events(doc):
                add(channel, orjson.dumps(event), t_ns)
        elif op == OP_METADATA:
            if w is not None:
                doc = orjson.loads(body)
                w.add_metadata(doc["name"], doc["values"])
        elif op == OP_ATTACHMENT:
            if w is not None:
                (size,) = struct.unpack_from("<I", body)
                doc = orjson.loads(body[4 : 4 + size])
                w.add_attachment(
                    doc["t_ns"], doc["name"], doc["media_type"], bytes(body[4 + size :])
                )
        elif op == OP_FLUSH:
            self.flush()
            return orjson.dumps({"messages": self.messages}) + b"\n"
        elif op == OP_CLOSE:
            if w is not None:
                w.finish()
                self.file.close()
            self.closed = True
            return orjson.dumps({"messages": self.messages}) + b"\n"
        else:
            raise ValueError(f"unknown recorder op {op}")
        return None


def _read_all(fd: int, chunks: queue.Queue) -> None:
    """Drain the pipe as fast as it fills, so the parent never waits on us
    (the raw fd: a buffered reader's lock would stall the interpreter's exit)."""
    while data := os.read(fd, 1 << 20):
        chunks.put(data)
    chunks.put(b"")


def serve(session: Session, stdin: int, stdout) -> None:
    # bounded: when we fall behind, the pipe fills and the bench waits, rather
    # than our memory growing (the bench only waits on us for FLUSH and CLOSE)
    chunks: queue.Queue = queue.Queue(maxsize=8)
    threading.Thread(target=_read_all, args=(stdin, chunks), daemon=True).start()
    buf, eof = bytearray(), False
    add = session.add
    while not eof:
        data = chunks.get()
        while True:
            if not data:  # the parent is gone: keep everything it sent
                eof = True
                break
            buf += data
            if chunks.empty():
                break
            data = chunks.get_nowait()
        at, view = 0, memoryview(buf)
        try:
            while len(buf) - at >= HEAD.size:
                op, size = HEAD.unpack_from(buf, at)
                end = at + HEAD.size + size
                if end > len(buf):
                    break
                if op == OP_MESSAGE:  # the common op, without the dispatch
                    _, _, channel, t_ns = MESSAGE.unpack_from(buf, at)
                    add(channel, bytes(view[at + MESSAGE.size : end]), t_ns)
                    at = end
                    continue
                answer = session.apply(op, view[at + HEAD.size : end])
                at = end
                if answer is not None:
                    stdout.write(answer)
                    stdout.flush()
                    if session.closed:
                        return
        finally:
            view.release()
        del buf[:at]
        session.flush()  # everything received is now with the OS


def main() -> None:
    # the bench handles signals and closes the log; we end at the end of our
    # input (and run in a session of our own, so a group's signal misses us)
    for name in ("SIGINT", "SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_IGN)
    parser = argparse.ArgumentParser(prog="python -m logs.recorder_process")
    parser.add_argument("path")
    parser.add_argument("library")
    parser.add_argument("--live", nargs=2, metavar=("HOST", "PORT"))
    args = parser.parse_args()
    stdin, stdout = sys.stdin.fileno(), sys.stdout.buffer
    live = None
    try:
        if args.live:  # first: a port that is taken leaves no file written
            try:
                live = LiveServer(args.live[0], int(args.live[1]), CHANNELS)
            except LiveError as exc:  # the bench says it in one line and does not start
                stdout.write(orjson.dumps({"refused": str(exc)}) + b"\n")
                stdout.flush()
                sys.exit(1)
        # created, empty, by the parent
        session = Session(open(args.path, "r+b") if args.path else None, args.library, live)
        ready = {"channels": session.channels}
        if live is not None:
            ready["live_port"] = live.port
        stdout.write(orjson.dumps(ready) + b"\n")
        stdout.flush()
        serve(session, stdin, stdout)
    except OSError as exc:
        # the disk filled, the file system went read-only, an I/O error: the
        # cause goes to the bench on the answer channel (logs.recorder raises
        # it in one line), and what the OS took stays in the file
        try:
            stdout.write(
                orjson.dumps({"error": f"cannot write the log: {exc.strerror or exc}"}) + b"\n"
            )
            stdout.flush()
        except OSError:  # the bench is gone too: no one to tell
            pass
        sys.exit(1)
    finally:
        if live is not None:  # its clients are told the run is over
            live.stop()


if __name__ == "__main__":
    main()
