"""A device held to a pace: at most `speed` seconds of the robot's time per
second of the wall clock. The in-process simulator runs far faster than
life; a view that shows it (the TUI) wraps it in this to be watched."""

from __future__ import annotations

import time

from devices.device import Device, DeviceInFront, MotorCommand, SensorFrame


class Paced(DeviceInFront):
    def __init__(
        self, device: Device, speed: float = 1.0, clock=time.monotonic, sleep=time.sleep
    ) -> None:
        if not speed > 0:
            raise ValueError(f"pace {speed}: expected robot seconds per wall second > 0")
        super().__init__(device)
        self.speed, self.clock, self.sleep = speed, clock, sleep
        self._origin: tuple[float, float] | None = None  # (wall, robot time) at the start

    def start_episode(self, reverse: bool, seed: int) -> SensorFrame:
        frame = self.device.start_episode(reverse, seed)
        self._origin = (self.clock(), frame.t_s)
        return frame

    def exchange(self, command: MotorCommand) -> SensorFrame:
        return self._hold(self.device.exchange(command))

    def receive(self) -> SensorFrame:
        return self._hold(self.device.receive())

    def _hold(self, frame: SensorFrame) -> SensorFrame:
        """Return `frame` no sooner than the wall clock has caught up with it."""
        if self._origin is not None:
            wall0, t0 = self._origin
            ahead = (frame.t_s - t0) / self.speed - (self.clock() - wall0)
            if ahead > 0:
                self.sleep(ahead)
        return frame
