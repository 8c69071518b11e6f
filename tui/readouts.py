"""One-line readouts of the bench's state: the link's counters, the
recording (the device's own line is tui/device_status.py). Pure functions
of their inputs (tested alone); colours are theme variables, so they follow
the Textual theme."""

from __future__ import annotations

import time
from collections import deque
from pathlib import Path

from hil.run_log import damaged_frames


def escape(text: str) -> str:
    """Text shown as it is, not read as markup (device messages hold brackets)."""
    return text.replace("[", r"\[")


def link_lines(summary: dict | None, rate_hz: float | None) -> str:
    """The link's counters (since connecting) and the loop's rate and round trip."""
    rate = f"{rate_hz:5.0f} Hz" if rate_hz is not None else "    - Hz"
    if summary is None:
        return f"link  in-process, no wire\nloop {rate}"
    rtt = (
        "rtt -"
        if summary.get("rtt_p50_ms") is None
        else f"rtt {summary['rtt_p50_ms']:.2f}/{summary['rtt_p99_ms']:.2f} ms p50/p99"
    )
    damaged = damaged_frames(summary)
    crc_note = f" ({damaged} damaged)" if damaged != summary["crc_errors"] else ""
    return (
        f"crc {summary['crc_errors']}{crc_note}  gaps {summary['gaps']}"
        f"  dups {summary['duplicates']}  resent {summary['resends']}"
        f"  watchdog {summary.get('watchdog_trips', 0)}\nloop {rate}  {rtt}"
    )


def recording_line(
    path: Path | None, size_bytes: int | None, messages: int, recording: bool
) -> str:
    """The log's name, its size and the messages written so far."""
    if path is None:
        return "not recording"
    size = "-" if size_bytes is None else f"{size_bytes / 1024:,.0f} KiB"
    verb = "recording" if recording else "log"
    return f"{verb} {escape(path.name)}  {size}  {messages:,} msgs"


class RateMeter:
    """Frames per second over the last `window_s`, from a growing frame count."""

    def __init__(self, window_s: float = 1.0, clock=time.monotonic) -> None:
        self.window_s, self.clock = window_s, clock
        self.samples: deque[tuple[float, int]] = deque()

    def update(self, count: int) -> float | None:
        now = self.clock()
        self.samples.append((now, count))
        while len(self.samples) > 2 and now - self.samples[1][0] >= self.window_s:
            self.samples.popleft()
        t0, c0 = self.samples[0]
        if now - t0 <= 0:
            return None
        return (count - c0) / (now - t0)


class Pacer:
    """True at most once every `every_s`: what a run's worker shows of its
    frames (thousands a second at full speed) is one in a tenth of a second."""

    def __init__(self, every_s: float = 0.1, clock=time.monotonic) -> None:
        self.every_s, self.clock = every_s, clock
        self.at = -float("inf")

    def due(self) -> bool:
        now = self.clock()
        if now - self.at < self.every_s:
            return False
        self.at = now
        return True
