"""`hil train`: Q-learning on the batched simulator."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from hil import plots
from hil.commands.train_device import train_device_command
from hil.errors import UsageError
from hil.files import check_writable
from hil.learning.encoding import StateEncoder
from hil.learning.learners import LEARNERS
from hil.learning.trainer import Progress
from hil.options import setup
from hil.options.arguments import (
    DEFAULT_TRACK,
    MAX_AGENT_EPISODES,
    MAX_BUCKETS,
    MAX_EPISODES,
    MAX_SEEDS,
    TRAINING_TRACK,
    add_judge_option,
    add_operator_wait_option,
    add_robot_options,
    check_batch,
    count,
    device_help,
    device_spec,
    training_track,
)
from hil.options.learner import add_learner_options
from hil.options.log import add_live_options, add_log_options, open_log, records
from hil.progress import ProgressDisplay
from hil.train import run as training_run
from hil.train.run import AUTO_MIN_EVERY, AUTO_SAMPLES, DEFAULT_LOG_FRAMES
from hil.train.save import save_training


def output_paths(out: str | None, controller: str, seeds: list[int]) -> list[Path]:
    if out is None:
        return [Path(f"{controller}-s{s}.npz") for s in seeds]
    path = Path(out)
    if path.suffix != ".npz":
        raise UsageError(f"--out {out}: agent files end in .npz")
    if len(seeds) == 1:
        return [path]
    return [path.with_name(f"{path.stem}-s{s}.npz") for s in seeds]


def train_command(args) -> int:
    profile = setup.robot(args.robot, args.model)
    track = setup.track(training_track(args))
    config = setup.learner(
        args.controller,
        paper=args.paper_defaults,
        actions=args.actions,
        epsilon=args.epsilon,
        beta=args.beta,
        alpha=args.alpha,
        gamma=args.gamma,
        q_init=args.q_init,
        hold=args.hold,
        mimo_update=args.mimo_update,
    )
    if args.device is not None:
        return train_device_command(args, profile, track, config)
    for flag, given in (
        ("--resume", args.resume),
        ("--init", args.init),
        ("--schedule-from", args.schedule_from),
    ):
        if given:
            raise UsageError(f"{flag} is for training on a device (--device)")
    encoder = StateEncoder.for_profile(profile, buckets=args.buckets, previous=args.previous)
    seeds = [args.seed + k for k in range(args.seeds)]
    paths = output_paths(args.out, args.controller, seeds)
    for p in paths:
        check_writable(p, args.force)
        check_writable(p.with_suffix(".csv"), args.force)
        if args.figure:
            plots.check_figure_paths(p, args.force)
    trainer = training_run.make_trainer(
        profile,
        track,
        [config] * len(seeds),
        seeds,
        args.episodes,
        encoder,
        args.log_frames if records(args) else None,
    )
    label = "T" if config.annealing else "epsilon"
    recorder = open_log(args, "train", f"{config.name}-{track.name}")
    # the episodes of the slowest agent: with --seeds K, K episodes are run per one counted
    with ProgressDisplay("training", args.episodes, "episodes", quiet=args.json) as display:

        def show(p: Progress) -> None:
            display.update(
                p.episodes_done,
                info=f"mean(last 100) {p.recent_mean:.2f}, best"
                f" {p.best:.2f}, {label} {p.exploration:.3g},"
                f" {p.steps_per_s / 1e3:,.0f}k steps/s",
            )

        outcome = training_run.train(trainer, recorder, show, best=False)
    meta = training_run.agent_meta(
        profile, track, encoder, args.episodes, outcome.interrupted, "hil train"
    )
    saved = save_training(
        trainer,
        outcome,
        recorder,
        paths,
        meta,
        lambda i: f"{config.name} on {track.name}, robot {profile.name}, seed {seeds[i]}",
        args.figure,
        lambda text: print(f"hil train: {text}", file=sys.stderr, flush=True),
    )
    for warning in outcome.warnings:
        print(f"hil train: {warning}", file=sys.stderr)
    interrupted, rows = outcome.interrupted or saved.interrupted, saved.rows
    wall = trainer.elapsed_s
    rate = trainer.steps.sum() / max(wall, 1e-9)
    if args.json:
        print(
            json.dumps(
                {
                    "controller": config.name,
                    "actions": config.actions,
                    "exploration": config.exploration(),
                    "track": track.name,
                    "encoder": encoder.describe(),
                    "episodes": args.episodes,
                    "interrupted": interrupted,
                    "wall_s": wall,
                    "steps_per_s": rate,
                    "agents": rows,
                },
                indent=2,
            )
        )
    else:
        print(
            f"trained {len(paths)} {config.name} agent(s) ({config.actions}, {config.exploration()},"
            f" {encoder.describe()}) on {track.name}: {int(trainer.steps.sum()):,} steps in"
            f" {wall:.1f} s ({rate / 1e3:,.0f}k steps/s)"
        )
        for r in rows:
            print(
                f"  {r['file']}: seed {r['seed']}, {r['episodes']} episodes, last 100:"
                f" mean {r['last100_mean']:.2f} sd {r['last100_std']:.2f},"
                f" {100 * r['last100_complete']:.0f}% complete; curve in {r['curve']}"
                + (f" and {', '.join(r['figures'])}" if r.get("figures") else "")
            )
    if interrupted:
        print(
            "hil train: interrupted; the agents trained so far were saved",
            file=sys.stderr,
            flush=True,
        )
        return 130
    return 0


def register(sub) -> None:
    """The `hil train` subcommand: options, help and run function."""
    p = sub.add_parser(
        "train",
        help="train Q-learning agents on the batched simulator, or one on a robot (--device)",
        description="Tabular Q-learning (Algorithm 1, eq 22) on the batched"
        " simulator, or with --device on one robot, episode by episode: writes the"
        " agent (.npz) and its learning curve beside it (.csv, one row per episode,"
        " and drawn as .png and .svg). --seeds K trains K independent agents in one"
        " batch (seeds N, N+1, ...).",
    )
    p.add_argument(
        "--controller",
        required=True,
        choices=tuple(LEARNERS),
        help="eps-miso: epsilon-greedy, one table over (y_l, y_r) pairs; sa-miso:"
        " simulated annealing, same actions; sa-mimo: simulated annealing,"
        " one table per motor over 21 levels",
    )
    p.add_argument(
        "--episodes",
        type=count(MAX_EPISODES),
        default=2000,
        help=f"(default: 2000, as Fig. 6; at most {MAX_EPISODES:,})",
    )
    p.add_argument(
        "--seeds",
        type=count(MAX_SEEDS),
        default=1,
        help=f"agents to train (default: 1; at most {MAX_SEEDS}, and at most"
        f" {MAX_AGENT_EPISODES:,} episodes in all)",
    )
    p.add_argument(
        "--out",
        metavar="FILE.npz",
        help="agent file (default: CONTROLLER-sSEED.npz here); with --seeds K,"
        " FILE-sSEED.npz for each",
    )
    p.add_argument(
        "--force", action="store_true", help="overwrite existing agent, curve and figure files"
    )
    p.add_argument(
        "--no-figure",
        dest="figure",
        action="store_false",
        help="do not draw the learning curve as FILE.png and FILE.svg beside the"
        " agent (score per episode and its mean over the last 100)",
    )
    add_learner_options(p)
    p.add_argument(
        "--buckets",
        type=count(MAX_BUCKETS),
        default=11,
        help=f"error buckets of the state (default: 11, at most {MAX_BUCKETS})",
    )
    p.add_argument(
        "--previous", action="store_true", help="add the previous frame's bucket to the state"
    )
    p.add_argument(
        "--device",
        type=device_spec,
        metavar="KIND",
        help=device_help(
            "train one robot there, episode by episode, checkpointed after each",
            "the batched simulator",
        ),
    )
    p.add_argument(
        "--resume",
        metavar="AGENT.npz",
        help="with --device: go on from this checkpoint (its episodes, stream, curve)",
    )
    p.add_argument(
        "--init",
        metavar="AGENT.npz",
        help="with --device: start from this agent's tables (sim to real)",
    )
    p.add_argument(
        "--schedule-from",
        type=int,
        default=0,
        metavar="N",
        help="with --init: eq (24)'s t counts N episodes before this run's first"
        " (the agent's training episodes to continue its temperature; default 0:"
        " a fresh schedule)",
    )
    add_judge_option(p)
    add_operator_wait_option(p)
    add_robot_options(p, None, track_default=f"{TRAINING_TRACK}, or {DEFAULT_TRACK} with --device")
    add_log_options(p)
    add_live_options(p)
    p.add_argument(
        "--log-frames",
        default=DEFAULT_LOG_FRAMES,
        metavar="auto|all|every:N|none",
        help="which training episodes the log keeps frame by frame, besides every"
        " episode's events, and each agent's best: every Nth, all or none; auto"
        f" is every:N with N = episodes/{AUTO_SAMPLES}, at least {AUTO_MIN_EVERY}"
        f" (every 100th up to 2000 episodes, {AUTO_SAMPLES} episodes beyond: a"
        " log of a few MB however long the training; docs/logs.md) (default:"
        f" {DEFAULT_LOG_FRAMES})",
    )
    p.epilog = (
        "examples:\n  hil train --controller sa-mimo --episodes 2000 --seeds 10\n"
        "  hil train --controller sa-mimo --device emulator --init sa-mimo-s0.npz --episodes 30"
    )
    p.set_defaults(run=train_command, check=check_batch)
