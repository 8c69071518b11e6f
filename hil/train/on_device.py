"""Q-learning on one robot through any device, episode by episode (`hil
train --device`): the paper's Section V, where the robot on the wire is the
world.

The learning is the batched trainer's own compiled steps (hil.learning.
trainer: draw_direction, start_learning, choose_step, learn_step) on a batch
of one, and each episode's device seed comes from the agent's seed and the
episode's number (episode_seeds). So on a lockstep device (the simulator, the
emulator, the firmware on its virtual clock) N episodes give the agent, frame
for frame, that `hil train` gives on the batched simulator with that seed.

Per frame: the judge folds the frame in; one compiled call writes the
Q-update of the transition it closed (one table entry) and chooses the next
action, which must see that entry when the state repeats (Algorithm 1);
the command goes out; only then the episode's bookkeeping and the log. An
episode that the link or a person cuts short is not learned from: the
tables and the agent's random stream go back to where the episode began, and
it is driven again (docs/training-on-a-robot.md).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from devices.device import Device, DeviceError, MotorCommand, quantize_one
from hil.eval.tries import check_fits_profile, choose_judge
from hil.judge import EpisodeResult, Judge, warm_up
from hil.learning.agent_file import Agent, TrainingState, save_agent
from hil.learning.curves import EpisodeLog, write_curve
from hil.learning.encoding import StateEncoder
from hil.learning.learners import LearnerConfig
from hil.learning.trainer import (
    Learner,
    agent_of,
    choose_step,
    curve_of,
    draw_direction,
    episode_seeds,
    learn_step,
    make_agents,
    start_learning,
)

# ABORTED: a person stopped the try: not learned from, driven again
from hil.rules import ABORTED, ArrayGeometry, Direct, EpisodeRules, judge_state
from hil.run_log import link_summary, log_clock

# ask_start(episode, direction) -> True to drive it, False to stop training
AskStart = Callable[[int, str], bool]
# on_frame(frame, command, state, reward, telemetry), after the next command is out
OnFrame = Callable[..., None]


class TryAborted(Exception):
    """Raised by an on_frame hook (or a person's Ctrl-C handler) to abort the
    try in progress: it is recorded as aborted and driven again."""


@dataclass
class Attempt:
    result: EpisodeResult
    episode: int  # the episode number it was (from 1)
    learned: bool  # it ended under the rules and its transitions count
    seed: int
    reverse: bool
    interrupted: bool = False  # by Ctrl-C: the run stops after it


class DeviceTraining:
    """One agent learning on one open device."""

    def __init__(
        self,
        device: Device,
        config: LearnerConfig,
        encoder: StateEncoder,
        seed: int,
        episodes: int,
        rules: EpisodeRules,
        geometry: ArrayGeometry,
        labels: tuple[str, str] = ("forward", "reverse"),
        start: Agent | None = None,
        schedule_from: int = 0,
    ) -> None:
        """`start`: an agent to go on from: a checkpoint (it carries its
        episodes, stream and curve) or a simulation-trained agent to fine-tune
        (its tables; eq (24)'s t then counts `schedule_from` episodes before
        this run's first). `labels`: the track's names of the two directions."""
        self.device, self.config, self.encoder = device, config, encoder
        self.seed, self.rules, self.geometry, self.labels = seed, rules, geometry, labels
        agents = make_agents([config], [seed], episodes, encoder)
        agents.schedule_from[0] = schedule_from
        if start is not None:
            _restore(agents, start)
        self.episodes = episodes
        self.learner = Learner(agents, encoder)
        self.seeds = episode_seeds(seed, episodes)
        self.steps = 0
        self._choose, self._learn = Direct(choose_step), Direct(learn_step)

    @property
    def agents(self):
        return self.learner.agents

    @property
    def done(self) -> int:
        return int(self.agents.episode[0])

    def attempt(self, on_frame=None, telemetry_on: bool = False) -> Attempt:
        """Drive the next episode; the device is left stopped whatever happens.
        `on_frame(frame, command, state, reward, telemetry)` sees every frame
        after the command that follows it is on the wire."""
        ag, enc = self.learner
        k = self.done
        q0, rng0 = ag.q.copy(), ag.rng.copy()
        reverse = bool(draw_direction(ag, 0))
        seed = int(self.seeds[k])
        judge = Judge(self.rules, self.geometry)
        js, state = judge.state.judge, judge.state
        learned, detail, end, interrupted = False, "", None, False
        try:
            frame = self.device.start_episode(reverse, seed)
            judge.begin(frame, reverse)
            start_learning(ag, enc, js, 0)
            if on_frame is not None:
                on_frame(frame, None, state, 0.0, None)
            choice = self._choose(ag, enc, js, 0)
            shown = None
            while True:
                cur, s, a0, a1, explored = choice
                command = MotorCommand(
                    judge.steps + 1,
                    quantize_one(float(ag.act_left[0, a0])),
                    quantize_one(float(ag.act_right[0, a1])),
                )
                self.device.send(command)
                if on_frame is not None and judge.steps > 0:
                    on_frame(*shown)
                frame = self.device.receive()
                reward = judge.update(frame, command.left, command.right)
                self.steps += 1
                ended = self._learn(ag, enc, js, 0, cur, s, a0, a1, explored, reward)
                tel = _telemetry(s, a0, a1, explored, ag) if telemetry_on else None
                shown = (frame, command, state, reward, tel)
                if ended:
                    learned = True
                    break
                choice = self._choose(ag, enc, js, 0)
            if on_frame is not None:
                on_frame(*shown)
        except DeviceError as exc:
            detail = judge.end_by(exc)
        except TryAborted:  # after the rules ended it, the try stands
            if not learned:
                end, detail = ABORTED, "stopped by a person"
        except KeyboardInterrupt:
            interrupted = True
            if not learned:
                end, detail = ABORTED, "Ctrl-C"
        finally:
            self.device.stop()
        if not learned:
            self._roll_back(q0, rng0)
        return Attempt(
            judge.result(self.labels[reverse], detail, end),
            k + 1,
            learned,
            seed,
            reverse,
            interrupted,
        )

    def warm_up(self) -> None:
        """Compile (or load) the learner's kernels on a scratch agent now: at
        the first frame they would stall the loop past the robot's watchdog,
        which then stops the motors and the episode is not the batched one."""
        scratch = make_agents([self.config], [self.seed], 1, self.encoder)
        js = judge_state(1)
        choice = self._choose(scratch, self.encoder, js, 0)
        self._learn(scratch, self.encoder, js, 0, *choice, 0.0)

    def _roll_back(self, q0: np.ndarray, rng0: np.ndarray) -> None:
        self.agents.q[:] = q0
        self.agents.rng[:] = rng0

    def curve(self) -> EpisodeLog:
        return curve_of(self.agents, 0)

    def agent(self, meta: dict) -> Agent:
        """The agent as trained so far, with what resuming it needs."""
        a = agent_of(
            self.config, self.encoder, self.agents, 0, self.seed, {**meta, "episodes": self.done}
        )
        a.training = TrainingState(
            self.done, int(self.agents.rng[0]), int(self.agents.schedule_from[0]), self.curve()
        )
        return a


def _telemetry(s: int, a0: int, a1: int, explored: bool, ag) -> dict:
    q = ag.q[0]
    value = q[0, s, a0] if not ag.mimo[0] else (q[0, s, a0] + q[1, s, a1]) / 2
    return {
        "state": int(s),
        "action": [int(a0), int(a1)],
        "q_value": float(value),
        "explored": bool(explored),
        "exploration": float(ag.temperature[0] if ag.annealing[0] else ag.epsilon[0]),
    }


def _restore(agents, start: Agent) -> None:
    """Put `start`'s tables (and, for a checkpoint, its episodes, stream and
    curve) into a fresh batch of one."""
    tables, states, actions = start.q.shape
    agents.q[0, :tables, :states, :actions] = start.q
    if tables == 1:
        agents.q[0, 1] = agents.q[0, 0]
    t = start.training
    if t is None:
        return
    k = t.episodes
    if k > agents.r_score.shape[1]:
        raise ValueError(
            f"the agent has trained {k} episodes, more than the {agents.r_score.shape[1]} asked for"
        )
    agents.episode[0] = k
    agents.rng[0] = np.uint64(t.rng)
    agents.schedule_from[0] = t.schedule_from
    c = t.curve
    for name, values in (
        ("r_score", c.score),
        ("r_segments", c.segments),
        ("r_time", c.time_s),
        ("r_end", c.end),
        ("r_steps", c.steps),
        ("r_reward", c.reward),
        ("r_explore", c.explored),
        ("r_reverse", c.reverse),
        ("r_param", c.exploration),
    ):
        getattr(agents, name)[0, :k] = values[:k]


def begin_training(
    device: Device,
    device_spec: str,
    profile,
    track,
    config: LearnerConfig,
    encoder: StateEncoder,
    seed: int,
    episodes: int,
    judge: str | None,
    start: Agent | None = None,
    schedule_from: int = 0,
    run_log=None,
) -> DeviceTraining:
    """A training run on an open device with the rules for its judge (truth
    where the device sends it, else markers; raises JudgeError for one it
    cannot have), its log begun: how `hil train --device` and the TUI's
    Train both start."""
    check_fits_profile(device.info, profile, track)
    rules = EpisodeRules.for_run(track, profile, choose_judge(judge, device.info, track))
    geometry = ArrayGeometry.of(profile)
    labels = (track.direction_label(False), track.direction_label(True))
    training = DeviceTraining(
        device, config, encoder, seed, episodes, rules, geometry, labels, start, schedule_from
    )
    if run_log is not None:
        run_log.begin(
            profile,
            track,
            rules,
            geometry,
            {"controller": config.name, "actions": config.actions, "training": True, "seed": seed},
            device_spec,
            seed,
            clock=log_clock(device),
        )
    return training


def checkpointer(training: DeviceTraining, meta: dict, out: Path) -> Callable[[], None]:
    """checkpoint() writes the agent as trained so far (with what resuming
    needs) and its learning curve beside it, each atomically."""

    def checkpoint() -> None:
        save_agent(training.agent(meta), out)
        write_curve(training.curve(), out.with_suffix(".csv"), training.labels)

    return checkpoint


@dataclass
class RunOutcome:
    attempts: list[Attempt]
    interrupted: bool = False  # Ctrl-C, or a person said stop at a prompt


def train_on_device(
    training: DeviceTraining,
    checkpoint: Callable[[], None],
    run_log=None,
    ask_start: AskStart | None = None,
    on_attempt: Callable[[Attempt], None] | None = None,
    max_attempts: int | None = None,
    on_frame: OnFrame | None = None,
) -> RunOutcome:
    """Episodes until `training.episodes` are done (a cut-short try does not
    count), `checkpoint()` after each learned one. `ask_start(episode,
    direction)` before each try on a device where a person starts episodes
    (False: stop). A link lost `max_attempts` times in a row ends the run
    (default: 3), since a robot that is gone does not come back by itself.
    `on_frame` sees each frame after the log (it may raise TryAborted)."""
    warm_up(training.rules, training.geometry)  # before the first frame, not at it
    training.warm_up()
    outcome = RunOutcome([])
    failures, limit = 0, max_attempts or 3
    hook = on_frame
    if run_log is not None:

        def hook(frame, command, state, reward, telemetry):
            run_log.frame(
                frame,
                command,
                state,
                reward,
                command is None,
                None if telemetry is None else lambda: telemetry,
            )
            if on_frame is not None:
                on_frame(frame, command, state, reward, telemetry)

    while training.done < training.episodes:
        k = training.done + 1
        ag = training.agents
        reverse = bool(_peek_direction(ag))
        direction = training.labels[reverse]
        if ask_start is not None and not ask_start(k, direction):
            outcome.interrupted = True
            break
        if run_log is not None:
            run_log.episode_start(k, reverse, int(training.seeds[k - 1]), direction)
        attempt = training.attempt(hook, telemetry_on=run_log is not None)
        if run_log is not None:
            run_log.episode_end(
                k, attempt.result, attempt.reverse, attempt.seed, link_summary(training.device)
            )
        outcome.attempts.append(attempt)
        if on_attempt is not None:
            on_attempt(attempt)
        if attempt.interrupted:
            outcome.interrupted = True
            break
        if attempt.learned:
            failures = 0
            checkpoint()
        elif attempt.result.end != ABORTED:
            failures += 1
            if failures >= limit:
                break
    return outcome


def _peek_direction(ag) -> int:
    """The direction the next try will draw, without drawing it."""
    saved = ag.rng.copy()
    reverse = draw_direction(ag, 0)
    ag.rng[:] = saved
    return reverse
