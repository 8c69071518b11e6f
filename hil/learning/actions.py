"""Action sets: eq (26) for MISO, eq (27) for MIMO.

Each set lists full speed ahead first: greedy ties (an unvisited state, where
all Q-values still hold their initial value) go to the first action.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ActionSet:
    name: str
    mimo: bool  # two tables, one per motor
    left: np.ndarray  # MISO: duty of the left motor for action k; MIMO: level k
    right: np.ndarray

    @property
    def size(self) -> int:
        return len(self.left)


def _pairs(pairs) -> tuple[np.ndarray, np.ndarray]:
    arr = np.array(pairs, float)
    return arr[:, 0].copy(), arr[:, 1].copy()


# eq (26): [y_l, y_r] in {-1, 0, 1}^2
MISO9 = ActionSet(
    "miso9",
    False,
    *_pairs([(1, 1), (1, 0), (0, 1), (1, -1), (-1, 1), (0, 0), (0, -1), (-1, 0), (-1, -1)]),
)
# the "five modes" of the paper's text: ahead, turn left or right on one
# wheel, spin left or right
MISO5 = ActionSet("miso5", False, *_pairs([(1, 1), (0, 1), (1, 0), (-1, 1), (1, -1)]))
# eq (27): each motor on its own from {1, 0.9, ..., -1}
LEVELS21 = np.round(np.linspace(1.0, -1.0, 21), 10)
MIMO21 = ActionSet("mimo21", True, LEVELS21.copy(), LEVELS21.copy())
# the joint table the paper considered and set aside: one action per pair of
# levels, 21 x 21 = 441 (the text's "421"), (1, 1) first
MIMO441 = ActionSet("mimo441", False, *_pairs([(lv, rv) for lv in LEVELS21 for rv in LEVELS21]))

ACTION_SETS = {a.name: a for a in (MISO9, MISO5, MIMO21, MIMO441)}
# which action sets each kind of learner drives with: the single-control
# learners the pairs of eq (26), the MIMO learner the levels of eq (27)
MISO_SETS = ("miso9", "miso5")
MIMO_SETS = ("mimo21", "mimo441")
