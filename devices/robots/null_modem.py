"""Two ptys joined like a null-modem cable: bytes written to one's slave are
read from the other's (what `socat pty,raw pty,raw` does, in a thread). Both
ends are real ttys, so a program that only opens ports by name, such as
python-can's `serial` interface, can sit on each end: `hil emulate
--transport can:serial:pty` puts the robot on one and prints the other."""

from __future__ import annotations

import os
import select
import threading

from devices.robots.pty_pair import close_quietly, open_raw_pty


class NullModem:
    def __init__(self) -> None:
        self.ends = (open_raw_pty(), open_raw_pty())  # (master, slave, path) each
        self.stop_event = threading.Event()
        self.thread = threading.Thread(target=self._relay, name="hil-null-modem", daemon=True)
        self.thread.start()

    @property
    def paths(self) -> tuple[str, str]:
        return self.ends[0][2], self.ends[1][2]

    def _relay(self) -> None:
        (a, _, _), (b, _, _) = self.ends
        other = {a: b, b: a}
        while not self.stop_event.is_set():
            for fd in select.select(list(other), [], [], 0.05)[0]:
                try:
                    data = os.read(fd, 4096)
                    os.write(other[fd], data)
                except (BlockingIOError, InterruptedError):
                    pass  # what a full tty cannot take is lost, as on a UART
                except OSError:  # closed under us: the modem is being put away
                    return

    def close(self) -> None:
        self.stop_event.set()
        self.thread.join(timeout=2.0)
        for master, slave, _ in self.ends:
            close_quietly(master, slave)
