"""The robot's physical world for the firmware: the Python simulator, read
through the sensor pins and moved by the motor pins."""

from __future__ import annotations

from devices.device import MotorCommand, SensorFrame
from devices.robots.fil import board
from devices.robots.fil.harness import Harness
from devices.world.sim_device import SimDevice

FIRMWARE_TS_S = 0.010  # TS_MS in devices/firmware/src/config.h


class World:
    def __init__(self, harness: Harness, profile, track, model: str | None = None) -> None:
        if abs(profile.ts_s - FIRMWARE_TS_S) > 1e-12:
            raise ValueError(
                f"robot profile '{profile.name}' has Ts = {profile.ts_s * 1e3:g} ms;"
                f" the firmware samples every {FIRMWARE_TS_S * 1e3:g} ms"
                f" (rebuild it with TS_MS to change that)"
            )
        self.h = harness
        self.device = SimDevice(profile, track, model)
        self.device.open()
        self.ts_s = profile.ts_s
        self.button = False
        self.frame: SensorFrame | None = None
        self.steps = 0
        board.drive_sensors(harness, 0, 0, False)

    def place(self, reverse: bool, seed: int) -> SensorFrame:
        """Put the robot at the start line, as an operator would."""
        self.steps = 0
        return self._show(self.device.start_episode(reverse, seed))

    def step(self) -> tuple[SensorFrame, tuple[float, float]]:
        """Advance one Ts with the duties on the motor pins now (held for the
        whole step, as the Python simulator holds a command)."""
        duties = board.motor_duties(self.h)
        self.steps += 1
        return self._show(self.device.exchange(MotorCommand(self.steps, *duties))), duties

    def press(self, pressed: bool) -> None:
        self.button = pressed
        board.press_button(self.h, pressed)

    def _show(self, frame: SensorFrame) -> SensorFrame:
        self.frame = frame
        board.drive_sensors(self.h, frame.sensors, frame.markers, self.button)
        return frame
