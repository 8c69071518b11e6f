"""The recorder's own process: it owns the log file and does all the JSON and
MCAP work, so that recording costs the bench's loop little more than putting
values aside (logs.recorder sends them here in blocks).

    python -m logs.recorder_process PATH LIBRARY

PATH is the log file, created (empty, exclusively) by the parent. The parent writes ops
to our stdin; we answer on stdout: one JSON line when ready (the channel
ids), one after each FLUSH and CLOSE (the message count). Every op that
arrives is written and flushed to the OS before we wait for the next, so a
killed parent loses nothing it had sent; at its end of file (the parent died
without CLOSE) we flush what we have and exit without the summary: the file
then reads as a run cut short, which it was.
"""
from __future__ import annotations

import os
import queue
import signal
import struct
import sys
import threading
from typing import BinaryIO

import orjson

from logs import frame_json as fj
from logs.mcap_writer import McapWriter
from logs.schemas import TOPICS, schema_bytes

HEAD = struct.Struct("<BI")        # op, body length
MESSAGE = struct.Struct("<BIHQ")   # op, body length, then channel id, log time
(OP_MESSAGE, OP_METADATA, OP_ATTACHMENT, OP_FRAMES, OP_TRAINING, OP_EPISODES, OP_FLUSH,
 OP_CLOSE) = range(1, 9)
CHUNK_BYTES = 1024 * 1024          # a chunk closes at this size, or at a flush
ZSTD_LEVEL = 3                     # zstd's default: as fast as level 1 on these messages, 1.5x smaller
# the header's profile: none ("" in the MCAP spec; "ros1" and "ros2" are the
# registered ones, and ours is neither); readers know our files by the library
PROFILE = ""


class Session:
    """One log file: the ops applied to an McapWriter."""

    def __init__(self, file: BinaryIO, library: str) -> None:
        self.file = file
        self.writer = McapWriter(self.file, CHUNK_BYTES, ZSTD_LEVEL, PROFILE, library)
        self.channels, schemas = {}, {}
        for topic, schema in TOPICS.items():
            if schema not in schemas:      # one record per schema, shared by its channels
                schemas[schema] = self.writer.register_schema(schema, "jsonschema",
                                                              schema_bytes(schema))
            self.channels[topic] = self.writer.register_channel(topic, "json", schemas[schema])
        self.writer.flush()
        self.closed = False

    def apply(self, op: int, body: memoryview) -> bytes | None:
        """One op; returns the answer line for FLUSH and CLOSE."""
        w = self.writer
        if op == OP_MESSAGE:
            channel, t_ns = struct.unpack_from("<HQ", body)
            w.add_message(channel, bytes(body[10:]), t_ns)
        elif op == OP_FRAMES:
            fj.write_frames(w.add_message, self.channels, orjson.loads(body))
        elif op == OP_TRAINING:
            size, = struct.unpack_from("<I", body)
            head = orjson.loads(body[4:4 + size])
            fj.write_training(w.add_message, self.channels, head, body[4 + size:])
        elif op == OP_EPISODES:
            doc = orjson.loads(body)
            channel, t_ns = self.channels["/episode"], doc["t_ns"]
            for event in fj.training_events(doc):
                w.add_message(channel, orjson.dumps(event), t_ns)
        elif op == OP_METADATA:
            doc = orjson.loads(body)
            w.add_metadata(doc["name"], doc["values"])
        elif op == OP_ATTACHMENT:
            size, = struct.unpack_from("<I", body)
            doc = orjson.loads(body[4:4 + size])
            w.add_attachment(doc["t_ns"], doc["name"], doc["media_type"], bytes(body[4 + size:]))
        elif op == OP_FLUSH:
            w.flush()
            return orjson.dumps({"messages": w.sequence}) + b"\n"
        elif op == OP_CLOSE:
            w.finish()
            self.file.close()
            self.closed = True
            return orjson.dumps({"messages": w.sequence}) + b"\n"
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
    add = session.writer.add_message
    while not eof:
        data = chunks.get()
        while True:
            if not data:               # the parent is gone: keep everything it sent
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
                if op == OP_MESSAGE:       # the common op, without the dispatch
                    _, _, channel, t_ns = MESSAGE.unpack_from(buf, at)
                    add(channel, bytes(view[at + MESSAGE.size:end]), t_ns)
                    at = end
                    continue
                answer = session.apply(op, view[at + HEAD.size:end])
                at = end
                if answer is not None:
                    stdout.write(answer)
                    stdout.flush()
                    if session.closed:
                        return
        finally:
            view.release()
        del buf[:at]
        session.writer.flush()         # everything received is now with the OS


def main() -> None:
    # the bench handles signals and closes the log; we end at the end of our
    # input (and run in a session of our own, so a group's signal misses us)
    for name in ("SIGINT", "SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_IGN)
    path, library = sys.argv[1], sys.argv[2]
    stdin, stdout = sys.stdin.fileno(), sys.stdout.buffer
    try:
        session = Session(open(path, "r+b"), library)    # created, empty, by the parent
        stdout.write(orjson.dumps({"channels": session.channels}) + b"\n")
        stdout.flush()
        serve(session, stdin, stdout)
    except OSError as exc:
        # the disk filled, the file system went read-only, an I/O error: the
        # cause goes to the bench on the answer channel (logs.recorder raises
        # it in one line), and what the OS took stays in the file
        try:
            stdout.write(orjson.dumps({"error": f"cannot write the log:"
                                                f" {exc.strerror or exc}"}) + b"\n")
            stdout.flush()
        except OSError:                   # the bench is gone too: no one to tell
            pass
        sys.exit(1)


if __name__ == "__main__":
    main()
