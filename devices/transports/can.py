"""`can:INTERFACE:CHANNEL[@BITRATE]`: a robot on a CAN bus, through python-can.

INTERFACE is any python-can interface name (socketcan, pcan, kvaser,
slcan, virtual, ...); CHANNEL is that interface's channel (can0, PCAN_USBBUS1,
/dev/ttyACM0, or any name for `virtual`).
"""

from __future__ import annotations

import can

from devices.device import LinkLost
from devices.transports.can_link import CanLink
from devices.transports.protocol_device import IN_PROCESS_LINK_TIMEOUT_S, ProtocolDevice
from devices.transports.registry import DeviceSpecError, Transport, register


def parse_can(spec: str) -> tuple[str, str, int | None]:
    """'INTERFACE:CHANNEL[@BITRATE]'; a DeviceSpecError (a ValueError) without both."""
    interface, _, channel = spec.partition(":")
    bitrate = None
    head, at, tail = channel.rpartition("@")
    if at and tail.isdigit():
        channel, bitrate = head, int(tail)
    if not interface or not channel:
        raise DeviceSpecError(
            f"can:{spec}: expected can:INTERFACE:CHANNEL, e.g. can:socketcan:can0"
        )
    return interface, channel, bitrate


class CanDevice(ProtocolDevice):
    def __init__(self, spec: str) -> None:
        self.interface, self.channel, self.bitrate = parse_can(spec)
        self.spec = spec
        super().__init__(
            None,
            "can",
            **(
                {"link_timeout_s": IN_PROCESS_LINK_TIMEOUT_S} if self.interface == "virtual" else {}
            ),
        )

    def open(self):
        kwargs = {"bitrate": self.bitrate} if self.bitrate else {}
        try:
            bus = can.Bus(interface=self.interface, channel=self.channel, **kwargs)
        except (can.CanError, ValueError, OSError, ImportError) as exc:
            raise LinkLost(f"can:{self.spec}: cannot open the bus: {exc}") from None
        self.link = CanLink(bus, f"can:{self.spec}")
        return super().open()


TRANSPORT = register(
    Transport(
        "can",
        "can:INTERFACE:CHANNEL",
        "python-can, e.g. can:socketcan:can0",
        lambda argument, profile, track: CanDevice(argument),
        check=parse_can,
        menu=(("CAN bus (python-can)", "can"),),
        placeholder="INTERFACE:CHANNEL, e.g. socketcan:can0 or virtual:bench",
        missing="type the CAN bus as INTERFACE:CHANNEL (e.g. socketcan:can0)",
    )
)
