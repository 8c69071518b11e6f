"""The device interface that the episode loop drives, and the frames it carries.

The lifecycle follows ros2_control's hardware components: `open` checks the
peer and returns what it is, `start_episode` places (or waits for) the robot,
`exchange` sends one motor command and returns the next sensor frame, `stop`
commands zero duty, `close` releases the link. Every device kind implements it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Self

import numpy as np

SENSOR_BITS = np.arange(32, dtype=np.uint64)
MARKER_LEFT, MARKER_RIGHT = 1, 2


class DeviceError(Exception):
    """Base of every error a device raises; the bench ends the run cleanly."""


class LinkLost(DeviceError):
    """No frame arrived in time, or the port went away."""


class ProtocolViolation(DeviceError):
    """The peer sent something the protocol does not allow."""


class DeviceFault(DeviceError):
    """The device reported a fault of its own."""


class SessionRefused(ProtocolViolation):
    """The device refused the session (ERROR 5, unsupported version): no
    further episode can run until a new hello."""


@dataclass(frozen=True)
class DeviceInfo:
    kind: str  # "sim", "serial", ...
    identity: str  # free text naming the robot or emulator
    sensor_count: int
    ts_s: float
    ground_truth: bool  # frames carry the true pose (simulators only)
    operator: bool = False  # a person places the robot and starts each episode


@dataclass(frozen=True, slots=True)
class GroundTruth:
    x: float
    y: float
    heading: float
    progress_m: float  # the sensor array's arc length along the track, unwrapped
    off_track_m: float  # the array centre's distance from that point of the line


@dataclass(frozen=True, slots=True)
class SensorFrame:
    seq: int
    t_s: float  # device time
    sensors: int  # bit i = sensor i sees the line (sensor 0 leftmost)
    markers: int  # MARKER_LEFT | MARKER_RIGHT bits
    truth: GroundTruth | None = None

    def sensor_array(self, count: int) -> np.ndarray:
        return ((np.uint64(self.sensors) >> SENSOR_BITS[:count]) & np.uint64(1)).astype(bool)


@dataclass(frozen=True, slots=True)
class MotorCommand:
    seq: int
    left: float  # duty in [-1, 1], the fraction of maximum wheel speed
    right: float


DUTY_STEPS = 10000  # duties travel in steps of 1e-4 (docs/protocol.md)


def quantize_duty(duty):
    """A duty (or array of duties) as the wire carries it: clipped to [-1, 1]
    and rounded to 1e-4. Every loop applies this before a command leaves, so
    the in-process simulator and a robot on a wire see the same numbers."""
    # rint/minimum/maximum: the same result as round(clip()), without clip's overhead
    return np.rint(np.minimum(np.maximum(duty, -1.0), 1.0) * DUTY_STEPS) / DUTY_STEPS


def quantize_one(duty: float) -> float:
    """quantize_duty for one duty, in plain floats (round() halves to even, as
    np.rint does): numpy's overhead on a single value is most of its cost."""
    if duty != duty:  # NaN passes, as through quantize_duty
        return duty
    return round(min(max(duty, -1.0), 1.0) * DUTY_STEPS) / DUTY_STEPS


class Device(ABC):
    """One robot, frame by frame."""

    info: DeviceInfo
    refused = False  # the robot refused the session (SessionRefused): no more episodes
    operator_wait_s = 300.0  # how long start_episode waits for a person to start the robot

    @abstractmethod
    def open(self) -> DeviceInfo: ...

    @abstractmethod
    def start_episode(self, reverse: bool, seed: int) -> SensorFrame:
        """Place the robot at the start (a real robot: wait for the operator) and
        return its first frame. `reverse` drives the track the other way."""

    @abstractmethod
    def exchange(self, command: MotorCommand) -> SensorFrame:
        """Send one command and return the frame it leads to: send(), receive()."""

    def send(self, command: MotorCommand) -> None:
        """The first half of exchange(): a device on a wire writes the command
        now, so a loop can do its bookkeeping (learning, logging) while the
        robot acts; receive() returns the frame it leads to. A device without
        a wire keeps it until receive()."""
        self._outgoing = command

    def receive(self) -> SensorFrame:
        """The frame the command of the latest send() leads to."""
        return self.exchange(self._outgoing)

    @abstractmethod
    def stop(self) -> None:
        """Command zero duty. Safe to call at any time, more than once."""

    @abstractmethod
    def close(self) -> None: ...

    def set_tap(self, tap) -> None:
        """Show the raw traffic of the device's wire to `tap(direction, data[,
        can_id])` (a log), or stop (None). A device without a wire has none."""
        del tap  # no wire, no traffic to show

    def __enter__(self) -> Self:
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        try:
            self.stop()
        finally:
            self.close()


class DeviceInFront(Device):
    """A device in front of another (`device`): every call goes through to it,
    and so does any attribute it has (link, loop: its statistics); a subclass
    overrides what it adds (a pace, a robot to end on close)."""

    def __init__(self, device: Device) -> None:
        self.device = device

    def __getattr__(self, name: str):
        return getattr(self.__dict__["device"], name)

    @property
    def info(self) -> DeviceInfo:
        return self.device.info

    def open(self) -> DeviceInfo:
        return self.device.open()

    def start_episode(self, reverse: bool, seed: int) -> SensorFrame:
        return self.device.start_episode(reverse, seed)

    def exchange(self, command: MotorCommand) -> SensorFrame:
        return self.device.exchange(command)

    def send(self, command: MotorCommand) -> None:
        self.device.send(command)

    def receive(self) -> SensorFrame:
        return self.device.receive()

    def stop(self) -> None:
        self.device.stop()

    def close(self) -> None:
        self.device.close()

    def set_tap(self, tap) -> None:
        self.device.set_tap(tap)
