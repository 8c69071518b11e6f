"""`hil flash`: the avrdude command it builds, its fuse bytes against the
datasheet's bit layout and docs/firmware.md, its errors, and real avrdude
runs: against an STK500 v1 programmer with an ATmega64 behind it on a pty
(tests/stk500v1_programmer.py), and against avrdude's own dryrun programmer
where this avrdude has one (7.2 and newer)."""

import os
import re
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import REQUIRE_FIRMWARE  # tests/ is on sys.path under pytest
from stk500v1_programmer import Atmega64, Stk500v1Programmer, intel_hex_image

from hil.cli import main
from hil.commands.flash import FUSE_BITS, FUSES, PROGRAMMED, avrdude_command, fuse_byte

REPO = Path(__file__).resolve().parents[1]
FIRMWARE_DOC = REPO / "docs" / "firmware.md"
EMPTY_HEX = ":00000001FF\n"


def need_avrdude() -> None:
    """Skip without avrdude, saying what to install; fail instead under
    HIL_REQUIRE_FIRMWARE=1, as the firmware tests do (tests/conftest.py)."""
    if shutil.which("avrdude") is not None:
        return
    reason = "hil flash test: needs Debian's avrdude (sudo apt-get install avrdude)"
    if os.environ.get(REQUIRE_FIRMWARE) == "1":
        pytest.fail(f"{REQUIRE_FIRMWARE}=1 and the {reason}", pytrace=False)
    pytest.skip(reason)


def hil(*argv: str) -> int:
    """hil's exit status; argparse's own errors exit from inside main."""
    try:
        return main(list(argv))
    except SystemExit as exc:
        return exc.code


@pytest.fixture
def hex_file(tmp_path) -> Path:
    path = tmp_path / "robot.hex"
    path.write_text(EMPTY_HEX)
    return path


def test_the_avrdude_command_writes_the_fuses_and_the_flash_then_verifies_each():
    hex_path = Path("/tmp/robot.hex")
    assert avrdude_command(hex_path, "/dev/ttyACM0") == [
        "avrdude",
        "-p",
        "m64",
        "-c",
        "stk500v2",
        "-P",
        "/dev/ttyACM0",
        "-V",
        "-U",
        "efuse:w:0xFF:m",
        "-U",
        "hfuse:w:0xC9:m",
        "-U",
        "lfuse:w:0x3F:m",
        "-U",
        "flash:w:/tmp/robot.hex:i",
        "-U",
        "efuse:v:0xFF:m",
        "-U",
        "hfuse:v:0xC9:m",
        "-U",
        "lfuse:v:0x3F:m",
        "-U",
        "flash:v:/tmp/robot.hex:i",
    ]
    assert avrdude_command(hex_path, "/dev/ttyUSB1", "stk500v1", baud=19200, bitclock=8.0)[:13] == [
        "avrdude",
        "-p",
        "m64",
        "-c",
        "stk500v1",
        "-P",
        "/dev/ttyUSB1",
        "-b",
        "19200",
        "-B",
        "8",
        "-V",
        "-U",
    ]
    assert avrdude_command(hex_path, "usb", "usbasp", bitclock=0.5)[6:10] == [
        "usb",
        "-B",
        "0.5",
        "-V",
    ]


def test_the_fuse_bytes_follow_from_the_bits_programmed():
    assert FUSES == {"efuse": 0xFF, "hfuse": 0xC9, "lfuse": 0x3F}
    # the bit layout, checked on the datasheet's factory bytes: efuse 0xFD
    # (M103C programmed), hfuse 0x99 (JTAGEN, SPIEN, BOOTSZ1..0), lfuse 0xE1
    # (SUT0, CKSEL3..1: the 1 MHz internal oscillator)
    factory = {
        "efuse": {"M103C"},
        "hfuse": {"JTAGEN", "SPIEN", "BOOTSZ1", "BOOTSZ0"},
        "lfuse": {"SUT0", "CKSEL3", "CKSEL2", "CKSEL1"},
    }
    assert {m: fuse_byte(FUSE_BITS[m], frozenset(bits)) for m, bits in factory.items()} == {
        "efuse": 0xFD,
        "hfuse": 0x99,
        "lfuse": 0xE1,
    }


def test_docs_firmware_md_gives_every_fuse_bit_as_the_code_writes_it():
    text = FIRMWARE_DOC.read_text()
    rows = re.findall(r"^\| (efuse|hfuse|lfuse) \| (\d) \| (\S+) \| ([01]) ", text, re.MULTILINE)
    documented = {(memory, int(bit)): (name, int(value)) for memory, bit, name, value in rows}
    expected = {
        (memory, 7 - i): (name, int(name not in PROGRAMMED[memory]))
        for memory, bits in FUSE_BITS.items()
        for i, name in enumerate(bits)
        if name != "-"
    }
    assert documented == expected
    for memory, value in FUSES.items():
        assert f"{memory} 0x{value:02X}" in text


