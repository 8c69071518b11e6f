"""Writing a run to an MCAP file: chunked, zstd-compressed, indexed, and
handed to the OS at least every half second so that a killed run leaves a
readable file.

The file is written by a recorder process (logs.recorder_process), which
does all the JSON and MCAP work; here a call only appends to a buffer, which
goes down a pipe to that process at least every FLUSH_EVERY_S (and at every
flush). The recorder is written to, never read from, by the bench: every
call is one message, with its log time in nanoseconds: by default that of
the recorder's clock (logs.log_clock: the wall clock unless its owner sets
it to the robot's), read under the recorder's lock with the message put
aside, so the file's messages are in log-time order. With `live`, that
process also streams every message to Foxglove (logs.live), with or without
a file.
"""

from __future__ import annotations

import base64
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Self

import orjson

from logs import recorder_process as rp
from logs.frame_json import wire_json
from logs.log_clock import LogClock
from logs.scene import stamp

FLUSH_EVERY_S = 0.5  # at most this long between hand-overs (the promise is 1 s)
try:  # Linux: a bigger pipe to the recorder process
    import fcntl

    F_SETPIPE_SZ = getattr(fcntl, "F_SETPIPE_SZ", 1031)
except ImportError:  # Windows: the default pipe will do
    fcntl = None
PIPE_BYTES = 1 << 20  # Linux's default most for a pipe (fs.pipe-max-size)
_PACKAGE_ROOT = str(Path(__file__).resolve().parent.parent)


class RecorderError(OSError):
    """The recorder process stopped (it says why on stderr)."""


class LiveError(RecorderError):
    """The live view (--foxglove) cannot start; nothing was recorded."""


