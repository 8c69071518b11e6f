"""The paper's three learners, and their defaults."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from hil.learning.actions import ACTION_SETS, MIMO_SETS, MISO_SETS

MIMO_UPDATES = ("independent", "shared")
MAX_HOLD = 100  # samples: a second at the paper's Ts
# learning parameters: (low, low included, high, high included); None is no
# bound (the command line, sweep specs and agent files check against these)
LEARNING_RANGES = {
    "epsilon": (0.0, True, 1.0, True),
    "alpha": (0.0, False, 1.0, True),
    "gamma": (0.0, True, 1.0, True),
    "beta": (0.0, False, None, False),
}


def within(value: float, bounds: tuple) -> bool:
    """`value` finite and inside `bounds` (low, low included, high, high included)."""
    low, low_in, high, high_in = bounds
    return (
        math.isfinite(value)
        and (value >= low if low_in else value > low)
        and (high is None or (value <= high if high_in else value < high))
    )


def range_text(bounds: tuple) -> str:
    low, low_in, high, high_in = bounds
    if high is None:
        return f"{'at least' if low_in else 'more than'} {low:g}"
    if low_in and high_in:
        return f"between {low:g} and {high:g}"
    return (
        f"{'at least' if low_in else 'more than'} {low:g} and"
        f" {'at most' if high_in else 'less than'} {high:g}"
    )


@dataclass(frozen=True)
class LearnerConfig:
    name: str  # eps-miso, sa-miso, sa-mimo
    actions: str  # miso9, miso5 (MISO); mimo21, mimo441 (MIMO)
    annealing: bool  # simulated annealing (Algorithm 2) or epsilon-greedy
    alpha: float = 0.01  # Table I
    gamma: float = 0.99  # Table I
    epsilon: float = 0.1
    beta: float = 0.05
    q_init: float = 50.0  # initial Q(s, a): optimistic, half the largest return (docs/learning.md)
    hold: int = 1  # the decision interval: each action is held for this many samples
    # mimo21's two tables: each bootstraps from its own maximum (independent),
    # or both from the mean of the two maxima, the joint value (shared)
    mimo_update: str = "independent"

    @property
    def action_set(self):
        return ACTION_SETS[self.actions]

    def exploration(self) -> str:
        return f"SA beta {self.beta:g}" if self.annealing else f"epsilon {self.epsilon:g}"


# The settings of the paper's text and Table I where it gives them, ours where
# it does not (docs/learning.md): what `hil train --paper-defaults` and
# `hil reproduce --paper-defaults` use.
PAPER_LEARNERS = {
    "eps-miso": LearnerConfig("eps-miso", "miso9", annealing=False),
    "sa-miso": LearnerConfig("sa-miso", "miso9", annealing=True),
    "sa-mimo": LearnerConfig("sa-mimo", "mimo21", annealing=True),
}
# The settings chosen on paper-train by the selection of docs/reproduction.md
# (seeds 0-9, never the evaluation courses; docs/selection/select-gamma.toml):
# every learner's default. The initial Q is half the largest discounted
# return, 0.5 / (1 - gamma), the rule that gives Table I's gamma its 50.
CHOSEN = {
    "eps-miso": {"alpha": 0.1, "epsilon": 0.05, "gamma": 0.998, "q_init": 250.0},
    "sa-miso": {"alpha": 0.1, "beta": 0.01, "gamma": 0.995, "q_init": 100.0},
    "sa-mimo": {
        "alpha": 0.1,
        "beta": 0.01,
        "gamma": 0.995,
        "q_init": 100.0,
        "mimo_update": "shared",
    },
}
LEARNERS = {name: replace(c, **CHOSEN[name]) for name, c in PAPER_LEARNERS.items()}


def learner(name: str, paper: bool = False, **overrides) -> LearnerConfig:
    """Learner `name` with its chosen settings (or, `paper`, the paper's) and
    the `overrides` that are not None."""
    base = (PAPER_LEARNERS if paper else LEARNERS)[name]
    given = {k: v for k, v in overrides.items() if v is not None}
    config = replace(base, **given)
    allowed = MIMO_SETS if name == "sa-mimo" else MISO_SETS
    if config.actions not in allowed:
        raise ValueError(f"{name} cannot use the {config.actions} action set")
    if not 1 <= config.hold <= MAX_HOLD:
        raise ValueError(f"{name}: hold must be from 1 to {MAX_HOLD} samples, is {config.hold}")
    if config.mimo_update not in MIMO_UPDATES:
        raise ValueError(f"{name}: unknown mimo update '{config.mimo_update}'")
    return config
