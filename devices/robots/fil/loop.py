"""The firmware in the loop behind a pty: `hil fil`.

The bench talks to the firmware's USART0 through a pty exactly as to a USB
serial adapter. The loop runs the simulated chip and plays the operator: it
reads the bench's EPISODE_START off the wire, places the robot and presses
the start button.

Two clocks (docs/firmware.md):
- `virtual` (the default): simulated time stops after each SENSOR frame
  until the bench's next frame arrives (at most HOLD_S of wall time), so the
  bench always answers within the same simulated delay and runs are
  reproducible; between an answer and the next sample the chip runs as fast
  as simavr goes. Outside episodes, and when the bench falls silent, the chip
  runs in real time, so timeouts and the watchdog behave as on a bench.
- `realtime`: simulated time follows the wall clock throughout.
"""

from __future__ import annotations

import os
import select
import time

from devices.protocol import messages as m
from devices.protocol.framing import Deframer, LinkStats
from devices.robots.fil.build import Build
from devices.robots.fil.rig import Rig
from devices.robots.pty_pair import close_quietly, open_raw_pty
from devices.robots.serving import Served

HOLD_S = 1.0  # virtual clock: wait this long for the bench's answer (a bench
# loading its compiled kernels can take a few hundred ms)
SLICE_S = 0.001  # simulated time between two looks at the pty and the world
FREE_RUN_TS = 2  # after an answer, run free for at most this many Ts


class FirmwareLoop(Served):
    thread_name = "hil-fil"
    join_timeout_s = 5.0
    plays_operator = True

    def __init__(
        self, build: Build, profile, track, model: str | None = None, clock: str = "virtual"
    ) -> None:
        if clock not in ("virtual", "realtime"):
            raise ValueError(f"unknown clock '{clock}' (expected virtual or realtime)")
        self.rig = Rig(build, profile, track, model)
        self.h = self.rig.h
        self.clock = clock
        self.bench_frames = Deframer(LinkStats())  # what the bench sends (the operator listens)
        Served.__init__(self)
        self.fd: int | None = None
        self._slave: int | None = None
        self.tap = None  # tap(direction, bytes), robot's side: rx in, tx out
        self.in_episode = False
        self.bench_silent = False
        self.holds = 0
        self.hold_timeouts = 0
        self.final_report: dict | None = None

    def open(self) -> str:
        self.fd, self._slave, path = open_raw_pty()
        return f"serial:{path}"

    def release(self) -> None:
        close_quietly(self.fd, self._slave)
        self.fd = self._slave = None
        if (self.thread is None or not self.thread.is_alive()) and self.h.handle:
            self.final_report = self.report()  # what the chip counted, kept past its end
            self.rig.close()  # never under a thread still running the core

    # -- the loop --------------------------------------------------------------------
    def serve(self) -> None:
        h = self.h
        slice_cycles = h.cycles(SLICE_S)
        pace_wall, pace_cycle = time.monotonic(), h.cycle
        holding, hold_since, free_until = False, 0.0, None
        while not self.stop_event.is_set():
            wait = 0.0
            if holding:
                wait = max(0.0, HOLD_S - (time.monotonic() - hold_since))
            elif free_until is None:
                ahead = h.seconds(h.cycle - pace_cycle) - (time.monotonic() - pace_wall)
                wait = max(0.0, ahead)
            answered = self._from_bench(min(wait, 0.05))
            if answered:
                self.bench_silent = False
            now = time.monotonic()
            if holding:
                if answered:
                    holding, free_until = False, h.cycle + FREE_RUN_TS * self.rig.ts_cycles
                elif now - hold_since >= HOLD_S:
                    holding = False  # the bench is quiet: time moves on
                    self.bench_silent = True  # in real time, until it speaks again
                    self.hold_timeouts += 1
                    pace_wall, pace_cycle = now, h.cycle
                else:
                    continue
            if free_until is not None and (h.cycle >= free_until or not self.in_episode):
                free_until = None
                pace_wall, pace_cycle = now, h.cycle
            if free_until is not None:
                target = min(h.cycle + slice_cycles, free_until)
            else:
                target = min(h.cycle + slice_cycles, pace_cycle + h.cycles(now - pace_wall))
                if target <= h.cycle:
                    continue
            self.rig.advance(target, stop_at_frame=True)
            if (
                self._to_bench()
                and self.clock == "virtual"
                and self.in_episode
                and not self.bench_silent
            ):
                holding, hold_since, free_until = True, time.monotonic(), None
                self.holds += 1

    def _from_bench(self, timeout: float) -> bool:
        """Pass what the bench sent to the chip; True if a whole frame arrived."""
        ready, _, _ = select.select([self.fd], [], [], timeout)
        if not ready:
            return False
        try:
            data = os.read(self.fd, 4096)
        except (BlockingIOError, InterruptedError):
            return False
        if self.tap is not None:
            self.tap("rx", data)
        for msg in self.bench_frames.feed(data):
            if isinstance(msg, m.EpisodeStart):
                self.rig.start(msg.reverse, msg.seed)
                self.in_episode = True
            elif isinstance(msg, m.Stop):
                self.rig.halt()
                self.in_episode = False
        self.h.give_rx(data)
        return 0 in data

    def _to_bench(self) -> bool:
        """Pass what the firmware sent to the bench; True if a SENSOR frame ended."""
        data, sensor_ended = self.rig.take_tx()
        if data:
            if self.tap is not None:
                self.tap("tx", data)
            self._write(data)
        return sensor_ended

    def _write(self, data: bytes) -> None:
        """Write to the pty; with nobody reading for 50 ms the rest is lost,
        as bytes from a UART with no one listening are."""
        view = memoryview(data)
        while view:
            try:
                view = view[os.write(self.fd, view) :]
            except BlockingIOError:
                if not select.select([], [self.fd], [], 0.05)[1]:
                    return

    def report(self) -> dict:
        if self.final_report is not None:
            return self.final_report
        return {
            "clock": self.clock,
            "cycles": self.h.cycle,
            "simulated_s": round(self.h.seconds(self.h.cycle), 3),
            "holds": self.holds,
            "hold_timeouts": self.hold_timeouts,
            "bench_link": self.bench_frames.stats.as_dict(),
            **self.rig.timing.summary(self.h.frequency),
        }
