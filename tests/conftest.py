import functools
import math
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

from devices.world.profiles import default_profile
from devices.world.tracks.geometry import Pose, Segment, Track


@pytest.fixture(scope="session")
def profile():
    return default_profile()


def straight_track(length: float = 2.0, closed: bool = False) -> Track:
    return Track(
        "straight",
        "",
        (Segment("straight", length),),
        Pose(0.0, 0.0, 0.0),
        closed,
        time_limit_s=20.0,
    )


def oval_track() -> Track:
    """1 m straights joined by half circles of 0.4 m: a closed loop of 4 segments."""
    arc = Segment("arc", 0.4 * math.pi, 0.4, math.pi)
    return Track(
        "oval",
        "",
        (Segment("straight", 1.0), arc, Segment("straight", 1.0), arc),
        Pose(0.0, 0.0, 0.0),
        True,
        time_limit_s=30.0,
    )


@pytest.fixture
def write(tmp_path: Path):
    def _write(name: str, text: str) -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    return _write


@pytest.fixture(autouse=True)
def _run_in_a_scratch_folder(tmp_path, monkeypatch):
    """Commands record logs into ./runs by default: keep them out of the repo.
    And read no user's config file (hil/user_config.py): the defaults are the
    built-in ones unless a test writes a config of its own."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("HIL_CONFIG", raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg-config"))


def eventually(condition, timeout_s: float = 30.0, every_s: float = 0.02) -> bool:
    """Poll until `condition()` is true. The deadline is generous on purpose: a
    test asserts on the state reached, never on how fast a loaded machine got there."""
    import time

    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(every_s)
    return True


# -- the firmware-in-the-loop tests (marker `firmware`) ----------------------
# They build devices/firmware/ with avr-gcc and its simavr harness with gcc,
# so they need system packages that pip cannot install. Without them the
# tests are skipped with this line; HIL_REQUIRE_FIRMWARE=1 (.ci/run, which
# installs them) makes that a failure, so CI never passes by skipping them.
FIRMWARE_PACKAGES = "make gcc gcc-avr avr-libc binutils-avr simavr libsimavr-dev libelf-dev"
REQUIRE_FIRMWARE = "HIL_REQUIRE_FIRMWARE"
# the programs the build and the tests run, and the package of each
FIRMWARE_TOOLS = {
    "make": "make",
    "gcc": "gcc",
    "avr-gcc": "gcc-avr",
    "avr-size": "binutils-avr",
    "avr-nm": "binutils-avr",
}
# the harness's headers and libraries, found with the Makefile's own flags
HARNESS_FLAGS = ["-I/usr/include/simavr"], ["-lsimavr", "-lelf"]
HARNESS_PIECES = (
    ("sim_avr.h", "simavr's headers (libsimavr-dev)"),
    ("-lsimavr", "libsimavr (libsimavr-dev)"),
    ("-lelf", "libelf (libelf-dev)"),
)


def _compiles(command: list[str], source: str) -> str:
    """'' if `command` compiles `source` from stdin, else its error output."""
    done = subprocess.run(command, input=source, capture_output=True, text=True, check=False)
    return "" if done.returncode == 0 else done.stderr + done.stdout


@functools.cache
def firmware_toolchain_missing() -> list[str]:
    """What the firmware tests need and this machine lacks, as found through
    PATH and the compilers themselves (so a PATH without the AVR tools hides
    them, whatever /usr/include holds)."""
    missing = [
        f"{tool} ({package})"
        for tool, package in FIRMWARE_TOOLS.items()
        if shutil.which(tool) is None
    ]
    if shutil.which("avr-gcc") is not None:
        error = _compiles(
            ["avr-gcc", "-mmcu=atmega64", "-E", "-x", "c", "-o", os.devnull, "-"],
            "#include <avr/io.h>\n",
        )
        if error:
            missing.append("avr/io.h (avr-libc)")
    if shutil.which("gcc") is not None:
        includes, libraries = HARNESS_FLAGS
        with tempfile.TemporaryDirectory() as folder:
            error = _compiles(
                ["gcc", *includes, "-x", "c", "-", "-o", f"{folder}/probe", *libraries],
                "#include <sim_avr.h>\nint main(void) { return 0; }\n",
            )
        missing += [what for needle, what in HARNESS_PIECES if error and needle in error]
        if error and not any(needle in error for needle, _ in HARNESS_PIECES):
            missing.append(f"a working gcc for the simavr harness ({error.strip()[:200]})")
    return missing


def firmware_skip_reason(missing: list[str]) -> str:
    return (
        f"firmware-in-the-loop test: needs the AVR toolchain and simavr, missing"
        f" {', '.join(missing)}; install them with `sudo apt-get install {FIRMWARE_PACKAGES}`"
        f" (Debian/Ubuntu; docs/firmware.md)"
    )


def pytest_runtest_setup(item):
    if item.get_closest_marker("firmware") is None:
        return
    missing = firmware_toolchain_missing()
    if not missing:
        return
    if os.environ.get(REQUIRE_FIRMWARE) == "1":
        pytest.fail(f"{REQUIRE_FIRMWARE}=1 and the {firmware_skip_reason(missing)}", pytrace=False)
    pytest.skip(firmware_skip_reason(missing))
