"""The virtual robot: the simulator behind the wire protocol, on a pty or a
TCP port, optionally paced to a baud rate (`hil emulate`).

A pty is a real tty: the bench opens it with pyserial exactly as it opens a
USB serial adapter. The emulator keeps its own handle on the pty's far side,
so a bench can close the port and open it again.
"""

from __future__ import annotations

import os
import re
import select
import socket
import time
from collections import deque

from devices.protocol import framing, messages as m
from devices.robots.deadline import Anticipation, wait_readable
from devices.robots.endpoint import RobotEndpoint
from devices.robots.pty_pair import close_quietly, open_raw_pty
from devices.robots.serving import Served

BITS_PER_BYTE = 10  # 8N1: start bit, 8 data bits, stop bit
DOOR_CHECK_S = 0.1  # how often a connected emulator looks for a second bench
REFUSED_LINGER_S = 2.0  # a refused bench's socket stays open this long: closing at once,
# its unread hello would reset the line before it read the refusal
BUSY = framing.frame(m.Error(1, m.ERR_BUSY, "another bench is connected"))


def tcp_port(transport: str) -> int:
    """The PORT of `tcp:PORT` (0: the system picks a free one)."""
    text = transport.removeprefix("tcp:")
    # a bad port would otherwise fail in bind() as an OverflowError or in int()
    if not re.fullmatch(r"[0-9]{1,5}", text) or int(text) > 65535:
        raise ValueError(f"--transport {transport}: expected a TCP port 0-65535")
    return int(text)


class Pacer:
    """When bytes finish crossing a line of `baud` bits per second."""

    def __init__(self, baud: int | None) -> None:
        self.baud = baud
        self.free_at = 0.0

    def done_at(self, now: float, nbytes: int) -> float:
        if not self.baud:
            return now
        start = max(now, self.free_at)
        self.free_at = start + nbytes * BITS_PER_BYTE / self.baud
        return self.free_at


