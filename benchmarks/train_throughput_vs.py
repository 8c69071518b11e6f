"""Training throughput against another checkout, the two running at the same time on the same processors.

    .venv/bin/python benchmarks/train_throughput_vs.py BASELINE_DIR [--python PY] [--rounds 5]
        [--agents 1 50] [--episodes 300] [--repeats 15] [--robot paper-real]

BASELINE_DIR is a checkout of the code to compare with (`git worktree add
/tmp/base 76c42c8`), with its own environment (`python -m venv .venv &&
.venv/bin/pip install -e .`; --python names another interpreter). Run one
after the other on a shared machine, the rates moved by up to 2x with the
load. Here each round starts this checkout and the baseline together, pinned
to the same processors (the first one for a single agent, all of them for a
batch), so whatever else the machine does takes its share from both alike;
the round's ratio is this checkout's median rate over the baseline's, and the
median of the rounds' ratios is quoted.

Each side trains N sa-mimo agents for --episodes on paper-train, --repeats
times after a warm-up that compiles the kernels, and reports its median
agent-steps per second. The side script imports by either layout of the
packages (this one, or 76c42c8's devices/robot.py and devices/tracks/).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def side(agents: int, episodes: int, repeats: int, robot: str) -> None:
    """In a child process, with its checkout first on the path: print the median rate."""
    import time

    try:
        from devices.world.profiles import resolve_profile
        from devices.world.tracks import resolve_track
    except ImportError:  # 76c42c8's layout
        from devices.robot import resolve_profile
        from devices.tracks import resolve_track
    from hil.learning.encoding import StateEncoder
    from hil.learning.learners import learner
    from hil.learning.trainer import BatchTrainer

    profile, track = resolve_profile(robot), resolve_track("paper-train")
    configs, seeds = [learner("sa-mimo")] * agents, list(range(agents))

    def rate(n_episodes: int) -> float:
        trainer = BatchTrainer(
            profile, track, configs, seeds, n_episodes, StateEncoder.for_profile(profile)
        )
        t0 = time.perf_counter()
        trainer.run()
        return trainer.steps.sum() / (time.perf_counter() - t0)

    rate(20)  # compile and warm up, then wait for the other side
    print("ready", flush=True)
    sys.stdin.readline()
    print(statistics.median(rate(episodes) for _ in range(repeats)), flush=True)


def start(tree: Path, python: str, agents: int, args, cpus: list[int]) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(tree), "NUMBA_NUM_THREADS": str(len(cpus))}
    code = (
        f"import os, sys; os.sched_setaffinity(0, {cpus!r}); sys.path.insert(0, {str(tree)!r});"
        f" sys.path.insert(0, {str(ROOT / 'benchmarks')!r}); import train_throughput_vs as t;"
        f" t.side({agents}, {args.episodes}, {args.repeats}, {args.robot!r})"
    )
    return subprocess.Popen(
        [python, "-c", code],
        cwd=tree,
        env=env,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def race(sides: list[tuple[str, subprocess.Popen]]) -> list[float]:
    """Both sides compiled and warm, start their timed runs together; their rates."""
    for name, proc in sides:
        if proc.stdout.readline().strip() != "ready":
            fail(name, proc)
    for _, proc in sides:
        proc.stdin.write("go\n")
        proc.stdin.flush()
    rates = []
    for name, proc in sides:
        out, _ = proc.communicate()
        if proc.returncode != 0:
            fail(name, proc)
        rates.append(float(out.split()[-1]))
    return rates


def fail(name: str, proc: subprocess.Popen) -> None:
    proc.kill()
    _, err = proc.communicate()
    sys.exit(f"train_throughput_vs: the {name} side failed:\n{err.strip()}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("baseline", type=Path, help="a checkout of the code to compare with")
    ap.add_argument(
        "--python", help="the baseline's interpreter (default: BASELINE/.venv/bin/python)"
    )
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--agents", type=int, nargs="+", default=[1, 50])
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--robot", default="paper-real", help="robot profile (default: paper-real)")
    args = ap.parse_args()
    base = args.baseline.resolve()
    python = args.python or str(base / ".venv" / "bin" / "python")
    if not Path(python).exists():
        sys.exit(
            f"train_throughput_vs: no interpreter at {python}: make the baseline's environment"
            " (python -m venv .venv && .venv/bin/pip install -e .) or give --python"
        )
    allowed = sorted(os.sched_getaffinity(0))
    print(
        f"training throughput, robot {args.robot}, {args.episodes} episodes on paper-train,"
        f" this checkout against {base}, run together; {args.rounds} rounds"
    )
    for agents in args.agents:
        cpus = allowed[:1] if agents == 1 else allowed
        ratios = []
        for k in range(args.rounds):
            a, b = race(
                [
                    ("this checkout's", start(ROOT, sys.executable, agents, args, cpus)),
                    ("baseline's", start(base, python, agents, args, cpus)),
                ]
            )
            ratios.append(a / b)
            print(
                f"  {agents} agent(s), round {k + 1}: {a:,.0f} against {b:,.0f} agent-steps/s:"
                f" {a / b:.3f}x",
                flush=True,
            )
        print(
            f"{agents} agent(s): median {statistics.median(ratios):.3f}x"
            f" (rounds {min(ratios):.3f}-{max(ratios):.3f})",
            flush=True,
        )


if __name__ == "__main__":
    main()
