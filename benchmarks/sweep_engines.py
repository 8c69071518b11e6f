"""hil sweep's engines on this machine: wall time of a small sweep on local
(1 and N workers) and on a local Ray, and the engines' training rates.

    .venv/bin/python benchmarks/sweep_engines.py [--spec docs/examples/sweep-small.toml] [--repeats 3]
    .venv/bin/python benchmarks/sweep_engines.py --rate [--episodes 300]
    .venv/bin/python benchmarks/sweep_engines.py --cli [--cold] [--spec ...] [--repeats 5]
    .venv/bin/python benchmarks/sweep_engines.py --ray-phases [--repeats 3]

The first form prints the median wall time of --repeats runs of each engine
(kernels compiled by a warm-up run first) and Ray's overhead over the best
local figure. --rate runs the 50 agents of benchmarks/train_throughput.py's
last case (the five learner variants x 10 seeds) as a sweep with one try
each, on local (1 and N workers) and Ray (N workers), and prints agent-steps
of training per second of the whole sweep's wall time (training, evaluation,
files), and that rate as a share of the bare trainer's on the same agents,
each sweep run paired with a trainer run in this process.
--cli runs the command itself, `hil sweep SPEC --engine E` as a user types
it, from the checkout's folder (where Ray once imported the checkout's hil
rather than the driver's, issue 29), local and Ray in turn: its wall time,
each run a new process (and a new Ray), the kernels in the cache ("warm");
with --cold, first one run of each with an empty numba cache of its own.
Ray's throughput as a share of local's is local's median over Ray's.
--ray-phases times what Ray costs a sweep before and after its batches:
starting Ray (the sweep's ray_session), its two workers' first tasks (a
worker process started, hil imported), and stopping Ray.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from train_throughput import rate  # the same measure, from the script beside this one

from devices.world.profiles import resolve_profile
from devices.world.tracks import resolve_track
from hil.learning.learners import learner
from hil.reproduce.run import VARIANTS
from hil.sweep.engines import ray_session, run_sweep
from hil.sweep.spec import load_spec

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


CHECKOUT = Path(__file__).resolve().parents[1]


def command_wall(spec: str, engine: str, cache: Path | None = None) -> float:
    """`hil sweep SPEC --engine ENGINE` run from the checkout's folder, its
    wall time; with `cache`, numba's cache folder (for it and its workers)."""
    env = dict(os.environ, **({"NUMBA_CACHE_DIR": str(cache)} if cache else {}))
    out = Path(tempfile.mkdtemp(prefix="sweep-bench-"))
    try:
        t0 = time.perf_counter()
        run = subprocess.run(
            [
                str(Path(sys.executable).with_name("hil")),
                "sweep",
                spec,
                "--engine",
                engine,
                "--out",
                str(out / "sweep"),
            ],
            cwd=CHECKOUT,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        if run.returncode != 0:
            raise SystemExit(
                f"hil sweep --engine {engine} failed ({run.returncode}):\n{run.stderr}"
            )
        return time.perf_counter() - t0
    finally:
        shutil.rmtree(out)


def cli(spec: str, repeats: int, cold: bool) -> None:
    engines = ("local", "ray")
    if cold:
        for engine in engines:
            with tempfile.TemporaryDirectory(prefix="numba-cold-") as empty:
                t = command_wall(spec, engine, Path(empty))
                print(f"{engine:>5}, cold (an empty numba cache): {t:.1f} s", flush=True)
    command_wall(spec, "local")  # the kernels in this source's cache
    times: dict[str, list[float]] = {e: [] for e in engines}
    for _ in range(repeats):  # in turn: both see the same load
        for engine in engines:
            times[engine].append(command_wall(spec, engine))
    median = {e: statistics.median(t) for e, t in times.items()}
    for engine in engines:
        print(
            f"{engine:>5}, warm: median {median[engine]:.2f} s of"
            f" {', '.join(f'{t:.2f}' for t in times[engine])}"
        )
    print(
        f"Ray's throughput: {median['local'] / median['ray']:.0%} of local's"
        f" (Ray {median['ray'] - median['local']:+.2f} s)"
    )


def ray_phases(repeats: int) -> None:
    import ray

    from hil.sweep import ray_workers

    phases: dict[str, list[float]] = {"start": [], "first tasks": [], "stop": []}
    for _ in range(repeats):
        t0 = time.perf_counter()
        with ray_session(os.cpu_count() or 1, None) as cpus:
            t1 = time.perf_counter()
            ray.get([ray.remote(ray_workers.here).remote() for _ in range(cpus)])
            t2 = time.perf_counter()
        phases["start"].append(t1 - t0)
        phases["first tasks"].append(t2 - t1)
        phases["stop"].append(time.perf_counter() - t2)
    for name, times in phases.items():
        print(
            f"Ray {name}: median {statistics.median(times):.2f} s of"
            f" {', '.join(f'{t:.2f}' for t in times)}"
        )


def trainer_rate(episodes: int) -> float:
    """benchmarks/train_throughput.py's 50-agent case: the trainer alone on
    the same agents, agent-steps per second."""
    configs = [learner(n, actions=a) for _, n, a in VARIANTS for _ in range(10)]
    return rate(
        configs,
        list(range(10)) * len(VARIANTS),
        episodes,
        resolve_profile("paper"),
        resolve_track("paper-train"),
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="docs/examples/sweep-small.toml")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rate", action="store_true", help="the local engine's training rate")
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--cli", action="store_true", help="the command from the checkout's folder")
    ap.add_argument(
        "--cold", action="store_true", help="--cli: first a run of each on an empty cache"
    )
    ap.add_argument("--ray-phases", action="store_true", help="Ray's start, first tasks and stop")
    args = ap.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} CPUs")
    if args.ray_phases:
        ray_phases(args.repeats)
    elif args.cli:
        cli(args.spec, args.repeats, args.cold)
    elif args.rate:
        with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
            f.write(RATE_SPEC.format(episodes=args.episodes))
        spec = load_spec(f.name)
        wall(spec, "local", 1)  # compile and warm up
        for engine, workers in (
            ("local", 1),
            ("local", os.cpu_count() or 1),
            ("ray", os.cpu_count() or 1),
        ):
            # each sweep run paired with a run of the bare trainer on the same
            # agents: the ratio of the two is steady where the machine is not
            runs, ratios = [], []
            for _ in range(args.repeats):
                runs.append(wall(spec, engine, workers))
                steps = sum(r["curve"]["steps"] for r in runs[-1][1].records.values())
                ratios.append(steps / runs[-1][0] / trainer_rate(args.episodes))
            median = statistics.median(t for t, _ in runs)
            print(
                f"{engine:>5}, {workers} worker(s): 50 agents x {args.episodes} episodes + 1 try"
                f" each: {median:.1f} s median of {', '.join(f'{t:.1f}' for t, _ in runs)},"
                f" {steps / median:,.0f} agent-steps/s of training;"
                f" {statistics.median(ratios):.0%} of the trainer's own rate"
                f" (median of {', '.join(f'{r:.0%}' for r in ratios)})"
            )
        os.unlink(f.name)
    else:
        spec = load_spec(args.spec)
        wall(spec, "local", 1)
        cases = [("local", 1), ("local", os.cpu_count() or 1), ("ray", os.cpu_count() or 1)]
        medians = {}
        for engine, workers in cases:
            times = [wall(spec, engine, workers)[0] for _ in range(args.repeats)]
            medians[(engine, workers)] = statistics.median(times)
            print(
                f"{engine:>5}, {workers} worker(s): median {medians[(engine, workers)]:.2f} s"
                f" of {', '.join(f'{t:.2f}' for t in times)}"
            )
        local = min(v for (e, _), v in medians.items() if e == "local")
        ray = medians[cases[-1]]
        print(f"Ray's overhead over the best local run: {ray - local:+.2f} s")
    print(f"load average after: {os.getloadavg()[0]:.2f} (1 min)")


if __name__ == "__main__":
    main()
