"""Building the firmware and the harness with the Makefile in
devices/firmware/, into a cache folder keyed by the build's options."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

FIRMWARE_DIR = Path(__file__).resolve().parents[2] / "firmware"
NEEDS = "Debian's gcc-avr, avr-libc, libsimavr-dev and libelf-dev"


class BuildError(RuntimeError):
    """The firmware or the harness did not build."""


@dataclass(frozen=True)
class Build:
    elf: Path  # the firmware
    library: Path  # the simavr harness
    folder: Path


def cache_folder() -> Path:
    base = os.environ.get("HIL_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "hil"
    )
    return Path(base) / "firmware"


def build(policy: Path | None = None, pwm_top: int | None = None) -> Build:
    """Build (or reuse) the firmware, with a stand-alone policy header if given."""
    for tool in ("make", "avr-gcc", "gcc"):
        if shutil.which(tool) is None:
            raise BuildError(f"'{tool}' not found: building the firmware needs {NEEDS}")
    policy_text = Path(policy).read_bytes() if policy is not None else b""
    key = hashlib.sha256(repr(pwm_top).encode() + b"\0" + policy_text).hexdigest()[:12]
    folder = cache_folder() / key
    folder.mkdir(parents=True, exist_ok=True)
    args = ["make", "-s", "-C", str(FIRMWARE_DIR), f"BUILD={folder}"]
    if policy is not None:
        header = folder / "policy.h"
        if not header.exists() or header.read_bytes() != policy_text:
            header.write_bytes(policy_text)
        args.append(f"POLICY={header}")
    if pwm_top is not None:
        args.append(f"DEFS=-DPWM_TOP={int(pwm_top)}")
    done = subprocess.run(args, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        output = (done.stderr or done.stdout).strip()
        # the tools were found above, so only a missing header or library
        # (avr-libc, simavr, libelf) points at the packages
        missing = "No such file or directory" in output or "cannot find -l" in output
        hint = f" (it needs {NEEDS})" if missing else ""
        raise BuildError(f"building the firmware failed{hint}:\n{output}")
    elf = folder / ("hil-robot-policy.elf" if policy is not None else "hil-robot.elf")
    return Build(elf, folder / "libhilfil.so", folder)


def memory_use(elf: Path) -> dict:
    """Flash and RAM in bytes, from avr-size's section sizes."""
    done = subprocess.run(["avr-size", "-A", str(elf)], capture_output=True, text=True, check=True)
    sizes = {}
    for line in done.stdout.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
            sizes[parts[0]] = int(parts[1])
    flash = sizes.get(".text", 0) + sizes.get(".data", 0)
    ram = sizes.get(".data", 0) + sizes.get(".bss", 0) + sizes.get(".noinit", 0)
    return {"flash_bytes": flash, "ram_bytes": ram, "flash_of": 65536, "ram_of": 4096}
