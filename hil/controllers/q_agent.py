"""A trained Q-learning agent driving greedily (exploration off)."""

from __future__ import annotations

import numpy as np

from hil.learning.agent_file import Agent
from hil.learning.encoding import state, symbol
from hil.learning.qlearning import greedy
from hil.observation import Observation


class QController:
    def __init__(self, agent: Agent, n: int = 1, label: str | None = None) -> None:
        self.agent = agent
        self.name = label or agent.config.name
        self.previous = np.zeros(n, np.int64)
        self.fresh = np.ones(n, bool)
        # the decision interval: an action is chosen every `hold` frames
        self.held_left = np.zeros(n, np.int64)
        self.held = np.zeros((n, 2), np.int64)
        self.last: tuple[int, int, int] | None = None  # robot 0's latest (state, a0, a1)

    def reset(self, which: np.ndarray) -> None:
        self.fresh = self.fresh | which

    def act(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        a, enc = self.agent, self.agent.encoder
        aset = a.config.action_set
        n = len(obs.error)
        left, right = np.empty(n), np.empty(n)
        for i in range(n):
            cur = symbol(float(obs.error[i]), bool(obs.seen[i]), enc.buckets, enc.e_max)
            prev = cur if self.fresh[i] else int(self.previous[i])
            s = state(cur, prev, enc.symbols, enc.previous)
            if self.fresh[i] or self.held_left[i] == 0:
                a0 = greedy(a.q[0], s, aset.size)
                a1 = greedy(a.q[1], s, aset.size) if aset.mimo else a0
                self.held[i] = a0, a1
                self.held_left[i] = a.config.hold - 1
            else:
                a0, a1 = int(self.held[i, 0]), int(self.held[i, 1])
                self.held_left[i] -= 1
            left[i], right[i] = aset.left[a0], aset.right[a1]
            self.previous[i] = cur
            if i == 0:
                self.last = (s, a0, a1)
        self.fresh[:] = False
        return left, right

    def telemetry(self) -> dict:
        """The latest choice: state, action index (per table), its Q-value
        (MIMO: the mean of the two tables'); exploration is off here."""
        out = {"explored": False, "exploration": None}
        if self.last is not None:
            s, a0, a1 = self.last
            q = self.agent.q
            value = (
                q[0, s, a0]
                if not self.agent.config.action_set.mimo
                else (q[0, s, a0] + q[1, s, a1]) / 2
            )
            out.update(state=int(s), action=[int(a0), int(a1)], q_value=float(value))
        return out

    def config(self) -> dict:
        c = self.agent.config
        return {
            "controller": self.name,
            "actions": c.actions,
            "states": self.agent.encoder.states,
            "seed": self.agent.seed,
        }
