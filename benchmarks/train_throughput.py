"""Training throughput of the batched Q-learning trainer, in agent-steps per second.

    .venv/bin/python benchmarks/train_throughput.py [--episodes 300] [--repeats 5] [--robot paper]

Measures one agent alone, then batches (2, 10, and the reproduction's 50 agents),
each a median of --repeats runs after a warm-up that compiles the kernels. The
speed-up column is the batch's rate over the single agent's, measured in the
same process, which is steadier than the absolute figures on a shared machine.
"""

from __future__ import annotations

import argparse
import statistics
import time

from devices.world.profiles import resolve_profile
from devices.world.tracks import resolve_track
from hil.learning.encoding import StateEncoder
from hil.learning.learners import learner
from hil.learning.trainer import BatchTrainer
from hil.reproduce.run import VARIANTS


def rate(configs, seeds, episodes, profile, track) -> float:
    trainer = BatchTrainer(
        profile, track, configs, seeds, episodes, StateEncoder.for_profile(profile)
    )
    t0 = time.perf_counter()
    trainer.run()
    return trainer.steps.sum() / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--robot", default="paper", help="robot profile (default: paper)")
    args = ap.parse_args()
    profile, track = resolve_profile(args.robot), resolve_track("paper-train")
    mimo = learner("sa-mimo")
    reproduction = [learner(n, actions=a) for _, n, a in VARIANTS for _ in range(10)]
    cases = [
        ("1 agent (sa-mimo)", [mimo], [0]),
        ("2 agents (sa-mimo)", [mimo] * 2, [0, 1]),
        ("10 agents (sa-mimo)", [mimo] * 10, list(range(10))),
        ("50 agents (reproduce --seeds 10)", reproduction, list(range(10)) * len(VARIANTS)),
    ]
    rate(cases[-1][1], cases[-1][2], 20, profile, track)  # compile and warm up
    results = {}
    for name, configs, seeds in cases:
        runs = [rate(configs, seeds, args.episodes, profile, track) for _ in range(args.repeats)]
        results[name] = statistics.median(runs)
    single = results[cases[0][0]]
    print(
        f"training throughput, robot {args.robot}, {args.episodes} episodes on paper-train,"
        f" median of {args.repeats}"
    )
    print(f"{'case':<36} {'agent-steps/s':>14} {'vs 1 agent':>10}")
    for name, value in results.items():
        print(f"{name:<36} {value:>14,.0f} {value / single:>9.2f}x")


if __name__ == "__main__":
    main()
