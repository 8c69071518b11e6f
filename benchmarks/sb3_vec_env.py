"""Steps per second through Stable-Baselines3's VecEnv API: hil.gym.sb3's
adapter over the native vector environment against SB3's own
make_vec_env("hil.gym:hil/LineFollower-v0", n_envs=N) (a DummyVecEnv of N
single environments on `sim`), in one process, on the same random duties.

    .venv/bin/python benchmarks/sb3_vec_env.py [--envs 16 64] [--steps 2000] [--repeats 5]

Prints, for each N, the median robot-steps per second of --repeats runs of
--steps vector steps through the adapter and a tenth as many (at least 50)
through make_vec_env's, which is that much slower (after a warm-up that
compiles the kernels), and the adapter's rate over make_vec_env's; then the native environment's
own rate (Gymnasium's API, the same loop), which bounds the adapter's. No policy:
the figures are the environments' cost alone, as a learner sees it.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from stable_baselines3.common.env_util import make_vec_env

import hil.gym  # noqa: F401  (registers the id)
from hil.gym.sb3 import LineFollowerSB3VecEnv

TRACK = "paper-train"


def rate(env, n: int, steps: int, seed: int) -> float:
    """Robot-steps per second of `steps` steps of `env` (SB3's API)."""
    rng = np.random.default_rng(seed)
    speed = rng.uniform(0.2, 1.0, (steps, n))
    actions = np.clip(np.stack([speed, speed + rng.normal(0, 0.3, (steps, n))], 2), -1, 1)
    env.reset()
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    return steps * n / (time.perf_counter() - t0)


class NativeSteps:
    """The native vector environment under the same loop: what the adapter costs."""

    def __init__(self, env) -> None:
        self.env = env

    def reset(self):
        return self.env.reset(seed=0)

    def step(self, actions):
        return self.env.step(actions)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, nargs="+", default=[16, 64])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(
        f"{'N':>4} {'adapter steps/s':>16} {'make_vec_env steps/s':>21} {'ratio':>6}"
        f" {'native steps/s':>15}"
    )
    for n in args.envs:
        ours = LineFollowerSB3VecEnv(n, seed=0, track=TRACK)
        theirs = make_vec_env(
            "hil.gym:hil/LineFollower-v0", n_envs=n, seed=0, env_kwargs={"track": TRACK}
        )
        rate(ours, n, 50, 0), rate(theirs, n, 50, 0)  # warm-up
        a = statistics.median(rate(ours, n, args.steps, k) for k in range(args.repeats))
        b = statistics.median(
            rate(theirs, n, max(args.steps // 10, 50), k) for k in range(args.repeats)
        )
        native = statistics.median(
            rate(NativeSteps(ours.native), n, args.steps, k) for k in range(args.repeats)
        )
        print(f"{n:>4} {a:>16,.0f} {b:>21,.0f} {a / b:>5.1f}x {native:>15,.0f}", flush=True)
        ours.close()
        theirs.close()


if __name__ == "__main__":
    main()
