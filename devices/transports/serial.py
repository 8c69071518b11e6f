"""`serial:PORT[@BAUD][?OPTIONS]`: a robot on a serial port.

PORT is anything pyserial's serial_for_url accepts: /dev/ttyUSB0, COM3, a
pty, socket://host:port, rfc2217://host:port, loop://, spy://PORT?file=...
OPTIONS are `&`-separated: the bench's own (dtr=0|1, rts=0|1, boot=SECONDS,
docs/transports.md) are taken out; the rest belong to the URL handler
(spy's file=, rfc2217's logging=, ...) and go to pyserial with the URL.
"""

from __future__ import annotations

import errno
import math
import os
import re
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from urllib.parse import urlsplit

import serial

from devices.device import LinkLost
from devices.transports.protocol_device import ProtocolDevice
from devices.transports.registry import DeviceSpecError, Transport, register
from devices.transports.serial_link import READ_SLICE_S, SerialLink

DEFAULT_BAUD = 115200
MAX_BAUD = 10_000_000  # far above any UART; also bounds hil emulate --baud
WRITE_TIMEOUT_S = 1.0  # a write that cannot finish in this long: the link is lost
MAX_BOOT_S = 30.0  # a bootloader takes 1-2 s; anything near this is a typo
BENCH_OPTIONS = ("dtr", "rts", "boot")


@dataclass(frozen=True)
class PortSpec:
    """What `serial:` names: the URL pyserial opens (the bench's options
    taken out), the baud rate, the modem lines to set as the port opens, and
    how long a board that resets on opening takes to boot."""

    url: str
    baud: int = DEFAULT_BAUD
    dtr: bool = True  # pyserial's default, and what terminal programs do
    rts: bool = True
    boot_s: float = 0.0


def parse_serial(spec: str) -> PortSpec:
    """'PORT[@BAUD][?OPTIONS]'; a DeviceSpecError (a ValueError) naming what is bad.

    What follows the last '@' before the options is the baud rate (no
    pyserial URL scheme uses an '@'); a port whose name holds one takes an
    explicit rate: 'odd@name@115200'. 'URL?QUERY@BAUD', the order before the
    bench had options, is still read."""
    head, q, query = spec.partition("?")
    if q and "@" not in head:
        old_order = re.fullmatch(r"(.*)@([0-9]+)", query, re.S)
        if old_order:
            query, head = old_order[1], f"{head}@{old_order[2]}"
    port, at, baud = head.rpartition("@")
    if not at:
        port, baud = head, str(DEFAULT_BAUD)
    _check_socket_url(port, spec)
    if not re.fullmatch(r"[0-9]+", baud):
        expected = "a whole number of bits per second"
    elif not 1 <= int(baud) <= MAX_BAUD:
        expected = f"1 to {MAX_BAUD} bits per second"
    else:
        expected = ""
    if expected:
        raise DeviceSpecError(
            f"bad baud rate '{baud}' in serial:{spec} (expected {expected}, e.g. @115200)"
        )
    ours, theirs = {}, []
    for item in query.split("&") if query else []:
        key, _, value = item.partition("=")
        if key in BENCH_OPTIONS:
            ours[key] = _option(key, value, spec)
        elif "://" in port:
            theirs.append(item)  # the URL handler's, checked by pyserial at open
        else:
            raise DeviceSpecError(
                f"unknown option '{key}' in serial:{spec} (a port takes"
                f" dtr=0|1, rts=0|1 and boot=SECONDS)"
            )
    url = port + ("?" + "&".join(theirs) if theirs else "")
    return PortSpec(
        url, int(baud), ours.get("dtr", True), ours.get("rts", True), ours.get("boot", 0.0)
    )


def check_serial(spec: str) -> PortSpec:
    """parse_serial, and a loop-back refused: pyserial's loop:// sends every
    frame back, so the bench would wait for an INFO while reading its own
    HELLO, and the unanswered hello's advice (a boot delay) would mislead."""
    parsed = parse_serial(spec)
    if is_loop_back(parsed.url):
        raise DeviceSpecError(
            f"serial:{spec} is pyserial's loop-back: every frame the bench sends"
            f" comes back to it, and no robot is there to answer; name the"
            f" robot's port (hil ports lists them) or an emulator's (hil emulate)"
        )
    return parsed


def is_loop_back(url: str) -> bool:
    """Whether pyserial opens `url` as its loop-back (spy:// wraps another URL)."""
    return re.match(r"(spy://)?loop://", url, re.I) is not None


