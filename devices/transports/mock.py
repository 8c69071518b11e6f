"""`mock:SCENARIO`: a robot in memory, scripted to misbehave.

The mock is the emulator's robot (devices/robots/endpoint.py) behind an
in-memory port instead of a pty, so the bench's real protocol stack (framing,
CRC, sequence checks, timeouts) is what it exercises. Scenarios:

    ok                  a clean link
    noisy               bit errors (1e-4 per bit), drops, duplicates
    garbage             random bytes before the hello answer
    truncated           a third of the frames lose their tail
    wrong-version       the robot claims protocol version 99
    silent              the robot never answers
    vanish:N            the robot goes silent after N sensor frames
    disconnect:S        the link goes dead S seconds after the first byte
    realtime            the robot runs on its own clock at Ts

Parameters after the name: `mock:vanish:50`, `mock:disconnect:0.5`. After
any scenario, `?robot=PROFILE` builds the mock's robot as PROFILE rather than
as the bench's --robot: `mock:blind?robot=my-robot.toml`.
"""

from __future__ import annotations

import math

from devices.protocol import messages as m
from devices.robots.endpoint import Faults, RobotEndpoint
from devices.transports.clock import VirtualClock
from devices.transports.protocol_device import ProtocolDevice
from devices.transports.registry import DeviceSpecError, Transport, register
from devices.transports.serial_link import SerialLink
from devices.world.config import ConfigError
from devices.world.profiles import RobotProfile, resolve_profile
from devices.world.sim_device import SimDevice
from devices.world.tracks import Track

SCENARIOS = (
    "ok",
    "noisy",
    "garbage",
    "truncated",
    "wrong-version",
    "silent",
    "vanish",
    "disconnect",
    "realtime",
    "blind",
    "mislabel",
    "nan-truth",
    "error",
    "unattended",
)
PARAMETERS = {
    "vanish": "N, a whole number of sensor frames >= 0",
    "disconnect": "S, a finite number of seconds >= 0",
    "mislabel": "N, the sensor frame (from 1) whose sample number is 10 ahead",
    "nan-truth": "N, the sensor frame (from 1) whose true x is NaN",
    "error": "CODE, the ERROR code (1-255) sent after 20 sensor frames",
}


# The mock runs in virtual time (devices/transports/clock.py): its robot is in
# this process and answers as the bench reads, so with the wall clock any pause
# of the process (a compile, a loaded CI machine) counted against the robot.
# Virtual time passes as the bench waits and as bytes cross the line, at a
# nominal 115200 baud, so a scenario's timing is the same on every run.
LINE_BAUD = 115200
BYTE_S = 10 / LINE_BAUD  # 8N1: a start bit, 8 data bits, a stop bit


class ScenarioError(DeviceSpecError):
    """An unknown or malformed mock scenario."""


def _limit(value: float) -> float:
    """A scenario's limit: a negative, NaN or infinite one is never reached, so
    the robot would never misbehave."""
    if not value >= 0 or value == math.inf:
        raise ValueError(value)
    return value


def _whole(text: str, low: int, high: int | None = None) -> int:
    value = int(text)
    if value < low or (high is not None and value > high):
        raise ValueError(text)
    return value


def scenario_faults(spec: str) -> tuple[Faults, bool]:
    """Faults and lockstep flag for a scenario string."""
    name, _, arg = spec.partition(":")
    try:
        if name == "ok":
            return Faults(), True
        if name == "noisy":
            return Faults(bit_error_rate=1e-4, drop=0.01, duplicate=0.01), True
        if name == "garbage":
            return Faults(garbage_before_hello=200), True
        if name == "truncated":
            return Faults(truncate=0.33), True
        if name == "wrong-version":
            return Faults(version=99), True
        if name == "silent":
            return Faults(silent=True), True
        if name == "vanish":
            return Faults(vanish_after_frames=_limit(int(arg or 50))), True
        if name == "disconnect":
            return Faults(disconnect_after_s=_limit(float(arg or 0.5))), True
        if name == "realtime":
            return Faults(), False
        if name == "blind":  # a robot that knows no ground truth, as a real one
            return Faults(ground_truth=False), True
        if name == "unattended":
            return Faults(unattended=True), True
        if name == "mislabel":
            return Faults(mislabel_frame=_whole(arg or "20", 1)), True
        if name == "nan-truth":
            return Faults(nan_truth_frame=_whole(arg or "20", 1)), True
        if name == "error":
            return Faults(error_after=(20, _whole(arg or str(m.ERR_FAULT), 1, 255))), True
    except ValueError:
        raise ScenarioError(
            f"mock scenario '{spec}': bad parameter '{arg}' (expected {PARAMETERS[name]})"
        ) from None
    raise ScenarioError(f"unknown mock scenario '{name}' (expected one of {', '.join(SCENARIOS)})")


