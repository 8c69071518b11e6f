"""Opening a real port: exclusively (two benches on one port would interleave
their frames), at the baud rate asked, with the modem lines the device string
sets, after the boot delay a board that resets on opening needs."""

import fcntl
import os
import termios

import pytest
import serial
from cli_output import error_lines

from devices.device import LinkLost
from devices.robots.emulator import Emulator
from devices.robots.endpoint import RobotEndpoint
from devices.transports.serial import SerialDevice
from devices.world.sim_device import SimDevice
from devices.world.tracks import resolve_track
from hil.cli import main

TRACK = resolve_track("paper-train")


@pytest.fixture
def pty_robot(profile):
    emu = Emulator(RobotEndpoint(SimDevice(profile, TRACK)), "pty")
    emu.wire = emu.start().removeprefix("serial:")
    yield emu
    emu.stop()


def test_a_second_bench_on_the_same_port_is_refused_naming_it(pty_robot, capsys):
    first = SerialDevice(pty_robot.wire + "@57600")
    first.open()
    try:
        assert termios.tcgetattr(first.link.fd)[4:6] == [termios.B57600, termios.B57600]
        # the lock is the kernel's: any other program that asks for it is refused too
        fd = os.open(pty_robot.wire, os.O_RDWR | os.O_NOCTTY)
        try:
            with pytest.raises(BlockingIOError):
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        finally:
            os.close(fd)
        assert main(["eval", "--device", f"serial:{pty_robot.wire}@57600", "--no-log"]) == 1
        err = capsys.readouterr().err
        assert (
            f"serial:{pty_robot.wire}@57600: {pty_robot.wire} is in use: another program has"
            f" it open exclusively (another hil bench?); close that one first"
        ) in err
        assert len(error_lines(err)) == 1
    finally:
        first.close()
    again = SerialDevice(pty_robot.wire)  # closed: free again
    assert again.open().kind == "serial"
    again.close()


def test_the_boot_delay_waits_says_so_and_drops_what_the_bootloader_sent(pty_robot):
    dev = SerialDevice(pty_robot.wire + "?boot=0.2")
    said = []

    def notice(text):
        said.append(text)
        os.write(pty_robot.fd, b"\x13\x37bootloader v1\x00")  # a bootloader's banner, mid-boot

    dev.notice = notice
    info = dev.open()
    try:
        assert said == [
            f"serial:{pty_robot.wire}?boot=0.2: waiting 0.2 s for the board to boot after"
            f" the port opened (boot=0.2), then the hello"
        ]
        assert info.kind == "serial" and dev.link.stats.errors == 0  # the banner was dropped
    finally:
        dev.close()


def test_without_the_delay_a_bootloaders_banner_is_a_damaged_frame(pty_robot, monkeypatch):
    """The control for the test above: the same banner, with no boot delay
    to drop it, reaches the deframer."""
    real_open = serial.Serial.open

    def open_then_banner(port):
        real_open(port)  # which empties the port
        os.write(pty_robot.fd, b"\x13\x37bootloader v1\x00")

    monkeypatch.setattr(serial.Serial, "open", open_then_banner)
    dev = SerialDevice(pty_robot.wire)
    dev.open()
    try:
        assert dev.link.stats.errors == 1
    finally:
        dev.close()


def test_a_hello_unanswered_after_the_boot_delay_says_it_waited(capsys):
    dev = SerialDevice("loop://?boot=0.1&rts=0")
    dev.notice = lambda text: None
    with pytest.raises(LinkLost) as info:
        dev.open()
    dev.close()
    assert str(info.value).endswith(
        "at this baud rate? The hello began after a 0.1 s boot delay (boot=0.1)."
    )


@pytest.mark.parametrize(
    "spec, message",
    [
        (
            "serial:/dev/ttyUSB0?dtr=yes",
            "bad dtr='yes' in serial:/dev/ttyUSB0?dtr=yes (expected dtr=1,"
            " the line asserted, or dtr=0)",
        ),
        (
            "serial:/dev/ttyUSB0@9600?boot=90",
            "bad boot='90' in serial:/dev/ttyUSB0@9600?boot=90 (expected"
            " the seconds a board takes to boot after the port opens,"
            " 0 to 30, e.g. boot=2)",
        ),
        (
            "serial:/dev/ttyUSB0?speed=9600",
            "unknown option 'speed' in serial:/dev/ttyUSB0?speed=9600 (a"
            " port takes dtr=0|1, rts=0|1 and boot=SECONDS)",
        ),
        (
            "serial:/dev/ttyUSB0@fast?boot=2",
            "bad baud rate 'fast' in serial:/dev/ttyUSB0@fast?boot=2",
        ),
    ],
)
def test_bad_options_are_refused_as_the_command_line_is_read(capsys, spec, message):
    with pytest.raises(SystemExit) as exit_info:
        main(["eval", "--device", spec])
    assert exit_info.value.code == 2
    assert f"argument --device: {message}" in capsys.readouterr().err