def _option(key: str, value: str, spec: str):
    if key in ("dtr", "rts"):
        if value not in ("0", "1"):
            raise DeviceSpecError(
                f"bad {key}='{value}' in serial:{spec} (expected {key}=1, the"
                f" line asserted, or {key}=0)"
            )
        return value == "1"
    try:
        seconds = float(value)
    except ValueError:
        seconds = math.nan
    if not 0 <= seconds <= MAX_BOOT_S:
        raise DeviceSpecError(
            f"bad boot='{value}' in serial:{spec} (expected the seconds a board"
            f" takes to boot after the port opens, 0 to {MAX_BOOT_S:g}, e.g. boot=2)"
        )
    return seconds


def _check_socket_url(port: str, spec: str) -> None:
    """pyserial's own errors for a malformed socket:// URL name its internals."""
    if not port.startswith("socket://"):
        return
    url = urlsplit(port)
    try:
        number = url.port
    except ValueError:
        number = None
    if not url.hostname or not number:
        raise DeviceSpecError(
            f"bad socket URL in serial:{spec} (expected socket://HOST:PORT,"
            f" with a TCP port 1-65535)"
        )


def open_port(spec: PortSpec, name: str) -> tuple[serial.SerialBase, list[str]]:
    """The port opened as `spec` says, and what could not be set (a URL
    handler without a write timeout: rfc2217). A local port on POSIX is
    taken exclusively, so two benches cannot interleave on it. LinkLost,
    naming `name`, for a port that cannot be opened or is in use."""
    notes = []
    try:
        port = serial.serial_for_url(spec.url, do_not_open=True)
        port.baudrate, port.timeout, port.write_timeout = spec.baud, READ_SLICE_S, WRITE_TIMEOUT_S
        port.dtr, port.rts = spec.dtr, spec.rts  # applied as the port opens
        if os.name == "posix" and isinstance(port, serial.Serial):
            port.exclusive = True  # a local port (spy://, hwgrep:// too)
        try:
            port.open()
        except NotImplementedError as exc:  # a setting this handler lacks
            port.write_timeout = None  # the only optional one we ask for
            port.open()
            notes.append(f"no write timeout ({exc}): a write waits until the far end takes it")
    except serial.SerialException as exc:
        if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK) and "exclusive" in str(exc):
            raise LinkLost(
                f"{name}: {spec.url} is in use: another program has it open"
                f" exclusively (another hil bench?); close that one first"
            ) from None
        raise LinkLost(f"{name}: cannot open the port: {exc}") from None
    except (ValueError, OSError, NotImplementedError) as exc:
        raise LinkLost(f"{name}: cannot open the port: {exc}") from None
    return port, notes


def say(text: str) -> None:
    """What the bench waits for, and what it could not set, on stderr."""
    print(text, file=sys.stderr, flush=True)


class SerialDevice(ProtocolDevice):
    notice: Callable[[str], None] = staticmethod(say)  # replaceable: a test, another view

    def __init__(self, spec: str) -> None:
        self.port_spec = parse_serial(spec)
        self.port_name, self.baud = self.port_spec.url, self.port_spec.baud
        self.spec = spec
        super().__init__(None, "serial")

    def open(self):
        name = f"serial:{self.spec}"
        port, notes = open_port(self.port_spec, name)
        for note in notes:
            self.notice(f"{name}: {note}")
        self.link = SerialLink(port, name)
        boot = self.port_spec.boot_s
        if boot:
            self.notice(
                f"{name}: waiting {boot:g} s for the board to boot after the port opened"
                f" (boot={boot:g}), then the hello"
            )
            time.sleep(boot)
            try:
                port.reset_input_buffer()  # what a bootloader printed is no frame of ours
            except (serial.SerialException, OSError) as exc:
                self.link.close()
                raise LinkLost(
                    f"{name}: the port went away while the board booted ({exc})"
                ) from None
        return super().open()

    def hello_hint(self) -> str:
        boot = self.port_spec.boot_s
        if boot:
            return f" The hello began after a {boot:g} s boot delay (boot={boot:g})."
        return (
            f" A board that resets when its port opens (a bootloader takes 1-2 s) needs a"
            f" boot delay: serial:{self.spec}{'&' if '?' in self.spec else '?'}boot=2"
        )


TRANSPORT = register(
    Transport(
        "serial",
        "serial:PORT[@BAUD]",
        "any pyserial URL: /dev/ttyUSB0, COM3, a pty, socket://host:port, rfc2217://host:port;"
        " ?dtr=0&rts=0&boot=2 set the modem lines and a boot delay",
        lambda argument, profile, track: SerialDevice(argument),
        check=check_serial,
        menu=(("serial port", "serial"),),
        placeholder="or type a port: /dev/ttyUSB0[@BAUD][?boot=2], socket://host:port",
        missing="no serial port: pick one from the list or type one (/dev/ttyUSB0, COM3, socket://host:port)",
        lists_ports=True,
    )
)
