"""`sim`: the simulator in this process, with no wire at all."""

from __future__ import annotations

from devices.transports.registry import Transport, register
from devices.world.sim_device import SimDevice

TRANSPORT = register(
    Transport(
        "sim",
        "sim",
        "the in-process simulator",
        lambda argument, profile, track: SimDevice(profile, track),
        argument="none",
        menu=(("simulator (in-process)", "sim"),),
    )
)
