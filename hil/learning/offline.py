"""Offline Q-learning: eq (22) swept over logged transitions."""
from __future__ import annotations

import numpy as np
from numba import njit

from hil.learning.agent_file import Agent
from hil.learning.encoding import StateEncoder, state, symbol
from hil.learning.learners import LearnerConfig
from hil.learning.qlearning import q_update
from hil.transitions import Transitions


@njit(cache=True)
def _sweep(q, s, a, r, s2, terminal, n, alpha, gamma):
    for k in range(s.size):
        q_update(q, s[k], a[k], r[k], s2[k], n, alpha, gamma, terminal[k])


def encode_states(t: Transitions, encoder: StateEncoder) -> tuple[np.ndarray, np.ndarray]:
    """Learner states of each transition's frame and of the frame after it."""
    sym = np.array([symbol(float(e), bool(v), encoder.buckets, encoder.e_max)
                    for e, v in zip(t.errors, t.seen)], np.int64)
    nxt = np.array([symbol(float(e), bool(v), encoder.buckets, encoder.e_max)
                    for e, v in zip(t.next_errors, t.next_seen)], np.int64)
    # the previous frame's symbol: within an episode, the frame before; at its start, itself
    first = np.ones(len(t), bool)
    first[1:] = t.episode[1:] != t.episode[:-1]
    prev = np.where(first, sym, np.roll(sym, 1))
    s = np.array([state(int(c), int(p), encoder.symbols, encoder.previous) for c, p in zip(sym, prev)])
    s2 = np.array([state(int(c), int(p), encoder.symbols, encoder.previous) for c, p in zip(nxt, sym)])
    return s, s2


def nearest_actions(t: Transitions, config: LearnerConfig) -> tuple[np.ndarray, np.ndarray]:
    """Each logged command as the learner's nearest action (MISO: the nearest
    pair; MIMO: the nearest level for each motor)."""
    aset = config.action_set
    if aset.mimo:
        left = np.abs(t.actions[:, :1] - aset.left[None, :]).argmin(axis=1)
        right = np.abs(t.actions[:, 1:] - aset.right[None, :]).argmin(axis=1)
        return left, right
    pairs = np.stack([aset.left, aset.right], axis=1)
    d = ((t.actions[:, None, :] - pairs[None, :, :]) ** 2).sum(axis=2)
    a = d.argmin(axis=1)
    return a, a


def retrain(t: Transitions, config: LearnerConfig, encoder: StateEncoder, sweeps: int,
            progress=None) -> np.ndarray:
    """Q-tables learned from the transitions alone, (tables, states, actions)."""
    aset = config.action_set
    tables = 2 if aset.mimo else 1
    q = np.full((tables, encoder.states, aset.size), config.q_init)
    s, s2 = encode_states(t, encoder)
    a_left, a_right = nearest_actions(t, config)
    r = t.rewards.astype(float)
    terminal = t.terminations.astype(np.bool_)
    for k in range(sweeps):
        _sweep(q[0], s, a_left, r, s2, terminal, aset.size, config.alpha, config.gamma)
        if tables == 2:
            _sweep(q[1], s, a_right, r, s2, terminal, aset.size, config.alpha, config.gamma)
        if progress is not None:
            progress(k + 1, sweeps)
    return q


def retrained_agent(t: Transitions, config: LearnerConfig, encoder: StateEncoder, sweeps: int,
                    meta: dict, progress=None) -> Agent:
    q = retrain(t, config, encoder, sweeps, progress)
    return Agent(config, encoder, q, seed=0, meta=meta)
