"""`hil train --device`: Q-learning on one robot through any device, episode
by episode, checkpointed after every episode (hil.train.on_device)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from hil import plots
from hil.errors import UsageError
from hil.eval.tries import JudgeError
from hil.files import check_writable
from hil.learning.agent_file import AgentFileError, load_agent
from hil.learning.encoding import StateEncoder
from hil.options import setup
from hil.options.log import close_log, open_log
from hil.progress import ProgressDisplay
from hil.run_log import RunLog, describe_link, link_summary
from hil.train import run as training_run
from hil.train.on_device import ABORTED, Attempt, begin_training, checkpointer, train_on_device


def start_agent(args, config, encoder):
    """The agent to go on from: --resume's checkpoint or --init's tables."""
    path = args.resume or args.init
    if path is None:
        return None
    try:
        agent = load_agent(path)
    except AgentFileError as exc:
        raise UsageError(str(exc)) from None
    flag = "--resume" if args.resume else "--init"
    if agent.config.name != config.name or agent.encoder != encoder:
        raise UsageError(
            f"{flag} {path}: a {agent.config.name} agent with"
            f" {agent.encoder.describe()}; this run trains {config.name} with"
            f" {encoder.describe()}"
        )
    if args.resume and agent.training is None:
        raise UsageError(
            f"--resume {path}: the file holds no training state (it was not"
            f" written by hil train --device); use --init to fine-tune it"
        )
    if args.resume and agent.training.episodes > args.episodes:
        # --episodes is the total the run goes to, counting the checkpoint's
        raise UsageError(
            f"--resume {path}: the agent has trained {agent.training.episodes}"
            f" episodes, more than --episodes {args.episodes} (the total to reach);"
            f" give at least {agent.training.episodes}"
        )
    if args.init:
        agent.training = None  # its tables only; this run has its own curve
    return agent


def train_device_command(args, profile, track, config) -> int:
    if args.seeds != 1:
        raise UsageError("--device trains one robot: --seeds must be 1")
    if args.judge == "operator":
        raise UsageError(
            "--judge operator: a learner needs each frame's reward from the rules;"
            " train with truth or markers, and let a person judge the evaluation"
        )
    encoder = StateEncoder.for_profile(profile, buckets=args.buckets, previous=args.previous)
    start = start_agent(args, config, encoder)
    out = Path(args.out or args.resume or f"{config.name}-s{args.seed}.npz")
    if out.suffix != ".npz":
        raise UsageError(f"--out {out}: agent files end in .npz")
    if not args.resume or Path(args.resume) != out:
        check_writable(out, args.force)
        check_writable(out.with_suffix(".csv"), args.force)
        if args.figure:
            plots.check_figure_paths(out, args.force)
    seed = start.seed if args.resume else args.seed
    device = setup.device(args.device, profile, track)
    device.operator_wait_s = args.operator_wait
    recorder = open_log(args, "train", f"{config.name}-{track.name}")
    run_log = RunLog(recorder) if recorder is not None else None
    if run_log is not None:
        device.set_tap(run_log.wire)
    meta = training_run.agent_meta(
        profile, track, encoder, args.episodes, False, f"hil train --device {args.device}"
    )
    try:
        with device:
            training = begin_training(
                device,
                args.device,
                profile,
                track,
                config,
                encoder,
                seed,
                args.episodes,
                args.judge,
                start,
                args.schedule_from,
                run_log,
            )
            checkpoint = checkpointer(training, meta, out)
            ask = operator_prompt(args.episodes) if device.info.operator else None
            if not args.json:
                print(
                    f"training {config.name} on {args.device} ({track.name}, robot"
                    f" {profile.name}, judge {training.rules.judge}): episodes"
                    f" {training.done + 1}..{args.episodes}; checkpoint {out}",
                    flush=True,
                )
            # a person paces the episodes of a robot they start: no rate, no time left,
            # and the prompt has the terminal to itself
            with ProgressDisplay(
                "training", args.episodes, "episodes", quiet=args.json or ask is not None
            ) as display:
                outcome = train_on_device(
                    training,
                    checkpoint,
                    run_log,
                    ask,
                    None
                    if args.json
                    else show_attempt(args.episodes, lambda: display.update(training.done)),
                )
    except JudgeError as exc:
        raise UsageError(f"--judge {args.judge}: {exc}") from None
    finally:
        close_log(recorder, discard=run_log is not None and run_log.episode == 0)
    curve = training.curve()
    drawn = (
        plots.save(
            plots.learning_curve(
                curve.score, f"{config.name} on {args.device}, {track.name}, robot {profile.name}"
            ),
            out,
        )
        if args.figure and len(curve)
        else []
    )
    lost = [a for a in outcome.attempts if not a.learned and a.result.end != ABORTED]
    done = training.done
    summary = {
        "controller": config.name,
        "device": args.device,
        "track": track.name,
        "episodes_done": done,
        "episodes": args.episodes,
        "agent": str(out),
        "curve": str(out.with_suffix(".csv")),
        "figures": [str(p) for p in drawn],
        "interrupted": outcome.interrupted,
        "attempts": len(outcome.attempts),
        "not_learned": [
            {"episode": a.episode, "end": a.result.end, "detail": a.result.detail}
            for a in outcome.attempts
            if not a.learned
        ],
        "steps": training.steps,
        **curve.summary(),
        "link": link_summary(device),
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(
            f"{done}/{args.episodes} episodes trained; agent {out}, curve"
            f" {out.with_suffix('.csv')}" + "".join(f", {p}" for p in drawn)
        )
        if summary["link"] is not None:
            print(describe_link(summary["link"]))
    if outcome.interrupted:
        print(
            f"hil train: stopped; resume with hil train --device {args.device} --resume {out}"
            f" --controller {config.name} --episodes {args.episodes}",
            file=sys.stderr,
        )
        return 130
    if done < args.episodes:
        print(
            f"hil train: {len(lost)} tries in a row did not end under the rules (last:"
            f" {lost[-1].result.end}: {lost[-1].result.detail}); resume with --resume {out}",
            file=sys.stderr,
        )
        return 1
    return 0


def show_attempt(total: int, then=lambda: None):
    """Each try's line on stdout, then `then()` (the progress display)."""

    def show(a: Attempt) -> None:
        r = a.result
        note = "" if a.learned else "  (not learned from: driven again)"
        print(
            f"episode {a.episode:>4}/{total}  {r.direction:<9}  {r.segments:>3} segments"
            f"  {r.time_s:7.2f} s  score {r.score:7.2f}  {r.end}{note}",
            flush=True,
        )
        then()

    return show


def operator_prompt(total: int, read=input):
    """Before each try on a robot that a person starts: place it, then go."""

    def ask(episode: int, direction: str) -> bool:
        try:
            answer = read(
                f"episode {episode}/{total}: place the robot at the start facing"
                f" {direction}, press Enter, then its start button"
                f" (q and Enter: stop training) "
            )
        except EOFError:
            return False
        return answer.strip().lower() not in ("q", "quit", "stop")

    return ask
