"""`hil flash`: the reference firmware onto the robot's ATmega64 with
Debian's avrdude: the fuses the firmware needs, the Intel hex, then a verify
of each (docs/firmware.md, "Flashing and fuses")."""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

from devices.robots.fil.build import FIRMWARE_DIR, cache_folder
from hil.errors import UsageError
from hil.options.arguments import count, nonempty, positive

PART = "m64"  # avrdude's name for the ATmega64
DEFAULT_PROGRAMMER = "stk500v2"  # AVRISP mkII clones and USB-serial ISP programmers
HEX_PACKAGES = "make gcc-avr avr-libc binutils-avr"
HEX_TOOLS = {"make": "make", "avr-gcc": "gcc-avr", "avr-objcopy": "binutils-avr"}
MAX_BAUD = 10_000_000

# Each fuse byte's bits, bit 7 first, as the ATmega64 datasheet names them
# ("Fuse Bits"); '-' is a bit the chip does not use (it reads 1).
FUSE_BITS = {
    "efuse": ("-", "-", "-", "-", "-", "-", "M103C", "WDTON"),
    "hfuse": ("OCDEN", "JTAGEN", "SPIEN", "CKOPT", "EESAVE", "BOOTSZ1", "BOOTSZ0", "BOOTRST"),
    "lfuse": ("BODLEVEL", "BODEN", "SUT1", "SUT0", "CKSEL3", "CKSEL2", "CKSEL1", "CKSEL0"),
}
# The bits programmed (0) for this firmware; docs/firmware.md gives the reason
# for every bit. Crystal at 16 MHz (CKOPT, CKSEL 1111, SUT 11), brown-out
# reset at 4.0 V, JTAG off (PF4-PF7 are sensors), ATmega103 mode off,
# no watchdog forced on; SPI programming stays on.
PROGRAMMED = {
    "efuse": frozenset(),
    "hfuse": frozenset({"SPIEN", "CKOPT", "BOOTSZ1", "BOOTSZ0"}),
    "lfuse": frozenset({"BODLEVEL", "BODEN"}),
}


def fuse_byte(bits: tuple[str, ...], programmed: frozenset[str]) -> int:
    """The byte avrdude writes: 1 for every bit left unprogrammed."""
    return sum(1 << (7 - i) for i, name in enumerate(bits) if name not in programmed)


FUSES = {memory: fuse_byte(FUSE_BITS[memory], PROGRAMMED[memory]) for memory in FUSE_BITS}


def avrdude_command(
    hex_file: Path,
    port: str,
    programmer: str = DEFAULT_PROGRAMMER,
    baud: int | None = None,
    bitclock: float | None = None,
) -> list[str]:
    """avrdude's argv: write the fuses (the extended byte first: M103C off),
    then the flash (avrdude erases the chip before it), then verify all four.
    -V turns off avrdude's own verify after each write, which the explicit
    verifies replace, so that each memory is read back once."""
    command = ["avrdude", "-p", PART, "-c", programmer, "-P", port]
    if baud is not None:
        command += ["-b", str(baud)]
    if bitclock is not None:
        command += ["-B", f"{bitclock:g}"]
    command.append("-V")
    fuses = [(memory, f"0x{value:02X}") for memory, value in FUSES.items()]
    for op in "wv":
        for memory, value in fuses:
            command += ["-U", f"{memory}:{op}:{value}:m"]
        # the format letter last: avrdude then takes a file name with ':' in it
        command += ["-U", f"flash:{op}:{hex_file}:i"]
    return command


