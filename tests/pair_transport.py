"""A transport for the tests only, to show that a transport is one file:
`pair:MODE` is the emulator's robot (lockstep or realtime) on the far end of
a socketpair, served by a thread of this process. The bench's side is a Link
of its own (COBS frames on the socket), so ProtocolDevice runs over something
that is neither the serial link nor the CAN link.

Importing the module registers it; tests/test_transports.py also reaches it
through the `hil.transports` entry-point group."""

from __future__ import annotations

import select
import socket
import time

from devices.device import LinkLost
from devices.protocol.framing import Deframer, LinkStats, SequenceCheck, frame
from devices.protocol.messages import Message
from devices.robots.endpoint import RobotEndpoint
from devices.robots.serving import Served
from devices.transports.emulator import check_mode, emulated_robot
from devices.transports.protocol_device import ProtocolDevice
from devices.transports.registry import Transport, register


class SocketLink:
    """A devices.transports.link.Link over a connected stream socket."""

    def __init__(self, sock: socket.socket, name: str) -> None:
        self.sock, self.name = sock, name
        self.stats = LinkStats()
        self.deframer = Deframer(self.stats)
        self.incoming = SequenceCheck(self.stats)
        self.tap = None

    def send(self, msg: Message) -> None:
        data = frame(msg)
        try:
            self.sock.sendall(data)
        except OSError as exc:
            raise LinkLost(f"{self.name}: send failed ({exc})") from None
        self.stats.bytes_out += len(data)
        if self.tap is not None:
            self.tap("tx", data)

    def receive(self, timeout: float) -> list[Message]:
        deadline = time.monotonic() + timeout
        while True:
            if select.select([self.sock], [], [], max(0.0, deadline - time.monotonic()))[0]:
                data = self.sock.recv(4096)
                if not data:
                    raise LinkLost(f"{self.name}: the robot hung up")
                if self.tap is not None:
                    self.tap("rx", data)
                fresh = [msg for msg in self.deframer.feed(data) if self.incoming.accept(msg.seq)]
                if fresh:
                    return fresh
            if time.monotonic() >= deadline:
                return []

    def close(self) -> None:
        self.sock.close()


class PairRobot(Served):
    """The robot endpoint behind the far socket, stepped by a daemon thread."""

    thread_name = "hil-test-pair"

    def __init__(self, robot: RobotEndpoint) -> None:
        Served.__init__(self)
        self.robot = robot
        self.near, self.far = socket.socketpair()

    def open(self) -> str:
        return "pair"

    def serve(self) -> None:
        while not self.stop_event.is_set():
            now = time.monotonic()
            self.robot.poll(now)
            data = self.robot.due(now)
            if data:
                self.far.sendall(data)
            wake = self.robot.next_event(now)
            if select.select([self.far], [], [], max(0.0, wake - time.monotonic()))[0]:
                data = self.far.recv(4096)
                if not data:  # the bench closed its end
                    return
                self.robot.receive(data, time.monotonic())

    def release(self) -> None:
        self.near.close()
        self.far.close()


class PairDevice(ProtocolDevice):
    def __init__(self, robot: RobotEndpoint, spec: str) -> None:
        super().__init__(None, "pair")
        self.robot, self.spec = PairRobot(robot), spec

    def open(self):
        self.robot.start()
        self.link = SocketLink(self.robot.near, self.spec)
        return super().open()

    def close(self) -> None:
        self.robot.stop()


TRANSPORT = register(
    Transport(
        "pair",
        "pair:MODE",
        "the emulator's robot on a socketpair (tests only)",
        lambda mode, profile, track: PairDevice(
            emulated_robot(profile, track, mode), f"pair:{mode}"
        ),
        check=check_mode,
        placeholder="lockstep or realtime",
        missing="type the mode",
    )
)
