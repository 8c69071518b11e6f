"""A trained Q-learning agent driving greedily (exploration off)."""
from __future__ import annotations

import numpy as np

from hil.controllers.base import Observation
from hil.learning.agent_file import Agent
from hil.learning.encoding import state, symbol
from hil.learning.qlearning import greedy


class QController:
    def __init__(self, agent: Agent, n: int = 1, label: str | None = None) -> None:
        self.agent = agent
        self.name = label or agent.config.name
        self.previous = np.zeros(n, np.int64)
        self.fresh = np.ones(n, bool)
        self.last: dict | None = None     # robot 0's latest choice, for telemetry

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
            a0 = greedy(a.q[0], s, aset.size)
            a1 = greedy(a.q[1], s, aset.size) if aset.mimo else a0
            left[i], right[i] = aset.left[a0], aset.right[a1]
            self.previous[i] = cur
            if i == 0:
                q = float(a.q[0, s, a0]) if not aset.mimo else float(a.q[0, s, a0] + a.q[1, s, a1]) / 2
                self.last = {"state": int(s), "action": [int(a0), int(a1)], "q_value": q}
        self.fresh[:] = False
        return left, right

    def telemetry(self) -> dict:
        """The latest choice: state, action index (per table), its Q-value
        (MIMO: the mean of the two tables'); exploration is off here."""
        return {**(self.last or {}), "explored": False, "exploration": None}

    def config(self) -> dict:
        c = self.agent.config
        return {"controller": self.name, "actions": c.actions,
                "states": self.agent.encoder.states, "seed": self.agent.seed}
