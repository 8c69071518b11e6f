"""The virtual robot on a CAN bus: the same robot as the serial emulator,
answering on a python-can bus. With the `virtual` interface the bench and the
emulator must share one process (tests, the TUI): python-can's virtual bus
lives in the process's memory. On a real bus (socketcan, ...) they may run
anywhere on it; `serial:pty` (python-can's serial interface on one end of a
null-modem pty pair, devices/robots/null_modem.py) reaches a bench in another
process on this machine with no CAN hardware and no vcan."""

from __future__ import annotations

import time

import can

from devices.protocol import can_codec
from devices.robots.endpoint import RobotEndpoint
from devices.robots.null_modem import NullModem
from devices.robots.serving import Served


class CanEmulator(Served):
    thread_name = "hil-can-emulator"

    def __init__(self, robot: RobotEndpoint, interface: str, channel: str) -> None:
        self.robot = robot
        self.interface, self.channel = interface, channel
        self.bus: can.BusABC | None = None
        self.modem: NullModem | None = None
        self.assembler = can_codec.Assembler()
        Served.__init__(self)
        self.tap = None  # tap(direction, data, can_id) from the robot's side: rx in, tx out

    def open(self) -> str:
        """The bus joined; returns the --device string for the bench."""
        if (self.interface, self.channel) == ("serial", "pty"):
            self.modem = NullModem()
            robot_end, bench_end = self.modem.paths
            try:
                self.bus = can.Bus(interface="serial", channel=robot_end)
            except BaseException:
                self.modem.close()
                raise
            return f"can:serial:{bench_end}"
        self.bus = can.Bus(interface=self.interface, channel=self.channel)
        return f"can:{self.interface}:{self.channel}"

    def release(self) -> None:
        if self.bus is not None:
            self.bus.shutdown()
        if self.modem is not None:
            self.modem.close()

    def serve(self) -> None:
        while not self.stop_event.is_set():
            now = time.monotonic()
            self.robot.poll(now)
            self._send(now)
            wait = max(0.0, min(self.robot.next_event(now) - time.monotonic(), 0.05))
            frame = self.bus.recv(wait)
            if frame is None or frame.is_error_frame:
                continue
            if self.tap is not None:
                self.tap("rx", bytes(frame.data), frame.arbitration_id)
            msg = self.assembler.feed(frame.arbitration_id, frame.data)
            if msg is not None:
                now = time.monotonic()
                self.robot.receive_messages([msg], now)
                self._send(now)

    def _send(self, now: float) -> None:
        for msg in self.robot.due_messages(now):
            for arbitration_id, data in can_codec.encode(msg):
                self.bus.send(
                    can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)
                )
                if self.tap is not None:
                    self.tap("tx", bytes(data), arbitration_id)
