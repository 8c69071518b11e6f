"""Offline Q-learning: eq (22) swept over logged transitions."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
from numba import njit

from hil.learning.agent_file import Agent
from hil.learning.encoding import StateEncoder, symbol
from hil.learning.learners import LearnerConfig
from hil.learning.qlearning import q_update
from hil.offline.transitions import EpisodeTransitions


@njit(cache=True)
def _sweep(q, s, a, r, s2, terminal, n, alpha, gamma):
    for k in range(s.size):
        q_update(q, s[k], a[k], r[k], s2[k], n, alpha, gamma, terminal[k])


@njit(cache=True)
def _symbols(e, seen, buckets, e_max):
    out = np.empty(e.size, np.int32)
    for k in range(e.size):
        out[k] = symbol(e[k], seen[k], buckets, e_max)
    return out


def encode_states(t: EpisodeTransitions, encoder: StateEncoder) -> tuple[np.ndarray, np.ndarray]:
    """Learner states of each transition's frame and of the frame after it."""
    sym = _symbols(
        t.observations[:, -2].astype(float),
        t.observations[:, -1] > 0.5,
        encoder.buckets,
        encoder.e_max,
    )
    nxt = _symbols(
        t.next_observations[:, -2].astype(float),
        t.next_observations[:, -1] > 0.5,
        encoder.buckets,
        encoder.e_max,
    )
    if not encoder.previous:
        return sym, nxt
    # the previous frame's symbol: the frame before; at the episode's start, itself
    prev = np.concatenate([sym[:1], sym[:-1]])
    return sym * encoder.symbols + prev, nxt * encoder.symbols + sym


def nearest_actions(actions: np.ndarray, config: LearnerConfig) -> tuple[np.ndarray, np.ndarray]:
    """Each logged command (N, 2) as the learner's nearest action (MISO: the
    nearest pair; MIMO: the nearest level for each motor)."""
    aset = config.action_set
    if aset.mimo:
        left = np.abs(actions[:, :1] - aset.left[None, :]).argmin(axis=1)
        right = np.abs(actions[:, 1:] - aset.right[None, :]).argmin(axis=1)
        return left.astype(np.int16), right.astype(np.int16)
    pairs = np.stack([aset.left, aset.right], axis=1)
    d = ((actions[:, None, :] - pairs[None, :, :]) ** 2).sum(axis=2)
    a = d.argmin(axis=1).astype(np.int16)
    return a, a


@dataclass
class Encoded:
    """Transitions as the sweep takes them, 21 bytes each: what retraining
    keeps of the logs (it sweeps them many times)."""

    s: np.ndarray  # int32
    s2: np.ndarray
    a_left: np.ndarray  # int16
    a_right: np.ndarray
    r: np.ndarray  # float64
    terminal: np.ndarray  # bool

    def __len__(self) -> int:
        return len(self.r)


def encoded(
    episodes: Iterable[EpisodeTransitions],
    config: LearnerConfig,
    encoder: Callable[[], StateEncoder],
) -> Encoded:
    """The episodes' transitions encoded for `config`'s learner, episode by
    episode; `encoder` gives the encoding once the first episode is read (its
    e_max comes from the log's robot)."""
    parts: list[tuple] = []
    for t in episodes:
        s, s2 = encode_states(t, encoder())
        a_left, a_right = nearest_actions(t.actions, config)
        parts.append(
            (s, s2, a_left, a_right, t.rewards.astype(float), t.terminations.astype(np.bool_))
        )
    return Encoded(*(np.concatenate(column) for column in zip(*parts)))


def retrain(
    t: Encoded, config: LearnerConfig, encoder: StateEncoder, sweeps: int, progress=None
) -> np.ndarray:
    """Q-tables learned from the transitions alone, (tables, states, actions)."""
    aset = config.action_set
    tables = 2 if aset.mimo else 1
    q = np.full((tables, encoder.states, aset.size), config.q_init)
    for k in range(sweeps):
        _sweep(q[0], t.s, t.a_left, t.r, t.s2, t.terminal, aset.size, config.alpha, config.gamma)
        if tables == 2:
            _sweep(
                q[1], t.s, t.a_right, t.r, t.s2, t.terminal, aset.size, config.alpha, config.gamma
            )
        if progress is not None:
            progress(k + 1, sweeps)
    return q


def retrained_agent(
    t: Encoded, config: LearnerConfig, encoder: StateEncoder, sweeps: int, meta: dict, progress=None
) -> Agent:
    q = retrain(t, config, encoder, sweeps, progress)
    return Agent(config, encoder, q, seed=0, meta=meta)
