"""hil sweep's engines on this machine: wall time of a small sweep on local
(1 and N workers) and on a local Ray, and the engines' training rates.

    .venv/bin/python benchmarks/sweep_engines.py [--spec docs/examples/sweep-small.toml] [--repeats 3]
    .venv/bin/python benchmarks/sweep_engines.py --rate [--episodes 300]

The first form prints the median wall time of --repeats runs of each engine
(kernels compiled by a warm-up run first) and Ray's overhead over the best
local figure. --rate runs the 50 agents of benchmarks/train_throughput.py's
last case (the five learner variants x 10 seeds) as a sweep with one try
each, on local (1 and N workers) and Ray (N workers), and prints agent-steps
of training per second of the whole sweep's wall time (training, evaluation,
files), and that rate as a share of the bare trainer's on the same agents,
each sweep run paired with a trainer run in this process.
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from devices.world.profiles import resolve_profile
from devices.world.tracks import resolve_track
from hil.learning.learners import learner
from hil.reproduce import VARIANTS
from hil.sweep_engines import run_sweep
from hil.sweep_spec import load_spec
from train_throughput import rate          # the same measure, from the script beside this one

RATE_SPEC = """seeds = 10
episodes = {episodes}
tries = 1
eval_tracks = ["paper-train"]
[[learner]]
name = "eps-miso"
[[learner]]
name = "sa-miso"
[[learner]]
name = "sa-mimo"
[[learner]]
name = "eps-miso"
actions = "miso5"
[[learner]]
name = "sa-miso"
actions = "miso5"
"""


def wall(spec, engine: str, workers: int, batch_size: int = 0) -> tuple[float, object]:
    out = Path(tempfile.mkdtemp(prefix="sweep-bench-"))
    try:
        t0 = time.perf_counter()
        run = run_sweep(spec, out, engine, workers, batch_size=batch_size)
        return time.perf_counter() - t0, run
    finally:
        shutil.rmtree(out)


def trainer_rate(episodes: int) -> float:
    """benchmarks/train_throughput.py's 50-agent case: the trainer alone on
    the same agents, agent-steps per second."""
    configs = [learner(n, actions=a) for _, n, a in VARIANTS for _ in range(10)]
    return rate(configs, list(range(10)) * len(VARIANTS), episodes, resolve_profile("paper"),
                resolve_track("paper-train"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="docs/examples/sweep-small.toml")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rate", action="store_true", help="the local engine's training rate")
    ap.add_argument("--episodes", type=int, default=300)
    args = ap.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} CPUs")
    if args.rate:
        with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
            f.write(RATE_SPEC.format(episodes=args.episodes))
        spec = load_spec(f.name)
        wall(spec, "local", 1)                                   # compile and warm up
        for engine, workers in (("local", 1), ("local", os.cpu_count() or 1),
                                ("ray", os.cpu_count() or 1)):
            # each sweep run paired with a run of the bare trainer on the same
            # agents: the ratio of the two is steady where the machine is not
            runs, ratios = [], []
            for _ in range(args.repeats):
                runs.append(wall(spec, engine, workers))
                steps = sum(r["curve"]["steps"] for r in runs[-1][1].records.values())
                ratios.append(steps / runs[-1][0] / trainer_rate(args.episodes))
            median = statistics.median(t for t, _ in runs)
            print(f"{engine:>5}, {workers} worker(s): 50 agents x {args.episodes} episodes + 1 try"
                  f" each: {median:.1f} s median of {', '.join(f'{t:.1f}' for t, _ in runs)},"
                  f" {steps / median:,.0f} agent-steps/s of training;"
                  f" {statistics.median(ratios):.0%} of the trainer's own rate"
                  f" (median of {', '.join(f'{r:.0%}' for r in ratios)})")
        os.unlink(f.name)
    else:
        spec = load_spec(args.spec)
        wall(spec, "local", 1)
        cases = [("local", 1), ("local", os.cpu_count() or 1), ("ray", os.cpu_count() or 1)]
        medians = {}
        for engine, workers in cases:
            times = [wall(spec, engine, workers)[0] for _ in range(args.repeats)]
            medians[(engine, workers)] = statistics.median(times)
            print(f"{engine:>5}, {workers} worker(s): median {medians[(engine, workers)]:.2f} s"
                  f" of {', '.join(f'{t:.2f}' for t in times)}")
        local = min(v for (e, _), v in medians.items() if e == "local")
        ray = medians[cases[-1]]
        print(f"Ray's overhead over the best local run: {ray - local:+.2f} s")
    print(f"load average after: {os.getloadavg()[0]:.2f} (1 min)")


if __name__ == "__main__":
    main()