class InMemoryPort:
    """A pyserial-shaped port whose far end is a RobotEndpoint, on `clock`:
    a write takes the bytes' line time, a read waits (in virtual time) for
    the robot's next event or its timeout."""

    def __init__(self, robot: RobotEndpoint, clock: VirtualClock | None = None) -> None:
        self.robot = robot
        self.clock = clock or VirtualClock()
        self.timeout = 0.002
        self.buffer = bytearray()
        self.closed = False

    @property
    def in_waiting(self) -> int:
        self._pump(self.clock.now())
        return len(self.buffer)

    def write(self, data: bytes) -> int:
        if self.closed:
            raise OSError("port closed")
        self.clock.advance(len(data) * BYTE_S)
        now = self.clock.now()
        self.robot.receive(bytes(data), now)
        self._pump(now)
        return len(data)

    def read(self, n: int = 1) -> bytes:
        deadline = self.clock.now() + (self.timeout or 0)
        while True:
            now = self.clock.now()
            self._pump(now)
            if self.buffer or now >= deadline:
                out = bytes(self.buffer[:n])
                del self.buffer[:n]
                return out
            wake = min(deadline, self.robot.next_event(now))
            # an event the poll above left due stays due: in virtual time, a
            # wait of 0 would never end, so wait out the timeout instead
            self.clock.sleep((wake if wake > now else deadline) - now)

    def _pump(self, now: float) -> None:
        self.robot.poll(now)
        self.buffer += self.robot.due(now)

    def close(self) -> None:
        self.closed = True


def mock_body(spec: str, profile: RobotProfile) -> tuple[str, RobotProfile]:
    """The scenario and the mock robot's body: `SCENARIO?robot=PROFILE` drives
    a robot built as PROFILE while the bench models it as its --robot, a
    sim-to-real gap in memory (hil calibrate's tests hide a robot this way);
    without it the body is the bench's profile."""
    scenario, mark, query = spec.partition("?")
    if not mark:
        return spec, profile
    key, eq, value = query.partition("=")
    if key != "robot" or not eq or not value:
        raise ScenarioError(
            f"mock:{spec}: unknown option '{query}' (expected ?robot=PROFILE,"
            f" a built-in robot name or a .toml file)"
        )
    try:
        return scenario, resolve_profile(value)
    except ConfigError as exc:
        raise ScenarioError(f"mock:{spec}: {exc}") from None


def mock_device(spec: str, profile: RobotProfile, track: Track) -> ProtocolDevice:
    scenario, body = mock_body(spec, profile)
    faults, lockstep = scenario_faults(scenario)
    # the identity names the scenario only, as a real robot names no profile
    robot = RobotEndpoint(
        SimDevice(body, track),
        lockstep=lockstep,
        faults=faults,
        identity=f"mock robot ({scenario})",
    )
    clock = VirtualClock()
    return ProtocolDevice(
        SerialLink(InMemoryPort(robot, clock), f"mock:{spec}", clock.now), "mock", now=clock.now
    )


# the scenario is checked as the device is made, not as the command line is
# parsed: its errors read "hil eval: error: mock scenario ..." (docs/protocol.md)
TRANSPORT = register(
    Transport(
        "mock",
        "mock:SCENARIO",
        "a robot in memory, scripted to misbehave; scenarios in docs/protocol.md",
        mock_device,
        menu=(("mock robot (scenario)", "mock"),),
        placeholder="scenario: noisy, garbage, truncated, silent, vanish:N, ...",
        missing="type a mock scenario (noisy, garbage, silent, vanish:N, ...)",
    )
)