def test_dry_run_prints_the_command_and_runs_nothing(hex_file, capsys, monkeypatch):
    monkeypatch.setenv("PATH", "")  # no avrdude, no port: neither is needed
    assert (
        main(
            [
                "flash",
                "--port",
                "/dev/ttyACM9",
                "--hex",
                str(hex_file),
                "--baud",
                "115200",
                "--dry-run",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert out == shlex.join(avrdude_command(hex_file, "/dev/ttyACM9", baud=115200)) + "\n"
    assert out.startswith("avrdude -p m64 -c stk500v2 -P /dev/ttyACM9 -b 115200 -V -U efuse:w:")
    assert shlex.split(out)[-1] == f"flash:v:{hex_file}:i"


@pytest.mark.parametrize(
    "options, message",
    [
        (
            ["--hex", "missing.hex"],
            "--hex missing.hex: no such file (make -C devices/firmware hex"
            " writes devices/firmware/build/hil-robot.hex)",
        ),
        (
            ["--hex", "notes.txt"],
            "--hex notes.txt: not an Intel hex file (its first byte is not ':')",
        ),
        (
            ["--hex", "robot.hex", "--port", "/dev/ttyACM9"],
            "--port /dev/ttyACM9: no such port (is the programmer plugged in?",
        ),
        (
            ["--hex", "robot.hex", "--port", "port-file"],
            "'avrdude' not found: flashing needs Debian's avrdude (sudo apt-get install avrdude)",
        ),
        (["--baud", "0"], "argument --baud: expected at least 1, got 0"),
    ],
)
def test_bad_input_is_one_line(options, message, tmp_path, capsys, monkeypatch):
    (tmp_path / "robot.hex").write_text(EMPTY_HEX)
    (tmp_path / "notes.txt").write_text("notes\n")
    (tmp_path / "port-file").write_text("")
    monkeypatch.setenv("PATH", str(tmp_path / "bin"))  # no avrdude here
    if "--port" not in options:
        options = ["--port", "port-file", *options]
    assert hil("flash", *options) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


def test_without_the_avr_toolchain_the_build_names_its_package(tmp_path, capsys, monkeypatch):
    folder = tmp_path / "bin"
    folder.mkdir()
    if shutil.which("make"):
        (folder / "make").symlink_to(shutil.which("make"))
    monkeypatch.setenv("PATH", str(folder))
    assert main(["flash", "--port", "/dev/ttyACM0", "--dry-run"]) == 2
    err = capsys.readouterr().err
    missing = "'make' not found" if shutil.which("make") is None else "'avr-gcc' not found"
    assert err.startswith(
        f"hil flash: error: {missing}: building the firmware's hex needs Debian's "
    )
    assert "(sudo apt-get install make gcc-avr avr-libc binutils-avr); or pass --hex FILE" in err
    assert err.count("\n") == 1


@pytest.mark.firmware
def test_flashing_through_avrdude_leaves_the_firmware_and_the_fuses_on_the_chip(capfd):
    need_avrdude()
    chip = Atmega64(bytes(range(256)) * 256)  # an old program everywhere
    with Stk500v1Programmer(chip) as programmer:
        assert (
            main(
                ["flash", "--port", programmer.port, "--programmer", "stk500v1", "--baud", "19200"]
            )
            == 0
        )
    out, err = capfd.readouterr()
    command = shlex.split(err.splitlines()[0])
    hex_path = Path(command[-1].removeprefix("flash:v:").removesuffix(":i"))
    assert command[:9] == [
        "avrdude",
        "-p",
        "m64",
        "-c",
        "stk500v1",
        "-P",
        programmer.port,
        "-b",
        "19200",
    ]
    image = intel_hex_image(hex_path.read_text())
    assert 3000 < len(image) < 16384  # the firmware, as docs/firmware.md sizes it
    assert chip.erased == 1 and programmer.pages_read > 0
    assert bytes(chip.flash[a] for a in sorted(image)) == bytes(image[a] for a in sorted(image))
    assert all(chip.flash[a] == 0xFF for a in range(len(chip.flash)) if a not in image)
    assert chip.fuses == {"lfuse": 0x3F, "hfuse": 0xC9, "efuse": 0xFF}
    assert f"{len(image)} bytes of flash verified" in err
    assert out == (
        "flashed and verified hil-robot.hex on the ATmega64 (efuse 0xFF, hfuse 0xC9, lfuse 0x3F)\n"
    )


@pytest.mark.firmware
def test_a_flash_that_does_not_read_back_fails_the_verify(capfd):
    need_avrdude()
    chip = Atmega64()
    chip.stuck_bit = (0x10, 0)  # a worn cell: bit 0 of byte 0x10 stays 1
    with Stk500v1Programmer(chip) as programmer:
        assert main(["flash", "--port", programmer.port, "--programmer", "stk500v1"]) == 1
    out, err = capfd.readouterr()
    assert out == ""
    assert "verification mismatch" in err or "verification error" in err, err
    assert err.rstrip().endswith(
        "hil flash: avrdude failed (exit status 1); its messages above say why"
    )


def _has_dryrun() -> bool:
    listed = subprocess.run(["avrdude", "-c", "?"], capture_output=True, text=True, check=False)
    return re.search(r"^\s*dryrun\s", listed.stdout + listed.stderr, re.MULTILINE) is not None


@pytest.mark.firmware
def test_avrdudes_dryrun_programmer_takes_the_whole_command(capfd):
    need_avrdude()
    if not _has_dryrun():
        version = subprocess.run(["avrdude", "-?"], capture_output=True, text=True).stderr
        found = re.search(r"avrdude version (\S+?),", version)
        pytest.skip(
            f"this avrdude ({found.group(1) if found else 'unknown version'}) has no"
            f" dryrun programmer (avrdude 7.2 and newer have one); the STK500 test above"
            f" runs avrdude for real instead"
        )
    assert main(["flash", "--port", "usb", "--programmer", "dryrun"]) == 0
    err = capfd.readouterr().err
    for memory, value in FUSES.items():
        assert f"verifying {memory} memory against 0x{value:02X}" in err
    assert re.search(r"\d+ bytes of flash verified", err)
