"""Messages over a byte stream: a pyserial port (or anything shaped like one)
carrying COBS frames."""
from __future__ import annotations

import time

from devices.device import LinkLost
from devices.protocol.framing import Deframer, LinkStats, SequenceCheck, frame
from devices.protocol.messages import Message

READ_SLICE_S = 0.002        # how long one read may block while waiting


class SerialLink:
    """`port` is a pyserial Serial (from serial_for_url) or the mock's
    in-memory port: write(), read(n), in_waiting, timeout and close()."""

    def __init__(self, port, name: str) -> None:
        self.port, self.name = port, name
        self.port.timeout = READ_SLICE_S
        self.stats = LinkStats()
        self.deframer = Deframer(self.stats)
        self.incoming = SequenceCheck(self.stats)
        self.tap = None           # tap(direction, bytes): sees every byte both ways (logging)

    def send(self, msg: Message) -> None:
        data = frame(msg)
        try:
            self.port.write(data)
        except Exception as exc:                    # pyserial raises SerialException or OSError
            raise LinkLost(f"{self.name}: write failed ({exc}); was the device unplugged?") from None
        self.stats.bytes_out += len(data)
        if self.tap is not None:
            self.tap("tx", data)

    def receive(self, timeout: float) -> list[Message]:
        """The messages that arrive within `timeout` (returns at the first batch)."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                waiting = self.port.in_waiting
                if waiting:
                    data = self.port.read(waiting)
                elif time.monotonic() >= deadline:
                    return []
                else:
                    data = self.port.read(1)        # blocks for at most READ_SLICE_S
            except Exception as exc:
                raise LinkLost(f"{self.name}: read failed ({exc}); was the device unplugged?") from None
            if data:
                if self.tap is not None:
                    self.tap("rx", data)
                fresh = [msg for msg in self.deframer.feed(data) if self.incoming.accept(msg.seq)]
                if fresh:
                    return fresh
            if time.monotonic() >= deadline:
                return []

    def close(self) -> None:
        try:
            self.port.close()
        except Exception:
            pass
