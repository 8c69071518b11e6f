"""Learning curves: one row per training episode, written as CSV."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hil.files import atomic_write
from hil.rules import END_NAMES

COLUMNS = (
    "episode",
    "score",
    "segments",
    "time_s",
    "end",
    "steps",
    "reward",
    "explored",
    "direction",
    "exploration",
)


@dataclass
class EpisodeLog:
    score: np.ndarray
    segments: np.ndarray
    time_s: np.ndarray
    end: np.ndarray  # codes of hil.rules
    steps: np.ndarray
    reward: np.ndarray  # total reward of the episode
    explored: np.ndarray  # fraction of exploratory actions
    reverse: np.ndarray
    exploration: np.ndarray  # T (annealing) or epsilon during the episode

    def __len__(self) -> int:
        return len(self.score)

    def summary(self, last: int = 100) -> dict:
        tail = slice(max(0, len(self) - last), len(self))
        done = self.end[tail] == 1
        return {
            "episodes": len(self),
            "best_score": float(self.score.max()) if len(self) else None,
            f"last{last}_mean": float(self.score[tail].mean()) if len(self) else None,
            f"last{last}_std": float(self.score[tail].std()) if len(self) else None,
            f"last{last}_complete": float(done.mean()) if len(self) else None,
            f"last{last}_explored": float(self.explored[tail].mean()) if len(self) else None,
        }


def write_curve(log: EpisodeLog, path: Path, direction_names: tuple[str, str]) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for k in range(len(log)):
        w.writerow(
            [
                k + 1,
                f"{log.score[k]:.4f}",
                int(log.segments[k]),
                f"{log.time_s[k]:.2f}",
                END_NAMES[int(log.end[k])],
                int(log.steps[k]),
                f"{log.reward[k]:.4f}",
                f"{log.explored[k]:.4f}",
                direction_names[int(log.reverse[k])],
                f"{log.exploration[k]:.6g}",
            ]
        )
    with atomic_write(path, "w") as f:
        f.write(buf.getvalue())
