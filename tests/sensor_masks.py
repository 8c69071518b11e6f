"""A sensor row as the integer mask a frame carries, for the tests that build
frames by hand."""

import numpy as np


def pack_sensors(row: np.ndarray) -> int:
    """A boolean sensor row (sensor 0 first) as the integer mask of a frame."""
    padded = np.zeros(32, bool)
    padded[: len(row)] = row
    return int(np.packbits(padded, bitorder="little").view("<u4")[0])
