"""The paper's proportional controller and its PD sibling.

    y_l = base - (kp e + kd de/dt),   y_r = base + (kp e + kd de/dt)

e > 0 means the line is to the left, so the right wheel speeds up. With kd = 0
this is the paper's P controller. Gains may be scalars or per-robot arrays,
which is how `hil tune` searches a whole grid in one batch.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hil.observation import Observation

# Tuned for Table I's robot as a physical robot (paper-real, its skid carrying
# 5/9 of the weight) with `hil tune --robot paper-real --track paper-complex`,
# and checked over seeds: faster, it slides out of paper-complex's tighter
# curves (docs/controllers.md). On the ideal `paper` robot these gains
# complete every course it completes.
P_DEFAULTS = {"base": 0.6, "kp": 4.0}
PD_DEFAULTS = {"base": 0.6, "kp": 4.0, "kd": 0.01}


class PDController:
    def __init__(self, name: str, base, kp, kd, ts_s: float, n: int = 1) -> None:
        self.name = name
        self.base = np.broadcast_to(np.asarray(base, float), (n,))
        self.kp = np.broadcast_to(np.asarray(kp, float), (n,))
        self.kd = np.broadcast_to(np.asarray(kd, float), (n,))
        self.ts = ts_s
        self.previous = np.zeros(n)
        self.fresh = np.ones(n, bool)

    def reset(self, which: np.ndarray) -> None:
        self.fresh = self.fresh | which

    def act(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        n = len(obs.error)
        left, right = np.empty(n), np.empty(n)
        _act(
            self.base,
            self.kp,
            self.kd,
            self.ts,
            np.asarray(obs.error, float),
            self.previous,
            self.fresh,
            left,
            right,
        )
        return left, right

    def config(self) -> dict:
        one = lambda a: float(a[0]) if np.all(a == a[0]) else a.tolist()  # noqa: E731
        return {
            "controller": self.name,
            "base": one(self.base),
            "kp": one(self.kp),
            "kd": one(self.kd),
        }


# compiled: on one robot, numpy's per-call overhead made this a fifth of a
# lockstep step's work on the bench (docs/transports.md)
@njit(cache=True)
def _act(base, kp, kd, ts, e, previous, fresh, left, right):
    for i in range(e.size):
        before = e[i] if fresh[i] else previous[i]
        left[i], right[i] = pd_duties(base[i], kp[i], kd[i], ts, e[i], before)
        previous[i] = e[i]
        fresh[i] = False


@njit(cache=True, inline="always")
def pd_duties(base: float, kp: float, kd: float, ts: float, e: float, before: float):
    """The law: the turn from the error and its change since the frame
    before, taken from the base duty on the left and added on the right."""
    turn = kp * e + kd * (e - before) / ts
    return min(max(base - turn, -1.0), 1.0), min(max(base + turn, -1.0), 1.0)


def make_p(ts_s: float, n: int = 1, base=None, kp=None) -> PDController:
    return PDController(
        "p",
        P_DEFAULTS["base"] if base is None else base,
        P_DEFAULTS["kp"] if kp is None else kp,
        0.0,
        ts_s,
        n,
    )


def make_pd(ts_s: float, n: int = 1, base=None, kp=None, kd=None) -> PDController:
    return PDController(
        "pd",
        PD_DEFAULTS["base"] if base is None else base,
        PD_DEFAULTS["kp"] if kp is None else kp,
        PD_DEFAULTS["kd"] if kd is None else kd,
        ts_s,
        n,
    )
