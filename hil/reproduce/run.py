"""The paper's experiment end to end: Fig. 6 and Table II.

Three learners x K seeds are trained for 2000 episodes on `paper-train` in one
batch; P and PD drive the same number of episodes for the baseline curves;
then every controller runs the five-try protocol on `paper-complex`, all of
them in one batch on the batched simulator (hil.eval.batch_tries).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from devices.world.profiles import RobotProfile
from devices.world.sim.batch import BatchSim
from devices.world.tracks import Track
from hil.controllers.pd import make_p, make_pd
from hil.eval.batch_episode import run_batch
from hil.eval.batch_tries import evaluate_batch
from hil.judge import EpisodeResult
from hil.learning.agent_file import Agent
from hil.learning.curves import EpisodeLog
from hil.learning.encoding import StateEncoder
from hil.learning.learners import learner
from hil.learning.trainer import BatchTrainer
from hil.rules import EpisodeRules

# (label, learner, action set): the paper's three learners, and the two MISO
# learners again with the "five modes" of its text
VARIANTS = (
    ("eps-miso", "eps-miso", "miso9"),
    ("sa-miso", "sa-miso", "miso9"),
    ("sa-mimo", "sa-mimo", None),
    ("eps-miso-5", "eps-miso", "miso5"),
    ("sa-miso-5", "sa-miso", "miso5"),
)
LEARNER_ORDER = tuple(v[0] for v in VARIANTS)
# Table II of the paper: the best score of five tries on its complex path
PAPER_TABLE_II = {"p": 317.72, "eps-miso": 314.36, "sa-miso": 314.53, "sa-mimo": 318.26}
PAPER_ROW = {
    "p": "p",
    "eps-miso": "eps-miso",
    "sa-miso": "sa-miso",
    "sa-mimo": "sa-mimo",
    "eps-miso-5": "eps-miso",
    "sa-miso-5": "sa-miso",
}
PAPER_LABELS = {
    "p": "P controlled",
    "eps-miso": "epsilon-greedy Q-learning single controlled",
    "sa-miso": "SA-based Q-learning single controlled",
    "sa-mimo": "SA-based Q-learning double controlled",
    "pd": "PD (not in the paper)",
}


@dataclass
class ControllerRun:
    name: str  # eps-miso, sa-miso, sa-mimo, p, pd
    seed: int | None
    curve: np.ndarray  # score per training episode (baselines: per episode driven)
    complete: np.ndarray  # bool per episode
    explored: np.ndarray  # fraction of exploratory actions per episode
    tries: list[EpisodeResult] = field(default_factory=list)
    agent: Agent | None = None
    log: EpisodeLog | None = None

    @property
    def best_of_five(self) -> float:
        return max(t.score for t in self.tries)


@dataclass
class Reproduction:
    seeds: list[int]
    episodes: int
    runs: list[ControllerRun]
    timings: dict
    settings: dict

    def of(self, name: str) -> list[ControllerRun]:
        return [r for r in self.runs if r.name == name]


def baseline_curve(profile: RobotProfile, track: Track, make, episodes: int, seed: int):
    """A fixed controller over `episodes` episodes in random directions, in one batch."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 99]))
    reverse = rng.random(episodes) < 0.5
    sim = BatchSim(profile, track, n=episodes, seed=seed)
    res = run_batch(
        sim, make(profile.ts_s, n=episodes), EpisodeRules.for_run(track, profile), reverse
    )
    return res.score, res.end == 1


def reproduce(
    profile: RobotProfile,
    train_track: Track,
    eval_track: Track,
    seeds: list[int],
    episodes: int = 2000,
    tries: int = 5,
    eval_seed: int = 0,
    encoder: StateEncoder | None = None,
    progress=None,
    on_stage=None,
    paper_defaults: bool = False,
) -> Reproduction:
    """The experiment; the learners with the chosen settings (docs/learning.md),
    or with `paper_defaults` the paper's (Table I's alpha, ...)."""
    encoder = encoder or StateEncoder.for_profile(profile)
    stage = on_stage or (lambda text: None)
    timings = {}
    t0 = time.perf_counter()
    presets = {
        label: learner(name, paper=paper_defaults, actions=actions)
        for label, name, actions in VARIANTS
    }
    configs = [presets[label] for label, _, _ in VARIANTS for _ in seeds]
    labels = [label for label, _, _ in VARIANTS for _ in seeds]
    all_seeds = [s for _ in VARIANTS for s in seeds]
    stage(
        f"training {len(configs)} agents ({len(VARIANTS)} learners x {len(seeds)} seeds)"
        f" for {episodes} episodes on {train_track.name}"
    )
    trainer = BatchTrainer(profile, train_track, configs, all_seeds, episodes, encoder)
    trainer.run(progress)
    timings["train_s"] = time.perf_counter() - t0
    meta = {"track": train_track.name, "robot": profile.name, "encoder": encoder.describe()}
    runs = []
    for i, (label, seed) in enumerate(zip(labels, all_seeds)):
        log = trainer.curve(i)
        runs.append(
            ControllerRun(
                label,
                seed,
                log.score,
                log.end == 1,
                log.explored,
                agent=trainer.agent(i, meta),
                log=log,
            )
        )
    t1 = time.perf_counter()
    stage(f"driving P and PD for {episodes} episodes each on {train_track.name}")
    for name, make in (("p", make_p), ("pd", make_pd)):
        curve, complete = baseline_curve(profile, train_track, make, episodes, seeds[0])
        runs.append(ControllerRun(name, None, curve, complete, np.zeros(episodes)))
    timings["baselines_s"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    stage(f"five-try evaluation of {len(runs)} controllers on {eval_track.name}")
    # every controller's tries in one batch: the scores of `hil eval --device sim`
    controllers = [
        run.agent
        if run.agent is not None
        else (make_p if run.name == "p" else make_pd)(profile.ts_s)
        for run in runs
    ]
    rules = EpisodeRules.for_run(eval_track, profile)
    for run, tried in zip(
        runs, evaluate_batch(controllers, profile, eval_track, rules, tries, eval_seed)
    ):
        run.tries = tried
    timings["evaluate_s"] = time.perf_counter() - t2
    timings["total_s"] = time.perf_counter() - t0
    settings = {
        "robot": profile.name,
        "kinematics": profile.motion,
        "train_track": train_track.name,
        "eval_track": eval_track.name,
        "episodes": episodes,
        "tries": tries,
        "eval_seed": eval_seed,
        "encoder": encoder.describe(),
        "defaults": "paper" if paper_defaults else "chosen",
        "learners": {
            label: {
                "actions": c.actions,
                "exploration": c.exploration(),
                "alpha": c.alpha,
                "gamma": c.gamma,
                "q_init": c.q_init,
                "hold": c.hold,
                "mimo_update": c.mimo_update,
            }
            for label, c in presets.items()
        },
    }
    return Reproduction(list(seeds), episodes, runs, timings, settings)