def build_hex() -> Path:
    """make hex into hil's cache (the installed package's folder may not be
    writable); only the AVR toolchain is needed, not simavr."""
    for tool, package in HEX_TOOLS.items():
        if shutil.which(tool) is None:
            raise UsageError(
                f"'{tool}' not found: building the firmware's hex needs Debian's"
                f" {package} (sudo apt-get install {HEX_PACKAGES}); or pass --hex FILE"
            )
    folder = cache_folder() / "hex"
    folder.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(
        ["make", "-s", "-C", str(FIRMWARE_DIR), f"BUILD={folder}", "hex"],
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        output = (done.stderr or done.stdout).strip()
        missing = [line for line in output.splitlines() if "No such file or directory" in line]
        if missing:  # the tools are there: a missing header is avr-libc
            raise UsageError(
                f"building the firmware's hex failed: {missing[0].strip()};"
                f" it needs Debian's avr-libc (sudo apt-get install {HEX_PACKAGES})"
            )
        raise UsageError(f"building the firmware's hex failed:\n{output}")
    return folder / "hil-robot.hex"


def check_hex(path: Path) -> None:
    try:
        with path.open("rb") as f:
            first = f.read(1)
    except FileNotFoundError:
        raise UsageError(
            f"--hex {path}: no such file (make -C devices/firmware hex writes"
            f" devices/firmware/build/hil-robot.hex)"
        ) from None
    except OSError as exc:
        raise UsageError(f"--hex {path}: cannot read it: {exc.strerror}") from None
    if first != b":":
        raise UsageError(
            f"--hex {path}: not an Intel hex file (its first byte is not ':');"
            f" make -C devices/firmware hex writes one"
        )


def check_port(port: str) -> None:
    """A port given as a path must be there; avrdude's other names (usb,
    usb:SERIAL, COM3, net:HOST:PORT) are avrdude's to resolve."""
    if port.startswith(("/", ".")) and not os.path.exists(port):
        raise UsageError(
            f"--port {port}: no such port (is the programmer plugged in? hil ports"
            f" lists serial ports; a USB programmer such as usbasp takes --port usb)"
        )


def flash_command(args) -> int:
    hex_file = Path(args.hex) if args.hex else build_hex()
    check_hex(hex_file)
    # as given: avrdude runs in this folder too
    command = avrdude_command(hex_file, args.port, args.programmer, args.baud, args.bitclock)
    if args.dry_run:
        print(shlex.join(command))
        return 0
    check_port(args.port)
    if shutil.which("avrdude") is None:
        raise UsageError(
            "'avrdude' not found: flashing needs Debian's avrdude (sudo apt-get"
            " install avrdude); --dry-run prints the command without it"
        )
    print(shlex.join(command), file=sys.stderr, flush=True)
    done = subprocess.run(command, check=False)
    if done.returncode != 0:
        print(
            f"hil flash: avrdude failed (exit status {done.returncode}); its messages above say"
            f" why",
            file=sys.stderr,
        )
        return 1
    fuses = ", ".join(f"{memory} 0x{value:02X}" for memory, value in FUSES.items())
    print(f"flashed and verified {hex_file.name} on the ATmega64 ({fuses})")
    return 0


def register(sub) -> None:
    """The `hil flash` subcommand: options, help and run function."""
    p = sub.add_parser(
        "flash",
        help="write the firmware and its fuses to the robot with avrdude",
        description="Build the reference firmware's Intel hex (make -C"
        " devices/firmware hex, into hil's cache) or take --hex, then call"
        " avrdude for the ATmega64 (part m64): write the fuses the firmware needs"
        f" (efuse 0x{FUSES['efuse']:02X}, hfuse 0x{FUSES['hfuse']:02X}, lfuse"
        f" 0x{FUSES['lfuse']:02X}: 16 MHz crystal, JTAG off, ATmega103 mode off,"
        " brown-out at 4.0 V; docs/firmware.md), write the flash, and verify"
        " each. Needs Debian's avrdude, and gcc-avr, avr-libc and binutils-avr to"
        " build the hex.",
    )
    p.add_argument(
        "--port",
        required=True,
        type=nonempty("a port"),
        help="the programmer's port, as avrdude's -P takes it: /dev/ttyACM0,"
        " /dev/ttyUSB0, usb (usbasp, avrisp2)",
    )
    p.add_argument(
        "--programmer",
        default=DEFAULT_PROGRAMMER,
        type=nonempty("a programmer"),
        metavar="PROG",
        help="avrdude's programmer id (avrdude -c '?' lists them): stk500v2,"
        " avrisp2, usbasp, stk500v1 for an Arduino as ISP, ... (default:"
        f" {DEFAULT_PROGRAMMER})",
    )
    p.add_argument(
        "--hex",
        metavar="FILE",
        help="flash this Intel hex instead of building the firmware's (e.g."
        " build/hil-robot-policy.hex from make POLICY=policy.h hex)",
    )
    p.add_argument(
        "--baud",
        type=count(MAX_BAUD),
        metavar="N",
        help="the serial programmer's baud rate, avrdude's -b (19200 for an"
        " Arduino as ISP; default: avrdude's for the programmer)",
    )
    p.add_argument(
        "--bitclock",
        type=positive,
        metavar="US",
        help="the ISP clock period in microseconds, avrdude's -B: a new chip runs on"
        " its 1 MHz internal oscillator until its fuses are written, and needs"
        " an ISP clock under 250 kHz (e.g. 8)",
    )
    p.add_argument(
        "--dry-run", action="store_true", help="print the avrdude command line and do not run it"
    )
    p.epilog = "example:\n  hil flash --port /dev/ttyACM0 --dry-run"
    p.set_defaults(run=flash_command)
