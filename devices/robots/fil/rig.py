"""The firmware on its simulated chip, in its simulated world: the events
that couple the two (the operator's button, a world step every Ts) and the
firmware's timing, measured in cycles.

The world steps on a grid of Ts anchored at the firmware's first sample of
an episode (the rising edge of its SAMPLE test pin: the one whose frame says
sample 0, or with no host the first after the operator's press), half a
period after each sample. A command that reaches the chip within Ts/2 of the sample it
answers therefore drives the whole step, the zero-order hold of the Python
simulator, which is what makes scores comparable with `--device sim`.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from devices.protocol import messages as m
from devices.protocol.framing import Deframer, LinkStats
from devices.robots.fil import board
from devices.robots.fil.build import Build
from devices.robots.fil.harness import SIMAVR_BYTE_CYCLES, Harness, quiet_stdout
from devices.robots.fil.world import World

SAMPLE_PIN = 0  # watched-pin id of the SAMPLE test point
OPERATOR_DELAY_S = 0.02  # from "start" to the finger on the button
PRESS_S = 0.03  # how long the button is held (the firmware debounces 10 ms)
BOOT_S = 0.001  # the firmware sets up its UART in its first microseconds


@dataclass
class FirmwareTiming:
    """Per sample: taken -> frame queued (the firmware's own work) and taken
    -> last bit of its frame on the wire (a byte after the last byte went into
    the UART); per Ts: the share of cycles the CPU was awake."""

    to_queued: list[int] = field(default_factory=list)
    to_sent: list[int] = field(default_factory=list)
    busy: list[float] = field(default_factory=list)
    last_sample: int | None = None
    window: tuple[int, int] | None = None  # (cycle, sleep cycles) at the last step

    def summary(self, frequency: int) -> dict:
        us = lambda c: round(c * 1e6 / frequency, 1)
        out: dict = {"samples": len(self.to_queued)}
        if self.to_queued:
            out.update(
                sample_to_queued_us_max=us(max(self.to_queued)),
                sample_to_queued_us_p50=us(int(np.median(self.to_queued))),
            )
        if self.to_sent:
            out.update(
                sample_to_sent_us_max=us(max(self.to_sent)),
                sample_to_sent_us_p50=us(int(np.median(self.to_sent))),
            )
        if self.busy:
            out.update(
                cpu_busy_max=round(max(self.busy), 4),
                cpu_busy_p50=round(float(np.median(self.busy)), 4),
            )
        return out


class Rig:
    def __init__(self, build: Build, profile, track, model: str | None = None) -> None:
        self.elf = build.elf
        self.h = Harness(build.library, build.elf)
        with quiet_stdout():  # simavr prints the UART's settings when set
            self.h.run(self.h.cycles(BOOT_S))
        self.world = World(self.h, profile, track, model)
        self.h.watch_pin(board.SAMPLE_PORT, board.SAMPLE_BIT, SAMPLE_PIN)
        self.ts_cycles = self.h.cycles(profile.ts_s)
        self.press_at: int | None = None
        self.release_at: int | None = None
        self.next_step: int | None = None
        self.anchoring: str | None = None  # "frame", "press", or None once anchored
        self.pressed_at: int | None = None
        self.timing = FirmwareTiming()
        self.sent = Deframer(LinkStats())  # what the firmware sent, as the bench will read it
        self.unsent: deque[int] = deque(maxlen=16)  # cycles of samples whose frame is not out yet
        self.on_step = None  # on_step(frame, duties) after every world step

    def close(self) -> None:
        self.h.close()

    # -- what the operator does ----------------------------------------------------
    def start(self, reverse: bool, seed: int, host: bool = True) -> None:
        """Place the robot and press start. With a host the world's clock
        starts at the sample the firmware's frame calls sample 0; without one
        (stand-alone) at the first sample after the press."""
        self.world.place(reverse, seed)
        self.next_step = None
        self.anchoring = "frame" if host else "press"
        self.press_once()

    def press_once(self) -> None:
        """A press with no new placement (stand-alone: start or stop the run).
        A finger still on the button lets go first, so the firmware sees a
        fresh press."""
        if self.world.button:
            self.world.press(False)
            self.release_at = None
        self.press_at = self.h.cycle + self.h.cycles(OPERATOR_DELAY_S)
        self.pressed_at = None

    def halt(self) -> None:
        """The episode is over: the world stops stepping."""
        self.next_step = None
        self.anchoring = None

    # -- running ---------------------------------------------------------------------
    def advance(self, until: int, stop_at_frame: bool = False) -> bool:
        """Run to `until` or the next event, whichever is first; handle what is
        due. True if the core stopped early because a frame ended."""
        events = [c for c in (self.press_at, self.release_at, self.next_step) if c is not None]
        target = min([until, *events])
        ended = self.h.run(max(target, self.h.cycle), stop_at_frame)
        self._events()
        return ended

    def _events(self) -> None:
        now = self.h.cycle
        if self.press_at is not None and now >= self.press_at:
            self.world.press(True)
            self.pressed_at = now
            self.press_at, self.release_at = None, now + self.h.cycles(PRESS_S)
        if self.release_at is not None and now >= self.release_at:
            self.world.press(False)
            self.release_at = None
        for cycle, ident, level in self.h.take_edges():
            if ident != SAMPLE_PIN:
                continue
            if level:
                self.timing.last_sample = cycle
                self.unsent.append(cycle)
                if (
                    self.anchoring == "press"
                    and self.pressed_at is not None
                    and cycle >= self.pressed_at
                ):
                    self._anchor(cycle)
            elif self.timing.last_sample is not None:
                self.timing.to_queued.append(cycle - self.timing.last_sample)
        if self.next_step is not None and now >= self.next_step:
            self.next_step += self.ts_cycles
            frame, duties = self.world.step()
            self._measure_window()
            if self.on_step is not None:
                self.on_step(frame, duties)

    def take_tx(self) -> tuple[bytes, bool]:
        """What the firmware sent since the last call, and whether a SENSOR
        frame ended in it (its sample-to-wire time is recorded)."""
        data, cycles = self.h.take_tx()
        sensor_ended = False
        start = 0
        while (end := data.find(0, start)) >= 0:
            for msg in self.sent.feed(data[start : end + 1]):
                if isinstance(msg, m.Sensor):
                    sensor_ended = True
                    if self.unsent:  # frames leave in the order of their samples
                        taken = self.unsent.popleft()
                        self.timing.to_sent.append(cycles[end] + SIMAVR_BYTE_CYCLES - taken)
                        if self.anchoring == "frame" and msg.sample == 0:
                            self._anchor(taken)
            start = end + 1
        self.sent.feed(data[start:])
        return data, sensor_ended

    def _anchor(self, sample_cycle: int) -> None:
        self.anchoring = None
        self.next_step = sample_cycle + self.ts_cycles // 2

    def _measure_window(self) -> None:
        now, asleep = self.h.cycle, self.h.sleep_cycles
        if self.timing.window is not None:
            c0, s0 = self.timing.window
            if now > c0:
                self.timing.busy.append(1.0 - (asleep - s0) / (now - c0))
        self.timing.window = (now, asleep)
