"""`hil retrain` and `hil export`: learning from logs, and logs as a dataset."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hil import __version__
from hil.errors import UsageError
from hil.files import atomic_write, check_writable
from hil.learning.agent_file import save_agent
from hil.learning.encoding import StateEncoder
from hil.learning.learners import learner
from hil.learning.offline import retrained_agent
from hil.progress import ProgressLine, bar
from hil.replay import MALFORMED, malformed
from hil.transitions import Transitions, from_logs
from logs.reader import LogError, read_log
from hil.arguments import MAX_BUCKETS, MAX_SWEEPS, count
from hil.learning.learners import LEARNERS


def load_transitions(paths: list[str]) -> tuple[Transitions, list]:
    seen: set[Path] = set()
    for p in paths:
        resolved = Path(p).resolve()
        if resolved in seen:
            raise UsageError(f"{p}: given twice; its episodes would count twice")
        seen.add(resolved)
    try:
        logs = [read_log(p) for p in paths]
        return from_logs(logs), logs
    except LogError as exc:
        raise UsageError(str(exc)) from None
    except MALFORMED as exc:
        raise UsageError(malformed(", ".join(paths), exc)) from None


def log_problems(logs: list) -> dict[str, str]:
    """What each log lost (cut short, damaged chunks), by path."""
    return {str(log.path): log.problem for log in logs if log.problem}


def print_problems(problems: dict[str, str]) -> None:
    for path, problem in problems.items():
        print(f"  note: {path}: {problem}; what could be read was used")


def retrain_command(args) -> int:
    out = Path(args.out)
    if out.suffix != ".npz":
        raise UsageError(f"--out {out}: agent files end in .npz")
    check_writable(out, args.force)
    t, logs = load_transitions(args.logs)
    try:
        config = learner(args.controller)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    encoder = StateEncoder(args.buckets, args.previous, t.e_max)
    line = ProgressLine(quiet=args.json)
    meta = {"retrained_from": [str(p) for p in args.logs], "sweeps": args.sweeps,
            "transitions": len(t), "episodes_in_logs": len(t.episode_source),
            "hil_version": __version__, "encoder": encoder.describe()}
    agent = retrained_agent(t, config, encoder, args.sweeps, meta,
                            lambda k, n: line.show(f"  sweeps {bar(k, n)} {k}/{n}"))
    line.done()
    save_agent(agent, out)
    problems = log_problems(logs)
    summary = {"out": str(out), "controller": config.name, "transitions": len(t),
               "episodes": len(t.episode_source), "sweeps": args.sweeps,
               "log_problems": problems}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"retrained {config.name} from {len(t)} transitions ({len(t.episode_source)}"
              f" episodes in {len(logs)} logs), {args.sweeps} sweeps: {out}")
        print_problems(problems)
    return 0


def export_command(args) -> int:
    out = Path(args.out)
    if out.suffix != ".npz":
        raise UsageError(f"--out {out}: the dataset is written as .npz")
    check_writable(out, args.force)
    t, logs = load_transitions(args.logs)
    lengths = np.bincount(t.episode, minlength=len(t.episode_source)).astype(np.int32)
    with atomic_write(out) as f:
        np.savez_compressed(
            f, observations=t.observations, next_observations=t.next_observations,
            actions=t.actions, rewards=t.rewards, terminations=t.terminations,
            truncations=t.truncations, episode=t.episode, episode_lengths=lengths,
            episode_source=np.array(t.episode_source), episode_end=np.array(t.episode_end),
            observation_names=np.array([f"sensor{i}" for i in range(t.observations.shape[1] - 4)]
                                       + ["marker_left", "marker_right", "error", "seen"]),
            format=np.array("hil-transitions"), version=np.array(1))
    problems = log_problems(logs)
    if args.json:
        print(json.dumps({"out": str(out), "transitions": len(t), "episodes": len(lengths),
                          "log_problems": problems}))
    else:
        print(f"exported {len(t)} transitions in {len(lengths)} episodes from {len(logs)} logs: {out}")
        print_problems(problems)
    return 0


def register(sub) -> None:
    """The `hil retrain` and `hil export` subcommands: options, help and run function."""
    p = sub.add_parser("retrain", help="offline Q-learning from the transitions in MCAP logs",
                       description="Rebuild state, action, reward and next state from the frames"
                       " and commands of one or more logs, and sweep eq (22) over them K times."
                       " Logged duties map to the learner's nearest action.")
    p.add_argument("logs", nargs="+", metavar="LOG.mcap",
                   help="logs whose transitions the agent learns from, in order")
    p.add_argument("--controller", required=True, choices=tuple(LEARNERS),
                   help="the learner whose action set and update are used")
    p.add_argument("--sweeps", type=count(MAX_SWEEPS), default=50,
                   help=f"passes over the data (default: 50, at most {MAX_SWEEPS:,})")
    p.add_argument("--out", required=True, metavar="FILE.npz", help="the agent file to write")
    p.add_argument("--force", action="store_true", help="overwrite --out")
    p.add_argument("--buckets", type=count(MAX_BUCKETS), default=11,
                   help=f"error buckets (default: 11, at most {MAX_BUCKETS})")
    p.add_argument("--previous", action="store_true", help="add the previous frame's bucket")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.epilog = "example:\n  hil retrain runs/a.mcap runs/b.mcap --controller sa-mimo --out offline.npz"
    p.set_defaults(run=retrain_command)

    p = sub.add_parser("export", help="MCAP logs as an offline-RL dataset (.npz)",
                       description="Write the transitions of the logs as flat arrays:"
                       " observations, actions, rewards, terminations, truncations,"
                       " next_observations, with an episode index (docs/logs.md).")
    p.add_argument("logs", nargs="+", metavar="LOG.mcap", help="logs to turn into a dataset")
    p.add_argument("--out", required=True, metavar="FILE.npz",
                   help="the dataset to write (docs/logs.md lists its arrays)")
    p.add_argument("--force", action="store_true", help="overwrite --out")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.epilog = "example:\n  hil export runs/a.mcap --out dataset.npz"
    p.set_defaults(run=export_command)

