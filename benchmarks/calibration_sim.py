"""The price of one of hil calibrate's simulations, compiled against the
per-frame loop it replaced.

A fit asks for a few hundred batches of simulated tries (hil.calibration.
simulate.simulate_tries: every logged try, --replicas times, on a candidate
profile). Each batch runs each try whole in one compiled function. The
baseline is the loop it replaced: hil.eval.batch_episode.run_batch, a Python call
per frame (the PD controller, the simulator's step, the judge, a watcher
copying the judge's arrays), on the same tries. Both run in turn in one
process, after a warm-up; the figure is the median of the per-batch ratios.

    .venv/bin/python benchmarks/calibration_sim.py [--tries 9] [--replicas 8] [--repeats 7]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from devices.world.profiles import resolve_profile
from devices.world.sim.batch import BatchSim
from devices.world.tracks import resolve_track
from hil.calibration.logged import Gains, LoggedTry
from hil.calibration.simulate import simulate_tries
from hil.controllers.pd import PDController
from hil.eval.batch_episode import run_batch
from hil.rules import EpisodeRules


def per_frame_loop(profile, track, rules, tries, replicas, seed=0) -> None:
    n = len(tries) * replicas
    who = np.repeat(np.arange(len(tries)), replicas)
    g = [tries[k].gains for k in who]
    pd = PDController(
        "baseline", [x.base for x in g], [x.kp for x in g], [x.kd for x in g], profile.ts_s, n
    )
    rows = []

    def watch(state) -> None:  # what the replaced simulate_tries kept of every frame
        j = state.judge
        rows.append((j.segments.copy(), j.t.copy(), j.error.copy(), j.seen.copy(), j.end.copy()))

    reverse = np.array([tries[k].reverse for k in who])
    run_batch(
        BatchSim(profile, track, n=n, seed=seed), pd, rules, reverse, watch=watch, truth=False
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--tries", type=int, default=9, help="logged tries (default: 9)")
    p.add_argument("--replicas", type=int, default=8, help="simulated per try (default: 8)")
    p.add_argument("--repeats", type=int, default=7, help="timed batches of each (default: 7)")
    args = p.parse_args()
    profile, track = resolve_profile("paper-real"), resolve_track("paper-train")
    rules = EpisodeRules.for_run(track, profile, judge="markers")
    laws = [Gains("p", 0.5, 3.0, 0.0), Gains("p", 0.7, 3.0, 0.0), Gains("pd", 0.6, 3.0, 0.005)]
    tries = [
        LoggedTry(Path("-"), (1, k), laws[k % 3], bool(k % 2), None) for k in range(args.tries)
    ]
    compiled = lambda: simulate_tries(profile, track, rules, tries, args.replicas)  # noqa: E731
    baseline = lambda: per_frame_loop(profile, track, rules, tries, args.replicas)  # noqa: E731
    compiled(), baseline()  # compile and warm up
    times = {"compiled": [], "per-frame loop": []}
    for _ in range(args.repeats):
        for name, run in (("per-frame loop", baseline), ("compiled", compiled)):
            t0 = time.perf_counter()
            run()
            times[name].append(time.perf_counter() - t0)
    ratios = [b / c for b, c in zip(times["per-frame loop"], times["compiled"])]
    n = args.tries * args.replicas
    for name, ts in times.items():
        print(f"{name}: median {statistics.median(ts) * 1000:.0f} ms per batch of {n} tries")
    print(f"compiled is {statistics.median(ratios):.1f}x faster (median of {args.repeats} ratios)")


if __name__ == "__main__":
    main()
