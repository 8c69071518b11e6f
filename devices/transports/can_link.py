"""Messages over a python-can bus (any interface: socketcan, pcan, kvaser,
virtual, ...), encoded with the DBC file."""

from __future__ import annotations

import time

import can

from devices.device import LinkLost
from devices.protocol import can_codec
from devices.protocol.framing import LinkStats, SequenceCheck
from devices.protocol.messages import Message


class CanLink:
    def __init__(self, bus: can.BusABC, name: str) -> None:
        self.bus, self.name = bus, name
        self.stats = LinkStats()
        self.assembler = can_codec.Assembler()
        self.incoming = SequenceCheck(self.stats)
        self.tap = None  # tap(direction, data, can_id): every frame both ways (logging)

    def send(self, msg: Message) -> None:
        for arbitration_id, data in can_codec.encode(msg):
            try:
                self.bus.send(
                    can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)
                )
            except can.CanError as exc:
                raise LinkLost(f"{self.name}: send failed: {exc}") from None
            self.stats.bytes_out += len(data)
            if self.tap is not None:
                self.tap("tx", bytes(data), arbitration_id)

    def receive(self, timeout: float) -> list[Message]:
        deadline = time.monotonic() + timeout
        while True:
            try:
                frame = self.bus.recv(max(0.0, deadline - time.monotonic()))
            except can.CanError as exc:
                raise LinkLost(f"{self.name}: receive failed: {exc}") from None
            if frame is not None and not frame.is_error_frame:
                self.stats.bytes_in += len(frame.data)
                if self.tap is not None:
                    self.tap("rx", bytes(frame.data), frame.arbitration_id)
                msg = self.assembler.feed(frame.arbitration_id, frame.data)
                self.stats.malformed = self.assembler.malformed
                if msg is not None:
                    self.stats.frames += 1
                    if self.incoming.accept(msg.seq):
                        return [msg]
            if time.monotonic() >= deadline:
                return []

    def close(self) -> None:
        try:
            self.bus.shutdown()
        except Exception:
            pass
