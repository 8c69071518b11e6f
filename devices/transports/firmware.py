"""`firmware`: `hil fil`'s robot firmware on simavr, served by a thread of
this process on a pty and reached over it like any serial robot."""

from __future__ import annotations

from devices.transports.registry import DeviceSpecError, Transport, register
from devices.transports.served import ServedDevice, serve
from devices.world.profiles import RobotProfile
from devices.world.tracks import Track


def _firmware(argument: str, profile: RobotProfile, track: Track) -> ServedDevice:
    from devices.robots.fil.build import BuildError, build  # simavr only when asked for
    from devices.robots.fil.harness import HarnessError
    from devices.robots.fil.loop import FirmwareLoop

    failures = (BuildError, HarnessError, ValueError, OSError)
    try:
        server = FirmwareLoop(build(), profile, track)
    except failures as exc:
        raise DeviceSpecError(f"cannot start the firmware in the loop: {exc}") from None
    return serve(server, "the firmware in the loop", failures)


TRANSPORT = register(
    Transport(
        "firmware",
        "firmware",
        "hil fil's robot firmware on simavr, served by this process on a pty",
        _firmware,
        argument="none",
        menu=(("robot firmware on simavr (hil fil)", "firmware"),),
    )
)