class Recorder:
    """`path`: the log file, or None for none (the live view alone); `live`:
    (host, port) to stream every message to Foxglove too (logs.live; port 0:
    any free one, then `live_port` says which)."""

    def __init__(
        self, path: str | Path | None, library: str = "hil", live: tuple[str, int] | None = None
    ) -> None:
        if path is None and live is None:
            raise ValueError("a recorder needs a file, a live view or both")
        self.path = None if path is None else Path(path)
        if self.path is not None:
            if self.path.exists():
                raise FileExistsError(f"{self.path} exists; logs are never overwritten")
            # created here, exclusively, so that an existing file or a folder we
            # may not write to is this call's error; the recorder process opens it
            os.close(os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644))
        # the bench's own order: its PYTHONPATH first, as in the bench's
        # process, then the folder it imported us from (for a checkout that
        # is not installed; an install's site-packages is there anyway)
        env = {
            **os.environ,
            "PYTHONPATH": os.pathsep.join(
                p for p in (os.environ.get("PYTHONPATH"), _PACKAGE_ROOT) if p
            ),
        }
        argv = [
            sys.executable,
            "-P",
            "-m",
            "logs.recorder_process",
            "" if self.path is None else str(self.path),
            library,
        ]
        if live is not None:
            argv += ["--live", live[0], str(live[1])]
        try:
            # -P: a `logs` package in the working folder (another checkout of
            # this project) must not shadow the one the bench runs, as `-m`
            # alone would let it; PYTHONPATH, set above, finds ours when it
            # is not installed, only on the path of the bench's process (and
            # keeps the bench's own PYTHONPATH ahead of it, as the bench has
            # it: tests shadow an optional package that way); a session
            # of its own: a signal to the bench's process group (Ctrl-C, a
            # closing terminal, `timeout`) is the bench's to handle, and the
            # recorder ends when the bench closes the pipe or dies
            self.process = subprocess.Popen(
                argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env, start_new_session=True
            )
        except OSError:
            self._remove_file()
            raise
        self._pipe = self.process.stdin
        self._cause: str | None = None  # why the recorder process stopped, once known
        if fcntl is not None:
            try:  # a big pipe: the bench writes a block without a wait
                fcntl.fcntl(self._pipe.fileno(), F_SETPIPE_SZ, PIPE_BYTES)
            except OSError:  # more than this user may have: the default will do
                pass
        try:
            ready = self._answer()
        except BaseException:  # it never started (or Ctrl-C): leave no file behind
            self._end_process()
            self._remove_file()
            raise
        self.channels: dict[str, int] = ready["channels"]
        self.live_port: int | None = ready.get("live_port")
        self.out = bytearray()  # ops not yet handed to the recorder process
        # callables that hand over what their owners have put aside, run first
        # by every flush (so a flush writes everything recorded before it)
        self.before_flush: list = []
        self.last_flush = time.monotonic()
        self.messages = 0  # recorded so far
        self.clock = LogClock()  # log times; read and moved under `lock`
        self.closed = False
        # a bench blocked in a device read (an operator's start, an idle
        # emulator) still hands over what it recorded: this thread does it
        self.lock = threading.RLock()
        self._stop_timer = threading.Event()
        threading.Thread(
            target=self._hand_over_regularly, name="hil-recorder-timer", daemon=True
        ).start()

    # -- writing -----------------------------------------------------------------
    def add(self, channel: int, data: bytes, t_ns: int) -> None:
        """One message (JSON bytes) without the flush check; whoever calls it
        calls maybe_flush after each batch."""
        with self.lock:
            self.out += rp.MESSAGE.pack(rp.OP_MESSAGE, 10 + len(data), channel, t_ns) + data
            self.messages += 1

    def op(self, op: int, body: bytes, messages: int = 0) -> None:
        """An op of logs.recorder_process, such as a block of frames that
        makes `messages` messages."""
        with self.lock:
            self.messages += messages
            self.out += rp.HEAD.pack(op, len(body)) + body

    def write(self, topic: str, payload: dict, t_ns: int | None = None) -> None:
        """One message at `t_ns`, by default the clock's now."""
        with self.lock:
            self.add(
                self.channels[topic],
                orjson.dumps(payload),
                self.clock.now() if t_ns is None else t_ns,
            )
        self.maybe_flush()

    def wire(
        self, direction: str, data: bytes, can_id: int | None = None, t_ns: int | None = None
    ) -> None:
        """Raw bytes as hil.Wire, at `t_ns`, by default the clock's now."""
        payload = wire_json(direction, base64.b64encode(data), can_id)
        with self.lock:
            self.add(self.channels["/wire"], payload, self.clock.now() if t_ns is None else t_ns)
        self.maybe_flush()

    def metadata(self, name: str, values: dict) -> None:
        if self.path is None:  # only a file keeps metadata (the live protocol has none)
            return
        self.op(
            rp.OP_METADATA,
            orjson.dumps(
                {
                    "name": name,
                    "values": {
                        k: v if isinstance(v, str) else json.dumps(v) for k, v in values.items()
                    },
                }
            ),
        )

    def attach(self, name: str, data: bytes, media_type: str = "application/octet-stream") -> None:
        if self.path is None:  # as metadata: a file's alone
            return
        with self.lock:
            head = orjson.dumps({"t_ns": self.clock.now(), "name": name, "media_type": media_type})
            self.op(rp.OP_ATTACHMENT, len(head).to_bytes(4, "little") + head + data)

    def maybe_flush(self) -> None:
        if time.monotonic() - self.last_flush >= FLUSH_EVERY_S:
            self.hand_over()

    def _collect(self) -> None:
        """What the owners of before_flush have put aside, into `out`."""
        for write_pending in self.before_flush:
            write_pending()

    def hand_over(self) -> None:
        """Everything put aside, down the pipe, without waiting: from here on a
        crash of the bench loses none of it (the recorder process writes it)."""
        with self.lock:
            self._collect()
            self._send()
            self.last_flush = time.monotonic()

    def flush(self) -> None:
        """Hand everything over and wait until the recorder process has
        written it to the OS."""
        with self.lock:
            self._collect()
            self.op(rp.OP_FLUSH, b"")
            self._send()
            self._answer()
            self.last_flush = time.monotonic()

    def close(self) -> None:
        """Write the file's summary and end the recorder process. If that
        process died, what it had written stays (a file cut short) and the
        error is raised once."""
        if self.closed:
            return
        self.closed = True
        self._stop_timer.set()
        with self.lock:
            try:
                self._collect()
                self.op(rp.OP_CLOSE, b"")
                self._send()
                written = self._answer()["messages"]
            finally:
                self._end_process()
        if written != self.messages:  # a bug, not a crash: say so, keep the file
            print(
                f"{self.name}: {self.messages} messages recorded, {written} written",
                file=sys.stderr,
            )
        self.messages = written

    def _remove_file(self) -> None:
        if self.path is not None:
            self.path.unlink(missing_ok=True)

    def _end_process(self) -> None:
        for pipe in (self._pipe, self.process.stdout):
            try:
                pipe.close()
            except OSError:  # a pipe to a process that died: nothing to flush
                pass
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()

    def _hand_over_regularly(self) -> None:
        while not self._stop_timer.wait(FLUSH_EVERY_S / 2):
            if time.monotonic() - self.last_flush >= FLUSH_EVERY_S and self.lock.acquire(False):
                try:
                    if not self.closed:
                        self.hand_over()
                except RecorderError:
                    return  # the bench's next call raises it
                finally:
                    self.lock.release()

    def _send(self) -> None:
        """Write `out` to the pipe. A write cut short (Ctrl-C while the pipe is
        full) keeps what was not sent at the front of `out`, so the ops stay
        whole and close() can still finish the file."""
        with self.lock:
            data = memoryview(bytes(self.out))  # a copy: `out` may not be resized while viewed
            sent = 0
            try:
                while sent < len(data):
                    sent += os.write(self._pipe.fileno(), data[sent:])
            except (BrokenPipeError, ValueError, OSError) as exc:
                raise RecorderError(self._stopped(exc)) from exc
            finally:
                del self.out[:sent]

    def _answer(self) -> dict:
        line = self.process.stdout.readline()
        if not line:
            raise RecorderError(
                f"{self.name}: the recorder process stopped (exit status {self.process.wait()})"
            )
        answer = orjson.loads(line)
        if "error" in answer:  # it could not write: its own words
            raise RecorderError(f"{self.name}: {answer['error']}")
        if "refused" in answer:  # the live view cannot start: its own words
            raise LiveError(answer["refused"])
        return answer

    def _stopped(self, exc: BaseException) -> str:
        """Why the pipe to the recorder process broke: the cause it wrote on
        its way out (a full disk), else its exit status and the pipe's error."""
        if self._cause is None:  # found once (the timer's thread may find it)
            self._cause = f"{self.name}: the recorder process stopped (exit status"
            try:
                self.process.wait(timeout=5)
                for line in self.process.stdout.read().splitlines():
                    answer = orjson.loads(line)
                    if "error" in answer:
                        self._cause = f"{self.name}: {answer['error']}"
            except (subprocess.TimeoutExpired, OSError, ValueError):
                pass
            if self._cause.endswith("(exit status"):
                self._cause += f" {self.process.poll()}): {exc}"
        return self._cause

    @property
    def name(self) -> str:
        """What messages call this log: its file, or the live view."""
        return "the live view" if self.path is None else str(self.path)

    @property
    def size(self) -> int:
        """The file's bytes so far (0 without a file)."""
        return 0 if self.path is None else self.path.stat().st_size

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def log_line(t_ns: int, message: str, level: int = 2) -> dict:
    """foxglove.Log: level 1 debug, 2 info, 3 warning, 4 error, 5 fatal."""
    return {
        "timestamp": stamp(t_ns),
        "level": level,
        "message": message,
        "name": "hil",
        "file": "",
        "line": 0,
    }
