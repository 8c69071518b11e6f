"""What ProtocolDevice needs of a link: messages out, messages in within a
timeout, counters, a tap on the raw traffic, and close. The serial link, the
CAN link and the mock's in-memory port (through the serial link) are links; a
new transport that is not a byte stream or a CAN bus writes one (see
docs/transports.md)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

from devices.protocol.framing import LinkStats
from devices.protocol.messages import Message

# tap(direction, data[, can_id]): "tx" or "rx", the bytes as they crossed the wire
Tap = Callable[..., None]


@runtime_checkable
class Link(Protocol):
    name: str  # the device string it was opened from, for messages
    stats: LinkStats  # frames, damaged frames, gaps, bytes: kept by the link
    tap: Tap | None  # every frame both ways, raw (a log); None: nobody listens

    def send(self, msg: Message) -> None:
        """Send one message; LinkLost if the link is gone."""

    def receive(self, timeout: float) -> list[Message]:
        """The messages that arrive within `timeout` seconds, returning at the
        first batch ([] at the timeout), each new (duplicates dropped and
        counted in stats); LinkLost if the link is gone."""

    def close(self) -> None:
        """Release the link; never raises."""
