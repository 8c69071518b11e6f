"""Wall time of `hil reproduce --seeds 10` (the paper's whole experiment).

    .venv/bin/python benchmarks/reproduce_wall.py [--repeats 3] [--seeds 10]

Runs the command in a fresh process --repeats times after one warm-up run
(which fills numba's compile cache, as any second use on a machine would),
and prints the median and the stage times the command reports. As a
same-process baseline it also times `hil eval --tries 5` (PD on paper-complex)
so the figure can be read as a multiple of the quickstart's main job.
The machine's load average (1 min) before and after is printed with it: on a
shared machine, a figure taken under load says little without it.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time


def timed(cmd: list[str]) -> tuple[float, str]:
    t0 = time.perf_counter()
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return time.perf_counter() - t0, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seeds", type=int, default=10)
    args = ap.parse_args()
    load_before = os.getloadavg()[0]
    hil = [sys.executable, "-m", "hil"]
    with tempfile.TemporaryDirectory() as tmp:
        cmd = hil + ["reproduce", "--seeds", str(args.seeds), "--json", "--force", "--out", tmp]
        timed(cmd)
        walls, stages = [], []
        for _ in range(args.repeats):
            wall, out = timed(cmd)
            walls.append(wall)
            stages.append(json.loads(out)["timings_s"])
    evals = [timed(hil + ["eval", "--tries", "5"])[0] for _ in range(args.repeats)]
    med = statistics.median(walls)
    print(
        f"hil reproduce --seeds {args.seeds}: median {med:.1f} s over {args.repeats} runs"
        f" (runs: {', '.join(f'{w:.1f}' for w in walls)})"
    )
    for key in ("train_s", "baselines_s", "evaluate_s"):
        print(f"  {key:<12} median {statistics.median(s[key] for s in stages):.1f} s")
    base = statistics.median(evals)
    print(f"hil eval --tries 5: median {base:.2f} s; reproduce = {med / base:.0f}x that")
    print(
        f"load average (1 min): {load_before:.2f} before, {os.getloadavg()[0]:.2f} after"
        f" on {os.cpu_count()} cores"
    )


if __name__ == "__main__":
    main()
