"""Per-robot random streams (splitmix64) usable inside compiled kernels.

Each robot owns one 64-bit state, so a robot's noise does not depend on how
many other robots share its batch, and a run is reproducible from its seed.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)


def seed_states(seed: int, n: int) -> np.ndarray:
    """n independent stream states from one seed (via numpy's SeedSequence)."""
    return np.random.SeedSequence(seed).generate_state(n, dtype=np.uint64).copy()


@njit(cache=True, inline="always")
def uniform(state: np.ndarray, i: int) -> float:
    """Next float in [0, 1) from stream i."""
    state[i] += _GOLDEN
    z = state[i]
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    z = z ^ (z >> _S31)
    return float(z >> _S11) * (1.0 / 9007199254740992.0)


@njit(cache=True, inline="always")
def normal(state: np.ndarray, i: int) -> float:
    """Standard normal from stream i (Box-Muller)."""
    u1 = 1.0 - uniform(state, i)  # (0, 1]
    u2 = uniform(state, i)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@njit(cache=True, inline="always")
def below(state: np.ndarray, i: int, n: int) -> int:
    """Uniform integer in [0, n) from stream i."""
    return min(int(uniform(state, i) * n), n - 1)
