"""Training inside the terminal UI against `hil train`'s loop, same process.

    .venv/bin/python benchmarks/tui_training.py [--repeats 3] [--episodes 2000]

The UI trains with the same BatchTrainer, reporting ten times a second and
redrawing its views; the figure is the trainer's own agent-steps per second.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import time

from devices.world.profiles import default_profile
from devices.world.tracks import resolve_track
from hil.learning.encoding import StateEncoder
from hil.learning.learners import learner
from hil.learning.trainer import BatchTrainer
from tui.app import BenchApp


def plain(episodes: int) -> float:
    profile, track = default_profile(), resolve_track("paper-train")
    trainer = BatchTrainer(
        profile, track, [learner("sa-mimo")], [0], episodes, StateEncoder.for_profile(profile)
    )
    t0 = time.perf_counter()
    trainer.run(lambda p: None)
    return trainer.steps.sum() / (time.perf_counter() - t0)


def in_tui(episodes: int) -> float:
    app = BenchApp(
        default_profile(),
        resolve_track("paper-train"),
        "pd",
        "sim",
        learner="sa-mimo",
        episodes=episodes,
    )

    async def session():
        async with app.run_test(size=(100, 30)) as pilot:
            await pilot.press("t")
            while app.state != "trained":
                await pilot.pause(0.05)

    asyncio.run(session())
    return app.train_progress.steps_per_s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--episodes", type=int, default=2000)
    args = ap.parse_args()
    plain(50), in_tui(50)  # compile and warm up
    # alternate the two, so that load from elsewhere on the machine falls on both
    pairs = [(plain(args.episodes), in_tui(args.episodes)) for _ in range(args.repeats)]
    base = statistics.median(p for p, _ in pairs)
    tui = statistics.median(t for _, t in pairs)
    print(
        f"hil train loop: {base:,.0f} agent-steps/s; inside the TUI: {tui:,.0f}"
        f" ({tui / base:.2f}x, target 0.80x); sa-mimo, {args.episodes} episodes, median of"
        f" {args.repeats}"
    )


if __name__ == "__main__":
    main()
