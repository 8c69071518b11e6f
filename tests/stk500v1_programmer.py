"""An STK500 v1 ISP programmer (the protocol of an Arduino running
ArduinoISP, avrdude's `-c stk500v1`) with an ATmega64 behind it, on a pty:
tests run Debian's avrdude against it for real and then read what the chip
holds. The chip's memories behave as the datasheet's serial programming
instructions say: flash programming only clears bits (so a write without the
chip erase before it shows), the erase leaves the fuses, and the extended
fuse's six unused bits read 1."""

from __future__ import annotations

import os
import select
import threading

from devices.robots.pty_pair import close_quietly, open_raw_pty

INSYNC, OK, NOSYNC, EOP = 0x14, 0x10, 0x15, 0x20
SIGNATURE = (0x1E, 0x96, 0x02)  # ATmega64
FACTORY_FUSES = {"lfuse": 0xE1, "hfuse": 0x99, "efuse": 0xFD}
FLASH_BYTES = 64 * 1024
# the fuse bytes by the serial programming instruction's second byte
FUSE_READ = {(0x50, 0x00): "lfuse", (0x58, 0x08): "hfuse", (0x50, 0x08): "efuse"}
FUSE_WRITE = {0xA0: "lfuse", 0xA8: "hfuse", 0xA4: "efuse"}
PARAMETERS = {0x80: 2, 0x81: 1, 0x82: 18}  # HW_VER, SW_MAJOR, SW_MINOR, as ArduinoISP


class Atmega64:
    def __init__(self, flash: bytes | None = None) -> None:
        self.flash = bytearray(flash if flash is not None else b"\xff" * FLASH_BYTES)
        self.fuses = dict(FACTORY_FUSES)
        self.stuck_bit: tuple[int, int] | None = None  # (address, bit) that stays 1
        self.erased = 0

    def program(self, address: int, data: bytes) -> None:
        for i, value in enumerate(data):
            if self.stuck_bit is not None and self.stuck_bit[0] == address + i:
                value |= 1 << self.stuck_bit[1]
            self.flash[address + i] &= value

    def instruction(self, a: int, b: int, c: int, d: int) -> int:
        """One 4-byte serial programming instruction; returns its fourth byte out."""
        if (a, b) == (0xAC, 0x80):  # chip erase
            self.flash[:] = b"\xff" * FLASH_BYTES
            self.erased += 1
            return 0
        if a == 0x30:
            return SIGNATURE[c & 3] if c & 3 < 3 else 0xFF
        if (a, b) in FUSE_READ:
            return self.fuses[FUSE_READ[(a, b)]]
        if a == 0xAC and b in FUSE_WRITE:
            memory = FUSE_WRITE[b]
            self.fuses[memory] = 0xFC | (d & 0x03) if memory == "efuse" else d
            return 0
        if a in (0x20, 0x28):  # read flash, low or high byte
            return self.flash[2 * ((b << 8) | c) + (a == 0x28)]
        return 0xFF  # lock bits, calibration: unprogrammed


class Stk500v1Programmer:
    """Serves the protocol on the master side of a pty; `port` is the slave's
    path for avrdude's -P."""

    def __init__(self, chip: Atmega64) -> None:
        self.chip = chip
        self.master, self.slave, self.port = open_raw_pty()
        self.address = 0  # a word address, as LOAD_ADDRESS sets
        self.pages_read = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)

    def __enter__(self) -> Stk500v1Programmer:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(5)
        close_quietly(self.master, self.slave)

    def _serve(self) -> None:
        pending = bytearray()
        while not self._stop.is_set():
            if not select.select([self.master], [], [], 0.05)[0]:
                continue
            try:
                pending += os.read(self.master, 4096)
            except BlockingIOError:
                continue
            while pending:
                size = self._command_size(pending)
                if size is None:
                    pending.clear()  # out of sync: what ArduinoISP says
                    os.write(self.master, bytes([NOSYNC]))
                    break
                if len(pending) < size:
                    break
                command, pending[:] = bytes(pending[:size]), pending[size:]
                os.write(self.master, self._answer(command))

    @staticmethod
    def _command_size(data: bytearray) -> int | None:
        fixed = {
            0x30: 2,
            0x41: 3,
            0x40: 4,
            0x42: 22,
            0x50: 2,
            0x51: 2,
            0x55: 4,
            0x56: 6,
            0x74: 5,
            0x75: 2,
        }
        if data[0] in fixed:
            return fixed[data[0]]
        if data[0] == 0x45:  # SET_DEVICE_EXT: its own count first
            return None if len(data) < 2 else 1 + data[1] + 1
        if data[0] == 0x64:  # PROG_PAGE: size high, size low
            return None if len(data) < 3 else 4 + ((data[1] << 8) | data[2]) + 1
        return None

    def _answer(self, command: bytes) -> bytes:
        if command[-1] != EOP:
            return bytes([NOSYNC])
        kind = command[0]
        reply = b""
        if kind == 0x41:
            reply = bytes([PARAMETERS.get(command[1], 0)])
        elif kind == 0x55:
            self.address = command[1] | (command[2] << 8)
        elif kind == 0x56:
            reply = bytes([self.chip.instruction(*command[1:5])])
        elif kind == 0x64 and command[3] == ord("F"):
            self.chip.program(2 * self.address, command[4:-1])
        elif kind == 0x74 and command[3] == ord("F"):
            size = (command[1] << 8) | command[2]
            reply = bytes(self.chip.flash[2 * self.address : 2 * self.address + size])
            self.pages_read += 1
        elif kind == 0x75:
            reply = bytes(SIGNATURE)
        return bytes([INSYNC]) + reply + bytes([OK])


def intel_hex_image(text: str) -> dict[int, int]:
    """address -> byte of an Intel hex file's data records (under 64 KB: no
    extended address records), each record's checksum checked."""
    image = {}
    for line in text.split():
        record = bytes.fromhex(line.removeprefix(":"))
        assert sum(record) % 256 == 0, f"bad checksum in {line}"
        count, address, kind = record[0], (record[1] << 8) | record[2], record[3]
        if kind == 0x00:
            image.update({address + i: value for i, value in enumerate(record[4 : 4 + count])})
        else:
            assert kind == 0x01, f"record type {kind} in {line}"
    return image
