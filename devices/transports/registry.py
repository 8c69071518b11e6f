"""The table of transports: every `--device` kind, as python-can's interface
table or pyserial's URL handlers. Each kind is one module of this package
that registers a `Transport`: its name, its syntax as the user types it, its
help line, a check of the text done when the command line is parsed, its
constructor, and what the terminal UI's device panel offers for it.

`--device` parsing, hil.options.setup.device, the TUI's device panel, the help texts
and the "unknown device" errors all read this table (docs/transports.md).
Transports of other packages come from the `hil.transports` entry-point
group, loaded when first named (or when the whole table is listed).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from typing import Literal

from devices.device import Device
from devices.world.profiles import RobotProfile
from devices.world.tracks import Track

ENTRY_POINT_GROUP = "hil.transports"
# the built-in kinds, in the order help texts and the device panel list them
BUILTIN = ("sim", "serial", "can", "emulator", "firmware", "mock")


class DeviceSpecError(ValueError):
    """A device string no transport takes, or one its transport refuses; also
    a robot this process would serve that cannot be started (no toolchain, no
    pty). The bench reports it as bad input (exit status 2)."""


Constructor = Callable[[str, RobotProfile, Track], Device]


def _any_text(argument: str) -> None:
    """The default parse-time check: the constructor checks the argument."""


# a parse-time check raises DeviceSpecError; what it returns is ignored (a parser may be one)
Check = Callable[[str], object]


@dataclass(frozen=True)
class Transport:
    """One device kind. A spec is NAME or NAME:ARGUMENT; `argument` says
    whether the ARGUMENT is "none", "optional" or "required"."""

    name: str
    syntax: str  # as the user types it: serial:PORT[@BAUD]
    help: str  # one line, for --help
    open: Constructor  # (argument, robot profile, track) -> an unopened Device
    argument: Literal["none", "optional", "required"] = "required"
    check: Check = _any_text  # the argument's text, at parse time
    # the device panel: its menu entries (label, what the kind menu holds); the
    # address field's hint; what to say when no address is typed; and whether
    # the serial ports pyserial lists are addresses for it
    menu: tuple[tuple[str, str], ...] = ()
    placeholder: str = ""
    missing: str = ""
    lists_ports: bool = False

    def split(self, spec: str) -> str:
        """The ARGUMENT of `spec`, its presence checked against `argument`."""
        _, colon, argument = spec.partition(":")
        if self.argument == "required" and not argument:
            raise DeviceSpecError(f"device '{spec}': expected {self.syntax}")
        if self.argument == "none" and colon:
            raise DeviceSpecError(
                f"device '{spec}': {self.name} takes nothing after it (expected {self.syntax})"
            )
        return argument

    def entries(self) -> tuple[tuple[str, str], ...]:
        return self.menu or ((self.help, self.name),)


_table: dict[str, Transport] = {}
_builtins_loaded = False


def register(transport: Transport) -> Transport:
    """Add a transport to the table (a module calls this as it is imported);
    a second transport of the same name replaces the first."""
    _table[transport.name] = transport
    return transport


def _load_builtins() -> None:
    global _builtins_loaded
    if not _builtins_loaded:
        _builtins_loaded = True
        for name in BUILTIN:
            importlib.import_module(f"{__package__}.{name}")


def _entry_points() -> dict[str, metadata.EntryPoint]:
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def _load_entry_point(ep: metadata.EntryPoint) -> Transport:
    where = f"transport '{ep.name}' ({ep.value}, entry point group {ENTRY_POINT_GROUP})"
    try:
        loaded = ep.load()
    except Exception as exc:  # a third party's import error, whatever it is
        raise DeviceSpecError(f"{where} failed to load: {type(exc).__name__}: {exc}") from None
    if not isinstance(loaded, Transport):
        raise DeviceSpecError(
            f"{where} is a {type(loaded).__name__}, expected a"
            f" devices.transports.registry.Transport"
        )
    if loaded.name != ep.name:
        raise DeviceSpecError(f"{where} registers the name '{loaded.name}'")
    return register(loaded)


def transports(load_plugins: bool = False) -> list[Transport]:
    """The table: built-ins in BUILTIN's order, then the others as registered.
    `load_plugins` also loads every entry point (the device panel lists them);
    one that fails to load is left out of the list, and naming it gives its
    error."""
    _load_builtins()
    if load_plugins:
        for name, ep in _entry_points().items():
            if name not in _table:
                try:
                    _load_entry_point(ep)
                except DeviceSpecError:
                    continue
    builtin = [_table[name] for name in BUILTIN if name in _table]
    return builtin + [t for name, t in _table.items() if name not in BUILTIN]


def plugin_names() -> list[str]:
    """Names the entry points offer that are not loaded yet (help texts name
    them without importing them)."""
    _load_builtins()
    return [name for name in _entry_points() if name not in _table]


def expected() -> str:
    """'sim, serial:PORT[@BAUD], ... or mock:SCENARIO': every syntax the table takes."""
    syntaxes = [t.syntax for t in transports()] + plugin_names()
    return ", ".join(syntaxes[:-1]) + f" or {syntaxes[-1]}" if len(syntaxes) > 1 else syntaxes[0]


def transport(name: str) -> Transport | None:
    """The transport called `name`, loading its entry point if it has one."""
    _load_builtins()
    if name not in _table:
        ep = _entry_points().get(name)
        if ep is not None:
            return _load_entry_point(ep)
    return _table.get(name)


def resolve(spec: str) -> tuple[Transport, str]:
    """(the transport, the argument) for a device string, the argument's text
    checked; a DeviceSpecError names what is wrong."""
    found = transport(spec.partition(":")[0])
    if found is None:
        raise DeviceSpecError(f"unknown device '{spec}' (expected {expected()})")
    argument = found.split(spec)
    found.check(argument)
    return found, argument


def make(spec: str, profile: RobotProfile, track: Track) -> Device:
    """The device a string names, not yet opened."""
    found, argument = resolve(spec)
    return found.open(argument, profile, track)
