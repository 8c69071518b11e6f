"""The paper's three learners, and their defaults."""
from __future__ import annotations

from dataclasses import dataclass, replace

from hil.learning.actions import ACTION_SETS


@dataclass(frozen=True)
class LearnerConfig:
    name: str                 # eps-miso, sa-miso, sa-mimo
    actions: str              # miso9, miso5, mimo21
    annealing: bool           # simulated annealing (Algorithm 2) or epsilon-greedy
    alpha: float = 0.01       # Table I
    gamma: float = 0.99       # Table I
    epsilon: float = 0.1
    beta: float = 0.05
    q_init: float = 50.0      # initial Q(s, a): optimistic, half the largest return (docs/learning.md)

    @property
    def action_set(self):
        return ACTION_SETS[self.actions]

    def exploration(self) -> str:
        return f"SA beta {self.beta:g}" if self.annealing else f"epsilon {self.epsilon:g}"


LEARNERS = {
    "eps-miso": LearnerConfig("eps-miso", "miso9", annealing=False),
    "sa-miso": LearnerConfig("sa-miso", "miso9", annealing=True),
    "sa-mimo": LearnerConfig("sa-mimo", "mimo21", annealing=True),
}


def learner(name: str, **overrides) -> LearnerConfig:
    base = LEARNERS[name]
    given = {k: v for k, v in overrides.items() if v is not None}
    config = replace(base, **given)
    if config.action_set.mimo != (name == "sa-mimo"):
        raise ValueError(f"{name} cannot use the {config.actions} action set")
    return config
