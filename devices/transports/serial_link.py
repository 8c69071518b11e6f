"""Messages over a byte stream: a pyserial port (or anything shaped like one)
carrying COBS frames."""

from __future__ import annotations

import os

import serial

from devices.device import LinkLost
from devices.protocol.framing import Deframer, LinkStats, SequenceCheck, frame
from devices.protocol.messages import Message
from devices.robots.deadline import Anticipation, wait_readable
from devices.transports.clock import WALL_NOW, Now

READ_SLICE_S = 0.002  # how long one read may block while waiting
SOCKET_HANDLER = "serial.urlhandler.protocol_socket"
READ_CHUNK = 4096


def _plain_port_types() -> tuple[type, ...]:
    """pyserial's own local port, and hwgrep:// (which only finds one by its
    USB ids): nothing of pyserial's runs between their read() and the fd."""
    try:
        from serial.urlhandler.protocol_hwgrep import Serial as Hwgrep
    except ImportError:  # hwgrep needs serial.tools.list_ports
        return (serial.Serial,)
    return (serial.Serial, Hwgrep)


PLAIN_PORTS = _plain_port_types()


def port_fd(port) -> int | None:
    """The file descriptor of a plain local port (pyserial's POSIX Serial: a
    tty, a pty, a USB adapter), else None. Every URL handler's port (spy://,
    socket://, rfc2217://, loop://, alt://) is None even when it has a
    fileno(): its read() and write() do its work (spy logs the traffic,
    rfc2217 escapes it), so going behind its back would skip that."""
    if type(port) not in PLAIN_PORTS:
        return None
    fileno = getattr(port, "fileno", None)
    if fileno is None:  # Windows: a handle, not a descriptor
        return None
    try:
        fd = fileno()
    except OSError:  # pyserial's SerialException: the port is not open
        return None
    return fd if isinstance(fd, int) and fd >= 0 else None


class SerialLink:
    """`port` is a pyserial Serial (from serial_for_url) or the mock's
    in-memory port: write(), read(n), in_waiting, timeout and close().

    A plain local port (`port_fd`) is read and written through its file
    descriptor directly: one select() and one read() per batch of bytes, one
    write() per frame. pyserial's own read(1)/in_waiting/read(n) and
    write-then-select would double the system calls of every frame in a 1 kHz
    loop. Every other port goes through its own read() and write()."""

    def __init__(self, port, name: str, now: Now = WALL_NOW) -> None:
        self.port, self.name = port, name
        self.now = now  # the port's clock: the wall's, or the mock's virtual one
        # socket://'s in_waiting says only whether something is there (0 or
        # 1), so read(in_waiting) would take a byte a call: it is read like a
        # descriptor instead, a select on its socket then what is there
        self.socket_fd = port.fileno() if type(port).__module__ == SOCKET_HANDLER else None
        timeout = 0 if self.socket_fd is not None else READ_SLICE_S
        if self.port.timeout != timeout:  # rfc2217: a change is a round trip
            self.port.timeout = timeout
        self.fd = port_fd(port)
        self.stats = LinkStats()
        self.deframer = Deframer(self.stats)
        self.incoming = SequenceCheck(self.stats)
        self.tap = None  # tap(direction, bytes): sees every byte both ways (logging)
        # the answer to a send is polled for, not slept for (devices/robots/deadline.py),
        # unless the robot is served by this process (`polls` off: see ServedDevice)
        self.anticipation = Anticipation()
        self.polls = True

    def send(self, msg: Message) -> None:
        self.send_bytes(frame(msg))
        self.anticipation.sent(self.now())

    def send_bytes(self, data: bytes) -> None:
        """Bytes on the line as they are: a frame, or (hil check-robot) garbage."""
        try:
            self._write(data)
        except Exception as exc:  # pyserial raises SerialException or OSError
            raise LinkLost(
                f"{self.name}: write failed ({exc}); was the device unplugged?"
            ) from None
        self.stats.bytes_out += len(data)
        if self.tap is not None:
            self.tap("tx", data)

    def _write(self, data: bytes) -> None:
        if self.fd is not None:
            try:
                n = os.write(self.fd, data)
            except BlockingIOError:
                n = 0
            data = data[n:]
            if not data:
                return
        self.port.write(data)  # the rest, with pyserial's write timeout

    def receive(self, timeout: float) -> list[Message]:
        """The messages that arrive within `timeout` (returns at the first batch)."""
        deadline = self.now() + timeout
        while True:
            try:
                data = self._read_fd(deadline) if self.fd is not None else self._read_port(deadline)
            except LinkLost:
                raise
            except Exception as exc:
                raise LinkLost(
                    f"{self.name}: read failed ({exc}); was the device unplugged?"
                ) from None
            if data:
                if self.tap is not None:
                    self.tap("rx", data)
                fresh = [msg for msg in self.deframer.feed(data) if self.incoming.accept(msg.seq)]
                if fresh:
                    return fresh
            if self.now() >= deadline:
                return []

    def _read_fd(self, deadline: float) -> bytes:
        # a port with a descriptor is a real one, on the wall clock
        expected = self.anticipation.expected() if self.polls else None
        if not wait_readable(self.fd, deadline, 0.0, expected):
            return b""
        self.anticipation.arrived(self.now())
        try:
            data = os.read(self.fd, READ_CHUNK)
        except BlockingIOError:
            return b""
        if not data:  # readable but empty: the far end is gone
            raise LinkLost(
                f"{self.name}: the port reported data but returned none; was the device unplugged?"
            )
        return data

    def _read_port(self, deadline: float) -> bytes:
        if self.socket_fd is not None:
            if not wait_readable(self.socket_fd, deadline, 0.0, None):
                return b""
            return self.port.read(READ_CHUNK)  # timeout 0: what has arrived
        waiting = self.port.in_waiting
        if waiting:
            return self.port.read(waiting)
        if self.now() >= deadline:
            return b""
        return self.port.read(1)  # blocks for at most READ_SLICE_S

    def close(self) -> None:
        try:
            self.port.close()
        except Exception:
            pass
