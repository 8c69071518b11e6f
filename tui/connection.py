"""The bench's link to a robot as the UI holds it: which device, its state
(disconnected, connecting, connected, failed) and its statistics.

Devices come from hil.options.setup.device, as for the command line. The emulator is
`hil emulate`'s virtual robot on a pty, and the firmware is `hil fil`'s robot
firmware on simavr, each served by a thread of this process; the bench reaches
either over its pty like any serial robot.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from devices.device import Device, DeviceError, DeviceInfo
from devices.transports import registry as transports
from devices.world.profiles import RobotProfile
from devices.world.tracks import Track
from hil import first_run
from hil.errors import UsageError
from hil.eval.tries import check_fits_profile
from hil.options import setup
from hil.run_log import link_summary

DISCONNECTED, CONNECTING, CONNECTED, FAILED = "disconnected", "connecting", "connected", "failed"


def kind_options() -> list[tuple[str, str]]:
    """The device panel's kind menu, (label, kind), from the table of
    transports: a kind is a transport's name, or a whole device string for a
    transport that takes no address (emulator:realtime)."""
    return [entry for t in transports.transports(load_plugins=True) for entry in t.entries()]


def _kinds() -> tuple[str, ...]:
    return tuple(kind for _, kind in kind_options())


def placeholder(kind: str) -> str:
    """The address field's hint for a kind ('' when it takes no address)."""
    found = transports.transport(kind.partition(":")[0])
    return found.placeholder if found is not None and kind == found.name else ""


def device_spec(kind: str, port: str | None = None, typed: str = "") -> str:
    """The device string for a choice in the device panel: `port` is the serial
    port picked from the list, `typed` what was typed (a port, INTERFACE:CHANNEL
    or a mock scenario); typed text wins over the list."""
    kinds = _kinds()
    if kind not in kinds:
        raise UsageError(f"unknown device kind '{kind}' (expected one of {', '.join(kinds)})")
    found = transports.transport(kind.partition(":")[0])
    if kind != found.name or found.argument == "none":
        return kind  # a whole device string: sim, emulator:realtime
    chosen = typed.strip().removeprefix(f"{kind}:") or (port if found.lists_ports else None)
    if chosen:
        return f"{kind}:{chosen}"
    if found.argument == "optional":
        return kind
    raise UsageError(found.missing or f"type the address: {found.syntax}")


def split_spec(spec: str) -> tuple[str, str]:
    """The inverse of device_spec: (kind, typed text) for a --device string."""
    if spec in _kinds():
        return spec, ""
    kind, _, rest = spec.partition(":")
    found = transports.transport(kind)
    if found is not None and found.argument != "none" and rest and kind in _kinds():
        return kind, rest
    raise UsageError(f"unknown device '{spec}' (expected {transports.expected()})")


@dataclass(frozen=True)
class ConnectionView:
    """What the screen shows of a connection: a copy, handed to the screen's
    thread in a message (the connection itself changes on a worker's)."""

    state: str = DISCONNECTED
    spec: str | None = None
    where: str | None = None  # the device string, with the pty behind a served robot
    identity: str | None = None  # the robot's INFO, once connected
    message: str = ""


class Connection:
    """One device at a time. connect() blocks (run it in a worker thread);
    every failure leaves the state FAILED with the device's message.
    `changed(view)` is called, on whichever thread changed it, after every
    change of what the screen shows."""

    def __init__(
        self,
        profile: RobotProfile,
        track: Track,
        changed: Callable[[ConnectionView], None] | None = None,
    ) -> None:
        self.profile, self.track, self.changed = profile, track, changed
        self.state = DISCONNECTED
        self.spec: str | None = None
        self.wire: str | None = None  # what the bench opened (the emulator's pty)
        self.device: Device | None = None
        self.info: DeviceInfo | None = None
        self.message = ""

    @property
    def connected(self) -> bool:
        return self.state == CONNECTED

    def begin(self, spec: str) -> None:
        """Say `spec` is connecting, before the worker that connects starts
        (so the screen never names the previous device as connecting)."""
        self.spec, self.state, self.message = spec, CONNECTING, ""
        self._changed()

    def connect(self, spec: str) -> bool:
        self.disconnect()
        self.begin(spec)
        try:
            # the simulator's kernels load (or, the first time, compile) as it opens
            with first_run.announcing(first_run.SIMULATOR, self._note):
                device = setup.device(spec, self.profile, self.track)
                self.wire = getattr(device, "wire", spec)  # a served robot's pty
                self.info = device.open()
            self.device = device
            # a robot made for another track or profile is refused here, as hil eval does
            check_fits_profile(self.info, self.profile, self.track)
        except (DeviceError, UsageError) as exc:
            self._release()
            self.state, self.message = FAILED, str(exc)
            self._changed()
            return False
        self.state = CONNECTED
        self._changed()
        return True

    def _note(self, text: str) -> None:
        """What the connecting is doing (the first run's compile), for the device line."""
        self.message = text
        self._changed()

    def disconnect(self) -> None:
        self._release()
        self.state, self.message, self.info = DISCONNECTED, "", None
        self._changed()

    def view(self) -> ConnectionView:
        identity = self.info.identity if self.info is not None else None
        return ConnectionView(self.state, self.spec, self.where, identity, self.message)

    def _changed(self) -> None:
        if self.changed is not None:
            self.changed(self.view())

    @property
    def emulator(self):
        """What serves the robot's pty, when this process serves it (a
        ServedDevice's server: the emulator, the firmware in the loop)."""
        return getattr(self.device, "server", None) if self.device is not None else None

    @property
    def where(self) -> str | None:
        """The device string, with the pty behind the emulator."""
        if self.wire and self.wire != self.spec:
            return f"{self.spec} on {self.wire}"
        return self.spec

    def lost(self, detail: str) -> None:
        """The link died during a run: release it and say why."""
        self._release()
        self.state, self.message = FAILED, f"link lost: {detail}"
        self._changed()

    def set_tap(self, tap) -> None:
        """Route the raw bytes of an open link to `tap` (a log), or stop (None)."""
        if self.device is not None:
            self.device.set_tap(tap)

    def link_summary(self) -> dict | None:
        """The link's counters since connecting (None for the in-process simulator)."""
        return link_summary(self.device) if self.device is not None else None

    def _release(self) -> None:
        device, self.device = self.device, None
        if device is not None:
            try:
                device.stop()
            except DeviceError:
                pass
            finally:
                device.close()  # a served robot's server stops with it
