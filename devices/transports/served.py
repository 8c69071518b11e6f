"""A device whose robot this process serves itself (the emulator or the
firmware in the loop on a pty): the bench talks to it over the pty like any
serial robot, and closing the device also ends the robot."""

from __future__ import annotations

from dataclasses import replace

from devices.device import Device, DeviceInfo, DeviceInFront
from devices.transports.protocol_device import IN_PROCESS_LINK_TIMEOUT_S
from devices.transports.registry import DeviceSpecError
from devices.transports.serial import SerialDevice


class ServedDevice(DeviceInFront):
    def __init__(self, device: Device, server, wire: str) -> None:
        super().__init__(device)
        self.server, self.wire = server, wire

    @property
    def info(self) -> DeviceInfo:
        """The robot's INFO; a robot whose start button the server presses
        itself (the firmware in the loop plays the operator) needs no person."""
        info = self.device.info
        if info is not None and info.operator and self.server.plays_operator:
            return replace(info, operator=False)
        return info

    def open(self) -> DeviceInfo:
        try:
            self.device.open()
            # the robot is a thread of this process: polling for its answer
            # (the link is made at open) would hold the interpreter lock it needs
            self.device.link.polls = False
            self.device.link_timeout_s = IN_PROCESS_LINK_TIMEOUT_S
        except BaseException:
            self.close()  # no robot left running for a bench that never came
            raise
        return self.info

    def close(self) -> None:
        try:
            self.device.close()
        finally:
            self.server.stop()


def serve(
    server, what: str, failures: tuple[type[BaseException], ...] = (OSError,)
) -> ServedDevice:
    """Start `server` (a devices.robots Served: the emulator, the firmware in
    the loop) and reach the pty it serves as a serial robot. A failure to
    start is a DeviceSpecError naming `what`."""
    try:
        wire = server.start()
    except failures as exc:
        raise DeviceSpecError(f"cannot start {what}: {exc}") from None
    return ServedDevice(SerialDevice(wire.removeprefix("serial:")), server, wire)
