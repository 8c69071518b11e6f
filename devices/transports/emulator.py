"""`emulator[:realtime]`: `hil emulate`'s virtual robot, served by a thread of
this process on a pty and reached over it like any serial robot."""

from __future__ import annotations

from devices.robots.emulator import Emulator
from devices.robots.endpoint import Faults, RobotEndpoint
from devices.transports.identity import identity_naming
from devices.transports.registry import DeviceSpecError, Transport, register
from devices.transports.served import ServedDevice, serve
from devices.world.profiles import RobotProfile
from devices.world.sim_device import SimDevice
from devices.world.tracks import Track

MODES = ("lockstep", "realtime")


def check_mode(mode: str) -> None:
    if mode not in MODES:
        raise DeviceSpecError(f"unknown emulator mode '{mode}' (expected {' or '.join(MODES)})")


def emulated_robot(
    profile: RobotProfile, track: Track, mode: str, faults: Faults | None = None
) -> RobotEndpoint:
    """The simulator behind the wire protocol, stepping on each command
    (lockstep) or on its own clock (realtime)."""
    check_mode(mode)
    return RobotEndpoint(
        SimDevice(profile, track),
        lockstep=mode == "lockstep",
        faults=faults or Faults(),
        identity=identity_naming("hil emulator", profile.name, track.name, mode),
    )


def _emulator(argument: str, profile: RobotProfile, track: Track) -> ServedDevice:
    return serve(
        Emulator(emulated_robot(profile, track, argument or "lockstep"), "pty"), "the emulator"
    )


TRANSPORT = register(
    Transport(
        "emulator",
        "emulator[:realtime]",
        "hil emulate's robot, served by this process on a pty",
        _emulator,
        argument="optional",
        check=lambda mode: check_mode(mode or "lockstep"),
        menu=(
            ("emulator on a pty, lockstep", "emulator"),
            ("emulator on a pty, real time", "emulator:realtime"),
        ),
    )
)
