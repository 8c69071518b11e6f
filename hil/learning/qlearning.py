"""Action choice and the Q-update, compiled: Algorithm 1 and 2, eqs (22)-(24).

Tables are stored per agent as q[table, state, action]; a MISO agent uses
table 0 only, a MIMO agent one table per motor, both updated with the same
reward.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from devices.world.sim.rng import below, uniform

EXP_FLOOR = -745.0  # exp() of anything lower is 0 in float64


@njit(cache=True, inline="always")
def greedy(q: np.ndarray, s: int, n: int) -> int:
    """argmax over the first n actions; ties go to the lowest index."""
    best, value = 0, q[s, 0]
    for a in range(1, n):
        if q[s, a] > value:
            best, value = a, q[s, a]
    return best


@njit(cache=True, inline="always")
def best_value(q: np.ndarray, s: int, n: int) -> float:
    return q[s, greedy(q, s, n)]


@njit(cache=True, inline="always")
def annealing_accepts(q_random: float, q_greedy: float, temperature: float, sigma: float) -> bool:
    """Algorithm 2 step iv: take the random action if sigma < exp((Q_r - Q_o) / T).

    Q_r <= Q_o, so the exponent is <= 0; it is formed as a difference first and
    compared with the float64 floor, so a tiny T (late episodes) gives a clean
    0 instead of an overflow or a NaN.
    """
    if temperature <= 0.0:
        return q_random >= q_greedy
    x = (q_random - q_greedy) / temperature
    if x >= 0.0:
        return True
    if x < EXP_FLOOR:
        return False
    return sigma < math.exp(x)


@njit(cache=True, inline="always")
def choose(
    q: np.ndarray,
    s: int,
    n: int,
    annealing: bool,
    epsilon: float,
    temperature: float,
    rng: np.ndarray,
    i: int,
):
    """An action for state s, and whether it was exploratory (not the greedy one)."""
    a_o = greedy(q, s, n)
    if annealing:
        a_r = below(rng, i, n)
        sigma = uniform(rng, i)
        if a_r != a_o and annealing_accepts(q[s, a_r], q[s, a_o], temperature, sigma):
            return a_r, True
        return a_o, False
    if epsilon > 0.0 and uniform(rng, i) < epsilon:
        a = below(rng, i, n)
        return a, a != a_o
    return a_o, False


@njit(cache=True, inline="always")
def q_update(
    q: np.ndarray,
    s: int,
    a: int,
    r: float,
    s_next: int,
    n: int,
    alpha: float,
    gamma: float,
    terminal: bool,
) -> None:
    """Eq (22): Q(s,a) += alpha (r + gamma max_a' Q(s',a') - Q(s,a)).

    A terminal transition (the episode ended by completion, losing the line or
    turning back) has no future; a time-limit cut does (it is a truncation).
    """
    target = r if terminal else r + gamma * best_value(q, s_next, n)
    q[s, a] += alpha * (target - q[s, a])


@njit(cache=True, inline="always")
def q_update_shared(
    q0: np.ndarray,
    q1: np.ndarray,
    s: int,
    a0: int,
    a1: int,
    r: float,
    s_next: int,
    n: int,
    alpha: float,
    gamma: float,
    terminal: bool,
) -> None:
    """Eq (22) on both of a MIMO agent's tables towards one target: the
    reward plus the discounted joint value of s', the mean of the two
    tables' maxima (each table's maximum alone is what each motor would get
    if the other motor also did its best, which independent targets assume
    and the other table's exploration breaks)."""
    future = 0.0 if terminal else 0.5 * (best_value(q0, s_next, n) + best_value(q1, s_next, n))
    target = r + gamma * future
    q0[s, a0] += alpha * (target - q0[s, a0])
    q1[s, a1] += alpha * (target - q1[s, a1])


@njit(cache=True, inline="always")
def temperature(beta: float, episode: int) -> float:
    """Eq (24): T = 1 / (beta t), t the episode number counted from 1."""
    return 1.0 / (beta * episode)
