"""The line follower's observation and action spaces (docs/gym.md), and the
conversions between them and the bench's arrays, for N robots at once (the
single environment is N = 1).

Observations: "bits" (the default) is what every device sends in a frame,
the sensor bits then the two marker bits, MultiBinary(count + 2); "dict" adds
the judge's error e (held at its last value while the line is lost) and
whether any sensor sees the line, which a frame alone does not say once the
line is lost.

Actions: "duties" is the bench's own command, the two duties in [-1, 1]; an
action set of hil.learning.actions (miso9, miso5: Discrete over the pairs of
eq (26); mimo21: MultiDiscrete, one level of eq (27) per motor) is what the
Q-learners choose from.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from hil.learning.actions import ACTION_SETS

OBSERVATIONS = ("bits", "dict")
ACTIONS = ("duties", *ACTION_SETS)


def check_choice(what: str, value: str, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise ValueError(f"unknown {what} '{value}' (expected one of {', '.join(choices)})")
    return value


def observation_space(kind: str, count: int, e_max: float) -> spaces.Space:
    """The space of one robot's observation: `count` sensors, the array's
    largest error `e_max` (rad)."""
    if check_choice("observation", kind, OBSERVATIONS) == "bits":
        return spaces.MultiBinary(count + 2)
    return spaces.Dict(
        {
            "sensors": spaces.MultiBinary(count),
            "markers": spaces.MultiBinary(2),
            "error": spaces.Box(-e_max, e_max, shape=(1,), dtype=np.float64),
            "seen": spaces.Discrete(2),
        }
    )


def observe(
    kind: str, sensors: np.ndarray, markers: np.ndarray, error: np.ndarray, seen: np.ndarray
):
    """N robots' observations, batched as gymnasium.vector batches the space:
    (N, count) bool sensors, (N, 2) bool markers, (N,) error and seen."""
    if kind == "bits":
        return np.concatenate([sensors, markers], axis=1).astype(np.int8)
    return {
        "sensors": sensors.astype(np.int8),
        "markers": markers.astype(np.int8),
        "error": np.asarray(error, np.float64).reshape(-1, 1).copy(),
        "seen": np.asarray(seen, np.int64).copy(),
    }


def row(observation, i: int):
    """Robot i's observation out of a batch."""
    if isinstance(observation, dict):
        return {k: v[i] for k, v in observation.items()}
    return observation[i]


def action_space(kind: str) -> spaces.Space:
    if check_choice("actions", kind, ACTIONS) == "duties":
        # float64: the bench's controllers compute duties in float64 and the wire
        # carries them to 1e-4; a float32 action would round some differently
        return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)
    chosen = ACTION_SETS[kind]
    if chosen.mimo:
        return spaces.MultiDiscrete([chosen.size, chosen.size])
    return spaces.Discrete(chosen.size)


def duties(kind: str, actions, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The (N,) left and right duties that N robots' actions command, before
    the wire's quantisation; a ValueError names an action outside the space."""
    if kind == "duties":
        a = np.asarray(actions, float).reshape(n, 2)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"duties must be finite numbers, got {a.tolist()}")
        return a[:, 0].copy(), a[:, 1].copy()
    chosen = ACTION_SETS[kind]
    shape = (n, 2) if chosen.mimo else (n,)
    a = np.asarray(actions).reshape(shape)
    if not np.issubdtype(a.dtype, np.integer) or a.min() < 0 or a.max() >= chosen.size:
        raise ValueError(f"{kind} actions are integers 0..{chosen.size - 1}, got {a.tolist()}")
    if chosen.mimo:
        return chosen.left[a[:, 0]], chosen.right[a[:, 1]]
    return chosen.left[a], chosen.right[a]
