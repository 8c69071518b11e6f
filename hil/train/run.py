"""A training run recorded as `hil train` records it: every episode of every
agent streamed to the MCAP log as it ends, the frames of a sample of episodes
and each agent's best. `hil train` and the TUI both train through here, so
their logs and agent files are the same."""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

from hil import __version__, first_run
from hil.learning.agent_file import Agent, save_agent
from hil.learning.encoding import StateEncoder
from hil.learning.learners import LearnerConfig
from hil.learning.trainer import BatchTrainer
from hil.rules import ArrayGeometry
from hil.run_log import TrainingLog

# The default keeps the frames of about AUTO_SAMPLES episodes of each agent,
# however long the training: every 100th up to 2000 episodes (a few MB), and
# spread wider beyond, so that 100,000 episodes make a log of a few MB too, not
# of some 100 MB (docs/logs.md). The events of every episode are always kept.
DEFAULT_LOG_FRAMES = "auto"
AUTO_SAMPLES = 20
AUTO_MIN_EVERY = 100


class LogFramesError(ValueError):
    """A --log-frames rule that is none of auto, all, every:N and none."""


def auto_every(episodes: int) -> int:
    """The N of `auto`: at least AUTO_MIN_EVERY, and AUTO_SAMPLES Ns in `episodes`."""
    return max(AUTO_MIN_EVERY, -(-episodes // AUTO_SAMPLES))


def log_frames_rule(text: str, episodes: int = 0) -> tuple[int, bool]:
    """--log-frames: auto, all, every:N or none -> (keep every Nth, keep the
    best) for a training of `episodes` episodes per agent."""
    if text == "none":
        return 0, False
    if text == "all":
        return 1, True
    if text == "auto":
        return auto_every(episodes), True
    kind, _, n = text.partition(":")
    if kind == "every" and n.isdigit() and int(n) > 0:
        return int(n), True
    raise LogFramesError(f"--log-frames {text}: expected auto, all, every:N (N >= 1) or none")


def make_trainer(
    profile,
    track,
    configs: list[LearnerConfig],
    seeds: list[int],
    episodes: int,
    encoder: StateEncoder,
    log_frames: str | None,
) -> BatchTrainer:
    """The batched trainer, keeping the frames `log_frames` asks for (None:
    not recorded, so none)."""
    every, best = log_frames_rule(log_frames, episodes) if log_frames is not None else (0, False)
    return BatchTrainer(
        profile, track, configs, seeds, episodes, encoder, capture_every=every, capture_best=best
    )


def agent_meta(
    profile, track, encoder: StateEncoder, episodes_requested: int, interrupted: bool, origin: str
) -> dict:
    """The training metadata an agent file carries; `origin` is the command."""
    return {
        "track": track.name,
        "robot": profile.name,
        "kinematics": profile.motion,
        "hil_version": __version__,
        "interrupted": interrupted,
        "encoder": encoder.describe(),
        "episodes_requested": episodes_requested,
        "from": origin,
    }


@dataclass
class Outcome:
    interrupted: bool
    warnings: list[str] = field(default_factory=list)  # what could not be recorded
    log: TrainingLog | None = None  # where the best episodes go
    logged: set[tuple[int, int]] = field(default_factory=set)  # (agent, episode) with frames


def train(
    trainer: BatchTrainer,
    recorder,
    progress,
    report_every_s: float = 0.25,
    stop: tuple[type[BaseException], ...] = (KeyboardInterrupt,),
    best: bool = True,
    say: Callable[[str], None] | None = None,
) -> Outcome:
    """Run `trainer`, recording to `recorder` (or not, when None). One of the
    `stop` exceptions (from Ctrl-C, or raised by `progress`) ends the training
    early: the log and the agents then hold what was trained so far. Each
    agent's best episode is logged at the end (log_best), unless `best` is
    False: the caller then calls log_best when it has saved what matters more."""
    if recorder is None:
        try:
            trainer.run(progress, report_every_s)
        except stop:
            return Outcome(True)
        return Outcome(False)
    seeds, track = trainer.seeds, trainer.track
    tlog = TrainingLog(recorder)
    tlog.begin(
        trainer.profile,
        track,
        trainer.rules,
        ArrayGeometry.of(trainer.profile),
        [asdict(c) for c in trainer.learners],
        seeds,
        trainer.episodes,
    )
    labels = _labels(track)
    outcome = Outcome(False, log=tlog)

    def on_episodes(i: int, first: int, last: int) -> None:
        tlog.episodes(i, seeds[i], trainer.curve(i), first, last, labels)

    def on_frames(i: int, episode: int, rows) -> None:
        _log_frames(trainer, outcome, i, episode, rows, "sample")

    try:
        trainer.run(progress, report_every_s, on_episodes=on_episodes, on_frames=on_frames)
    except stop:
        outcome.interrupted = True
    if best:
        log_best(trainer, outcome, say)
    return outcome


def log_best(
    trainer: BatchTrainer, outcome: Outcome, say: Callable[[str], None] | None = None
) -> None:
    """Each agent's best episode, run again and logged frame by frame, unless
    it is logged already as a sample; what could not be, in the warnings. The
    first run compiles the replay, said to `say`."""
    if outcome.log is None:
        return
    with first_run.announcing(first_run.BEST_EPISODE, say or (lambda line: None)):
        for i in range(len(trainer.seeds)):
            episode = int(trainer.capture.best_ep[i])
            if episode == 0 or (i, episode) in outcome.logged:
                continue  # none, or already logged as a sample
            try:
                best = trainer.best_frames(i)
            except ValueError as exc:
                outcome.warnings.append(f"the best episode's frames are not logged: {exc}")
                continue
            _log_frames(trainer, outcome, i, best[0], best[1], "best")


def _labels(track) -> tuple[str, str]:
    return track.direction_label(False), track.direction_label(True)


def _log_frames(
    trainer: BatchTrainer, outcome: Outcome, i: int, episode: int, rows, why: str
) -> None:
    reverse = bool(trainer.agents.r_reverse[i, episode - 1])
    outcome.log.frames(
        i, trainer.seeds[i], episode, rows, reverse, _labels(trainer.track)[int(reverse)], why
    )
    outcome.logged.add((i, episode))


def attach_agent(recorder, name: str, agent: Agent) -> None:
    """Attach `agent` to the log as the agent file `name` (an .npz), for an
    agent that has no file of its own yet."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / name
        save_agent(agent, path)
        recorder.attach(name, path.read_bytes())
