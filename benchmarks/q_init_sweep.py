"""Why the learners start from Q = 50: a sweep of the initial Q-value.

    .venv/bin/python benchmarks/q_init_sweep.py [--seeds 6] [--episodes 2000]

Trains the three learners with each initial value and prints, per learner, the
mean score of the last 100 episodes, the fraction of them completed and the
fraction of exploratory actions. Quoted in docs/learning.md.
"""

from __future__ import annotations

import argparse

from devices.world.profiles import default_profile
from devices.world.tracks import resolve_track
from hil.learning.encoding import StateEncoder
from hil.learning.learners import learner
from hil.learning.trainer import BatchTrainer

NAMES = ("eps-miso", "sa-miso", "sa-mimo")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--episodes", type=int, default=2000)
    ap.add_argument("--values", default="0,25,50,100")
    args = ap.parse_args()
    profile, track = default_profile(), resolve_track("paper-train")
    k = args.seeds
    print("| initial Q | " + " | ".join(NAMES) + " |")
    print("| --- |" + " --- |" * len(NAMES))
    for q0 in (float(v) for v in args.values.split(",")):
        configs = [learner(n, q_init=q0) for n in NAMES for _ in range(k)]
        trainer = BatchTrainer(
            profile,
            track,
            configs,
            list(range(k)) * len(NAMES),
            args.episodes,
            StateEncoder.for_profile(profile),
        )
        trainer.run()
        cells = []
        for j in range(len(NAMES)):
            logs = [trainer.curve(j * k + s) for s in range(k)]
            mean = sum(l.score[-100:].mean() for l in logs) / k
            done = sum((l.end[-100:] == 1).mean() for l in logs) / k
            explored = sum(l.explored[-100:].mean() for l in logs) / k
            cells.append(f"{mean:.2f}, {100 * done:.0f}% complete, {100 * explored:.1f}% explored")
        print(f"| {q0:g} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
