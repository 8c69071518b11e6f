"""The learner's state: the error of Fig. 2, cut into buckets, plus line-lost.

The paper does not say what its state was. Ours (docs/learning.md):

- the error e divided by its largest possible value (the line under an end
  sensor), cut into `buckets` equal intervals of [-1, 1];
- two line-lost states, one for each side on which the line was last seen
  (the held error's sign), so the learner can learn to turn back toward it;
- optionally the previous frame's bucket as well, which gives the learner a
  sense of the rate at which the line moves across the array.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from hil.rules import ArrayGeometry

DEFAULT_BUCKETS = 11


@njit(cache=True, inline="always")
def symbol_count(buckets: int) -> int:
    """Distinct values of one frame: the buckets and the two lost states."""
    return buckets + 2


class StateEncoder(NamedTuple):
    """The encoding, as the trainer's compiled kernel takes it too (agent
    files store its three fields)."""

    buckets: int = DEFAULT_BUCKETS  # intervals of the normalised error
    previous: bool = False  # also encode the previous frame's bucket
    e_max: float = 1.0  # error with the line under an end sensor, rad

    @classmethod
    def for_profile(
        cls, profile, buckets: int = DEFAULT_BUCKETS, previous: bool = False
    ) -> StateEncoder:
        return cls(int(buckets), bool(previous), float(ArrayGeometry.of(profile).e_max))

    @property
    def symbols(self) -> int:
        # symbol_count's arithmetic in Python: a compiled call here would
        # compile (and announce a first run) while options are being checked
        return self.buckets + 2

    @property
    def states(self) -> int:
        return self.symbols**2 if self.previous else self.symbols

    def describe(self) -> str:
        prev = " x previous frame" if self.previous else ""
        return f"{self.buckets} error buckets + 2 line-lost{prev} = {self.states} states"


@njit(cache=True, inline="always")
def symbol(e: float, seen: bool, buckets: int, e_max: float) -> int:
    """One frame's symbol: 0..buckets-1 for the error bucket (0 = line far
    right), buckets for lost-with-line-last-left, buckets+1 for lost-right."""
    if not seen:
        return buckets if e > 0 else buckets + 1
    u = (e / e_max + 1.0) * 0.5 * buckets
    return min(max(int(math.floor(u)), 0), buckets - 1)


@njit(cache=True, inline="always")
def state(current: int, previous: int, symbols: int, use_previous: bool) -> int:
    return current * symbols + previous if use_previous else current


def encode(
    encoder: StateEncoder,
    e: np.ndarray,
    seen: np.ndarray,
    previous_symbol: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """States and symbols for arrays of errors (for tests and the evaluator)."""
    sym = np.array(
        [symbol(float(a), bool(b), encoder.buckets, encoder.e_max) for a, b in zip(e, seen)],
        np.int64,
    )
    prev = sym if previous_symbol is None else previous_symbol
    st = np.array(
        [state(int(c), int(p), encoder.symbols, encoder.previous) for c, p in zip(sym, prev)],
        np.int64,
    )
    return st, sym
