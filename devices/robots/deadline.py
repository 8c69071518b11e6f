"""Waiting for input until a deadline, late by microseconds, not by a wake-up.

A process woken from select() runs typically 50-100 us after its timeout or
its bytes (on a loaded or virtual machine, much later now and then), and then
slowly, its caches cold. Both ends of a link wait this way:
- for a deadline (the emulator's robot clock, a paced line's byte times):
  sleep until SPIN_S before it and poll for the rest;
- for an answer (`Anticipation`): poll from SPIN_S before the earliest an
  answer has come after a send lately, for at most SPIN_MAX_S, so a lost
  answer does not burn a core until its timeout. A microcontroller's UART
  interrupt has no wake-up to hide; the emulator so stands for one.
"""

from __future__ import annotations

import select
import time
from collections import deque

SPIN_S = 200e-6
SPIN_MAX_S = 1e-3


class Anticipation:
    """When the answer to the latest send is likely: the shortest gap from a
    send to the first bytes after it, over the last few."""

    def __init__(self, keep: int = 16) -> None:
        self._sent_at: float | None = None
        self._gaps: deque[float] = deque(maxlen=keep)

    def sent(self, now: float) -> None:
        self._sent_at = now

    def arrived(self, now: float) -> None:
        if self._sent_at is not None:
            self._gaps.append(now - self._sent_at)
            self._sent_at = None

    def expected(self) -> float | None:
        if self._sent_at is None or not self._gaps:
            return None
        return self._sent_at + min(self._gaps)


def wait_readable(
    handle, deadline: float, spin_s: float = SPIN_S, expected: float | None = None
) -> bool:
    """True as soon as `handle` (a file descriptor or socket) is readable,
    False once time.monotonic() reaches `deadline`. Checks at least once.
    Polls the last `spin_s` before the deadline, and from `spin_s` before
    `expected` (when input is likely) for at most SPIN_MAX_S."""
    if expected is not None and expected < deadline:
        start = expected - SPIN_S
        if _sleep_then_poll(
            handle, start, min(deadline, max(start, time.monotonic()) + SPIN_MAX_S)
        ):
            return True
    return _sleep_then_poll(handle, deadline - spin_s, deadline)


def _sleep_then_poll(handle, poll_from: float, until: float) -> bool:
    left = poll_from - time.monotonic()
    if left > 0 and select.select([handle], [], [], left)[0]:
        return True
    while True:
        if select.select([handle], [], [], 0)[0]:
            return True
        if time.monotonic() >= until:
            return False
