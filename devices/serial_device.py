"""`serial:PORT[@BAUD]`: a robot on a serial port.

PORT is anything pyserial's serial_for_url accepts: /dev/ttyUSB0, COM3, a
pty, socket://host:port, rfc2217://host:port, loop://.
"""
from __future__ import annotations

import serial

from devices.device import LinkLost
from devices.protocol_device import ProtocolDevice
from devices.serial_link import SerialLink

DEFAULT_BAUD = 115200


def parse_port(spec: str) -> tuple[str, int]:
    """'PORT' or 'PORT@BAUD'."""
    port, at, baud = spec.rpartition("@")
    if at and baud.isdigit():
        return port, int(baud)
    return spec, DEFAULT_BAUD


class SerialDevice(ProtocolDevice):
    def __init__(self, spec: str) -> None:
        self.port_name, self.baud = parse_port(spec)
        self.spec = spec
        super().__init__(None, "serial")

    def open(self):
        try:
            port = serial.serial_for_url(self.port_name, baudrate=self.baud, timeout=0.002,
                                         write_timeout=1.0)
        except (serial.SerialException, ValueError, OSError) as exc:
            raise LinkLost(f"serial:{self.spec}: cannot open the port: {exc}") from None
        self.link = SerialLink(port, f"serial:{self.spec}")
        return super().open()


def serial_device(spec: str) -> SerialDevice:
    return SerialDevice(spec)
