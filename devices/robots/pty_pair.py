"""A pty pair for a robot on this machine (the emulator, the firmware in the
loop): the bench opens the slave side with pyserial exactly as it opens a
USB serial adapter, the robot keeps the master side."""

from __future__ import annotations

import os


def open_raw_pty() -> tuple[int, int, str]:
    """(master fd, slave fd, slave path), raw, the master non-blocking.

    The robot keeps its own handle on the slave too, so a bench can close the
    port and open it again without the master seeing a hang-up."""
    import tty  # POSIX only: imported here so that hil loads on Windows

    master, slave = os.openpty()
    tty.setraw(slave)  # no echo, no line discipline: bytes as they are
    os.set_blocking(master, False)
    return master, slave, os.ttyname(slave)


def close_quietly(*fds: int | None) -> None:
    for fd in fds:
        if fd is not None:
            try:
                os.close(fd)
            except OSError:
                pass
