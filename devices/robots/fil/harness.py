"""The simavr harness (devices/firmware/harness/fil.c) through ctypes."""

from __future__ import annotations

import ctypes as C
import os
from pathlib import Path

CORE = "atmega128"  # simavr has no atmega64 core; docs/firmware.md says why this one
F_CPU = 16_000_000
# simavr's UART moves a byte per 1e6 / (117647 / 11) us = 93 us (it counts
# 11 bits a byte at the firmware's 117647 baud); the harness hands the
# bench's bytes over no faster than that, as a wire would
SIMAVR_BYTE_CYCLES = 16 * 93
RX_BYTE_CYCLES = SIMAVR_BYTE_CYCLES + 16
_CHUNK = 65536


class HarnessError(RuntimeError):
    """The firmware could not be loaded or the simulated core stopped."""


def _bind(lib: C.CDLL) -> C.CDLL:
    p, u8, u32, u64 = C.c_void_p, C.c_uint8, C.c_uint32, C.c_uint64
    sig = {
        "fil_open": ([C.c_char_p, C.c_char_p, u32, u32, C.c_char_p, C.c_int], p),
        "fil_close": ([p], None),
        "fil_cycle": ([p], u64),
        "fil_sleep_cycles": ([p], u64),
        "fil_run": ([p, u64, C.c_int], C.c_int),
        "fil_give_rx": ([p, C.c_char_p, u32], None),
        "fil_rx_pending": ([p], u32),
        "fil_take_tx": ([p, C.c_char_p, C.POINTER(u64), u32], u32),
        "fil_set_pin": ([p, C.c_char, C.c_int, C.c_int], None),
        "fil_set_port": ([p, C.c_char, u8], None),
        "fil_watch_pin": ([p, C.c_char, C.c_int, u8], C.c_int),
        "fil_take_edges": ([p, C.POINTER(u64), C.c_char_p, C.c_char_p, u32], u32),
        "fil_peek": ([p, C.c_uint16], u8),
    }
    for name, (args, res) in sig.items():
        fn = getattr(lib, name)
        fn.argtypes, fn.restype = args, res
    return lib


class Harness:
    """One simulated microcontroller running one firmware ELF."""

    def __init__(self, library: Path, elf: Path, core: str = CORE, frequency: int = F_CPU) -> None:
        self.lib = _bind(C.CDLL(str(library)))
        self.frequency = frequency
        err = C.create_string_buffer(256)
        with quiet_stdout():  # simavr prints "Loaded N .text" on stdout
            self.handle = self.lib.fil_open(
                str(elf).encode(), core.encode(), frequency, RX_BYTE_CYCLES, err, 256
            )
        if not self.handle:
            raise HarnessError(err.value.decode())
        self._bytes = C.create_string_buffer(_CHUNK)
        self._cycles = (C.c_uint64 * _CHUNK)()
        self._ids = C.create_string_buffer(_CHUNK)
        self._levels = C.create_string_buffer(_CHUNK)

    def close(self) -> None:
        if self.handle:
            self.lib.fil_close(self.handle)
            self.handle = None

    @property
    def cycle(self) -> int:
        return self.lib.fil_cycle(self.handle)

    @property
    def sleep_cycles(self) -> int:
        return self.lib.fil_sleep_cycles(self.handle)

    def seconds(self, cycles: int) -> float:
        return cycles / self.frequency

    def cycles(self, seconds: float) -> int:
        return round(seconds * self.frequency)

    def run(self, until: int, stop_at_frame: bool = False) -> bool:
        """Run to cycle `until`; True if it stopped early because a frame ended."""
        state = self.lib.fil_run(self.handle, until, int(stop_at_frame))
        if state < 0:
            raise HarnessError(
                f"the simulated core stopped at cycle {self.cycle}"
                f" (crashed, or the firmware returned from main)"
            )
        return state == 1

    def give_rx(self, data: bytes) -> None:
        self.lib.fil_give_rx(self.handle, data, len(data))

    def take_tx(self) -> tuple[bytes, list[int]]:
        """Bytes the firmware sent since the last call, and the cycle of each."""
        n = self.lib.fil_take_tx(self.handle, self._bytes, self._cycles, _CHUNK)
        return self._bytes.raw[:n], self._cycles[:n]

    def set_pin(self, port: str, bit: int, level: bool) -> None:
        self.lib.fil_set_pin(self.handle, port.encode(), bit, int(level))

    def set_port(self, port: str, value: int) -> None:
        self.lib.fil_set_port(self.handle, port.encode(), value & 0xFF)

    def watch_pin(self, port: str, bit: int, ident: int) -> None:
        if self.lib.fil_watch_pin(self.handle, port.encode(), bit, ident) != 0:
            raise HarnessError("too many watched pins")

    def take_edges(self) -> list[tuple[int, int, int]]:
        """(cycle, pin id, level) of every change of a watched pin since the last call."""
        n = self.lib.fil_take_edges(self.handle, self._cycles, self._ids, self._levels, _CHUNK)
        ids, levels = self._ids.raw, self._levels.raw
        return [(self._cycles[i], ids[i], levels[i]) for i in range(n)]

    def peek(self, address: int) -> int:
        return self.lib.fil_peek(self.handle, address)

    def peek16(self, address: int) -> int:
        return self.peek(address) | (self.peek(address + 1) << 8)

    def __enter__(self) -> Harness:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class quiet_stdout:
    """Silence file descriptor 1 for a moment (C code printing on stdout)."""

    def __enter__(self):
        import sys

        sys.stdout.flush()
        self.saved = os.dup(1)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)

    def __exit__(self, *exc):
        os.dup2(self.saved, 1)
        os.close(self.saved)