class Emulator(Served):
    thread_name = "hil-emulator"

    def __init__(
        self, robot: RobotEndpoint, transport: str = "pty", baud: int | None = None
    ) -> None:
        self.robot = robot
        self.transport = transport
        self.baud = baud
        self.inbound: deque[tuple[float, bytes]] = deque()
        self.outbound: deque[tuple[float, bytes]] = deque()
        self.rx_line, self.tx_line = Pacer(baud), Pacer(baud)
        self.anticipation = Anticipation()  # the bench's answer is polled for
        Served.__init__(self)
        self.fd: int | None = None
        self.tap = None  # tap(direction, bytes) from the robot's side: rx in, tx out
        self.sock: socket.socket | None = None
        self.server: socket.socket | None = None
        self._slave: int | None = None
        self._refused: list[tuple[socket.socket, float]] = []  # (a second bench, when to close)
        self._door_at = 0.0

    # -- setting up ------------------------------------------------------------
    def open(self) -> str:
        """Create the transport; returns the --device string for the bench."""
        suffix = f"@{self.baud}" if self.baud else ""
        if self.transport == "pty":
            self.fd, self._slave, path = open_raw_pty()
            return f"serial:{path}{suffix}"
        if self.transport.startswith("tcp:"):
            self.server = socket.create_server(("127.0.0.1", tcp_port(self.transport)))
            return f"serial:socket://127.0.0.1:{self.server.getsockname()[1]}{suffix}"
        raise ValueError(f"unknown transport '{self.transport}' (expected pty or tcp:PORT)")

    def release(self) -> None:
        close_quietly(self.fd, self._slave)
        for s in (self.sock, self.server, *(sock for sock, _ in self._refused)):
            if s is not None:
                s.close()

    # -- the loop --------------------------------------------------------------
    def serve(self) -> None:
        while not self.stop_event.is_set():
            if self.server is not None:
                if self.sock is None:
                    if not self._accept():
                        continue
                else:
                    self._refuse_others()
            now = time.monotonic()
            self._write_due(now)  # first: the line's timing is what is measured
            while self.inbound and self.inbound[0][0] <= now:
                self.robot.receive(self.inbound.popleft()[1], now)
            self.robot.poll(now)
            data = self.robot.due(now)
            if data:
                self.outbound.append((self.tx_line.done_at(now, len(data)), data))
            self._write_due(now)
            wake = self.robot.next_event(now)
            if self.inbound:
                wake = min(wake, self.inbound[0][0])
            if self.outbound:
                wake = min(wake, self.outbound[0][0])
            self._read_until(min(wake, now + 0.05))

    def _write_due(self, now: float) -> None:
        while self.outbound and self.outbound[0][0] <= now:
            self._write(self.outbound.popleft()[1])

    def _read_until(self, deadline: float) -> None:
        """Read what arrives before `deadline`, returning at the first bytes."""
        handle = self.sock if self.sock is not None else self.fd
        if handle is None:
            time.sleep(max(0.0, deadline - time.monotonic()))
        elif wait_readable(handle, deadline, expected=self._expected()):
            self._read()

    def _expected(self) -> float | None:
        """When to start polling for the bench's answer: in lockstep only,
        where the answer is all that is due and the rate is the figure. In
        real time the robot sleeps until its bytes come, as the bare
        baseline does: polling there holds a second core while the bench
        computes, and on two cores that lengthened the p99 round trip at
        Ts = 10 ms from about 0.85 to 1.55 ms (benchmarks/link_loop.py)."""
        return self.anticipation.expected() if self.robot.lockstep else None

    def _accept(self) -> bool:
        ready, _, _ = select.select([self.server], [], [], 0.1)
        if not ready:
            return False
        self.sock, _ = self.server.accept()
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.sock.setblocking(False)
        return True

    def _refuse_others(self) -> None:
        """Tell a second bench the robot is busy (ERROR 7), instead of leaving
        its hello unanswered; looked for every DOOR_CHECK_S, one syscall, so
        the first bench's loop is not slowed."""
        now = time.monotonic()
        if now < self._door_at:
            return
        self._door_at = now + DOOR_CHECK_S
        for sock, _ in [r for r in self._refused if r[1] <= now]:
            sock.close()
        self._refused = [r for r in self._refused if r[1] > now]
        while select.select([self.server], [], [], 0)[0]:
            sock, _ = self.server.accept()
            try:
                sock.sendall(BUSY)
            except OSError:
                sock.close()
                continue
            self._refused.append((sock, now + REFUSED_LINGER_S))

    def _read(self) -> None:
        try:
            data = self.sock.recv(4096) if self.sock is not None else os.read(self.fd, 4096)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        now = time.monotonic()
        self.anticipation.arrived(now)
        if data and self.tap is not None:
            self.tap("rx", data)
        if not data:
            if self.sock is not None:  # the bench hung up: wait for the next one
                self.sock.close()
                self.sock = None
            return
        if not self.baud:
            self.robot.receive(data, now)
            self._flush(now)
            return
        arrives = self.rx_line.done_at(now, len(data))
        if self.robot.lockstep:
            # Lockstep answers depend on the command alone, not on the clock:
            # decode and step now, while the bytes are still "on the line", and
            # release the answer at `arrives`. The emulated robot so answers in
            # zero time, as the line's limit assumes, and the emulator's own
            # computing does not count as line time.
            # The answer leaves as the command has arrived: the reply's line
            # time runs from `arrives`, not from when this loop wakes for it.
            self.robot.receive(data, arrives)
            reply = self.robot.due(arrives)
            if reply:
                self.outbound.append((self.tx_line.done_at(arrives, len(reply)), reply))
        else:  # real time: the robot must not see it early
            self.inbound.append((arrives, data))

    def _flush(self, now: float) -> None:
        """Answer at once on an unpaced line (keeps lockstep latency low)."""
        data = self.robot.due(now)
        if data:
            self._write(data)

    def _write(self, data: bytes) -> None:
        self.anticipation.sent(time.monotonic())
        if self.tap is not None:
            self.tap("tx", data)
        try:
            if self.sock is not None:
                self.sock.sendall(data)
            elif self.fd is not None:
                # One write, never a wait: a bench that stops reading must not
                # stop the robot from reading (both sides blocked in write would
                # deadlock). What the pty cannot take is lost, as bytes sent to
                # a full UART receive buffer are.
                os.write(self.fd, data)
        except OSError:  # BlockingIOError included: the buffer is full
            pass
