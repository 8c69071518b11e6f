"""Consistent Overhead Byte Stuffing (Cheshire and Baker, 1999).

Written here rather than taken from PyPI: the `cobs` package ships only as a
source distribution with a C extension, which would need a compiler on every
user's machine for two short functions.
"""

from __future__ import annotations


class CobsError(ValueError):
    """The bytes between two delimiters are not a valid COBS block."""


def encode(data: bytes) -> bytes:
    """COBS-encode `data`; the result holds no zero byte.

    Works a zero-free run at a time (bytes.split), not a byte at a time: a
    sensor frame is encoded 1000 times a second in a 1 kHz loop.
    """
    out = bytearray()
    parts = data.split(b"\x00")
    for k, part in enumerate(parts):
        last = k == len(parts) - 1
        while len(part) >= 254:
            out.append(255)
            out += part[:254]
            part = part[254:]
            if not part and last:  # data ending on a full block needs no final code
                return bytes(out)
        out.append(len(part) + 1)
        out += part
    return bytes(out)


def decode(data: bytes) -> bytes:
    """Invert `encode`; raises CobsError on a malformed block."""
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        code = data[i]
        if code == 0:
            raise CobsError("zero byte inside a COBS block")
        end = i + code
        if end > n:
            raise CobsError(f"COBS block claims {code - 1} bytes, {n - i - 1} remain")
        chunk = data[i + 1 : end]
        if 0 in chunk:
            raise CobsError("zero byte inside a COBS block")
        out += chunk
        i = end
        if code != 255 and i < n:
            out.append(0)
    return bytes(out)
