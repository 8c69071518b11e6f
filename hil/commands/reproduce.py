"""`hil reproduce`: Fig. 6 and Table II, end to end."""

from __future__ import annotations

import json
from pathlib import Path

from devices.world.profiles import KINEMATIC_MODELS
from hil import plots
from hil.errors import UsageError
from hil.files import atomic_write, make_folders
from hil.learning.agent_file import save_agent
from hil.learning.curves import write_curve
from hil.options import setup
from hil.options.arguments import (
    DEFAULT_PAPER_ROBOT,
    MAX_EPISODES,
    MAX_SEEDS,
    MAX_TRIES,
    check_batch,
    count,
    robot_name,
    seed_int,
    track_name,
)
from hil.options.learner import add_paper_defaults_option
from hil.progress import ProgressDisplay
from hil.reproduce import figures
from hil.reproduce.report import as_json, fig6_csv, markdown, summarise
from hil.reproduce.run import VARIANTS, reproduce


def reproduce_command(args) -> int:
    profile = setup.robot(args.robot, args.model)
    train_track = setup.track(args.train_track)
    eval_track = setup.track(args.eval_track)
    out = Path(args.out)
    report = out / "report.md"
    if report.exists() and not args.force:
        raise UsageError(f"{report} exists; pass --force to overwrite, or choose --out")
    make_folders("--out", out, out / "agents")
    seeds = [args.seed + k for k in range(args.seeds)]
    with ProgressDisplay("training", args.episodes, "episodes", quiet=args.json) as display:

        def progress(p) -> None:
            display.update(
                p.episodes_done,
                info=f"mean(last 100) {p.recent_mean:.2f}, {p.steps_per_s / 1e3:,.0f}k steps/s",
            )

        rep = reproduce(
            profile,
            train_track,
            eval_track,
            seeds,
            args.episodes,
            args.tries,
            args.seed,
            progress=progress,
            on_stage=display.say,
            paper_defaults=args.paper_defaults,
        )
    summary = summarise(rep)
    names = (train_track.direction_label(False), train_track.direction_label(True))
    for run in rep.runs:
        if run.agent is not None:
            stem = out / "agents" / f"{run.name}-s{run.seed}"
            save_agent(run.agent, stem.with_suffix(".npz"))
            write_curve(run.log, stem.with_suffix(".csv"), names)
    with atomic_write(out / "fig6.csv", "w") as f:
        f.write(fig6_csv(rep))
    with atomic_write(out / "results.json", "w") as f:
        f.write(as_json(summary))
    drawn = []
    if args.figure:
        drawn += plots.save(figures.fig6(rep), out / "fig6")
        drawn += plots.save(figures.table2(summary), out / "table2")
    text = markdown(rep, summary, figures=args.figure)
    with atomic_write(report, "w") as f:
        f.write(text)
    if args.json:
        print(
            json.dumps(
                {**summary, "report": str(report), "figures": [str(p) for p in drawn]}, indent=2
            )
        )
    else:
        print(text)
        print(
            f"written: {report}, {out / 'fig6.csv'}, {out / 'results.json'},"
            + "".join(f" {p}," for p in drawn)
            + f" {out / 'agents'}/ ({sum(r.agent is not None for r in rep.runs)} agents with their curves)"
        )
    return 0


def check_reproduction(args) -> None:
    """The batch's bounds, for every learner of the reproduction at --seeds."""
    check_batch(args, [(name, actions) for _, name, actions in VARIANTS])


def register(sub) -> None:
    """The `hil reproduce` subcommand: options, help and run function."""
    p = sub.add_parser(
        "reproduce",
        help="the paper's experiment: Fig. 6 and Table II",
        description="Train the three learners for 2000 episodes on paper-train"
        " with K seeds each (one batch), drive P and PD as baselines, evaluate"
        " every controller with the five-try protocol on paper-complex, and write"
        " a report (Markdown with terminal charts, CSV, JSON), Fig. 6 and Table II"
        " as PNG and SVG figures, and the agents.",
    )
    p.add_argument(
        "--seeds",
        type=count(MAX_SEEDS),
        default=10,
        help=f"seeds per learner (default: 10, at most {MAX_SEEDS})",
    )
    p.add_argument(
        "--seed", type=seed_int, default=0, help="first seed; also the evaluation seed (default: 0)"
    )
    p.add_argument(
        "--episodes",
        type=count(MAX_EPISODES),
        default=2000,
        help=f"(default: 2000, at most {MAX_EPISODES:,})",
    )
    p.add_argument(
        "--tries", type=count(MAX_TRIES), default=5, help=f"(default: 5, at most {MAX_TRIES:,})"
    )
    p.add_argument(
        "--train-track",
        default="paper-train",
        type=track_name,
        metavar="NAME|FILE",
        help="where the agents learn (Fig. 6; default: paper-train)",
    )
    p.add_argument(
        "--eval-track",
        default="paper-complex",
        type=track_name,
        metavar="NAME|FILE",
        help="where the five tries run (Table II; default: paper-complex)",
    )
    p.add_argument(
        "--robot",
        type=robot_name,
        metavar="NAME|FILE",
        default=DEFAULT_PAPER_ROBOT,
        help=f"robot profile (default: {DEFAULT_PAPER_ROBOT}, the paper's equations;"
        f" paper-real is the physical robot)",
    )
    p.add_argument("--model", choices=KINEMATIC_MODELS, help="kinematic model override")
    p.add_argument(
        "--out",
        default="reproduction",
        metavar="DIR",
        help="folder for report.md, fig6.csv, results.json, the figures"
        " (fig6.png/.svg, table2.png/.svg) and agents/ (default: reproduction)",
    )
    p.add_argument(
        "--no-figure",
        dest="figure",
        action="store_false",
        help="do not draw fig6 and table2 (PNG, SVG); the report keeps its terminal charts",
    )
    p.add_argument("--force", action="store_true", help="overwrite an existing report")
    add_paper_defaults_option(p)
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.epilog = "example:\n  hil reproduce --seeds 10 --out runs/reproduce"
    p.set_defaults(run=reproduce_command, check=check_reproduction)
