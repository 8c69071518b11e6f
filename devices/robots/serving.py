"""A robot that serves its link from a daemon thread of this process (the
emulators and the firmware in the loop, for tests, the TUI and `--device
emulator|firmware`).

One lifecycle, two verbs: `start()` opens the link and serves it on a
thread; `stop()` ends the thread and releases what the robot holds. Both are
safe to call once each, and `stop()` more than once."""

from __future__ import annotations

import threading


class Served:
    """Mixed into a class with open() -> device string, serve() (a loop that
    runs until `stop_event` is set) and release() (free the link and any
    simulated hardware; called once the thread has ended or given up)."""

    thread_name = "hil-robot"
    join_timeout_s = 2.0
    plays_operator = False  # True: it presses the start button itself when asked for an episode

    def __init__(self) -> None:
        self.stop_event = threading.Event()
        self.thread: threading.Thread | None = None

    def start(self) -> str:
        """open() and serve() on a daemon thread; returns the device string."""
        name = self.open()
        self.thread = threading.Thread(target=self.serve, name=self.thread_name, daemon=True)
        self.thread.start()
        return name

    def stop(self) -> None:
        self.stop_event.set()
        if self.thread is not None:
            self.thread.join(timeout=self.join_timeout_s)
        self.release()

    def release(self) -> None:
        """Free the link (and the chip); the default holds nothing."""
