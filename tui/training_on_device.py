"""The Train tab on a robot (any device but the batched simulator): hil
train --device's run (hil.train.on_device), episode by episode, checkpointed
after each. Pause cuts the try in progress short (it is not learned from and
is driven again) and resume goes on from the checkpoint, on whatever device
is connected then (a fresh battery, a reconnected cable); the e-stop is a
pause that says so. No Textual here: the app gives the hooks."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from hil.learning.agent_file import Agent, load_agent
from hil.learning.encoding import StateEncoder
from hil.learning.learners import LearnerConfig
from hil.learning.trainer import Progress
from hil.train import run as training_run
from hil.train.on_device import (
    ABORTED,
    Attempt,
    DeviceTraining,
    TryAborted,
    begin_training,
    checkpointer,
    train_on_device,
)

RECENT = 100  # episodes in the progress line's running mean


class DeviceTrainingRun:
    """One training on a robot in the UI, across pauses. `checkpoint` is
    the agent file written after every learned episode (its curve beside it)."""

    def __init__(
        self,
        config: LearnerConfig,
        encoder: StateEncoder,
        seed: int,
        episodes: int,
        checkpoint: Path,
        track,
        profile,
    ) -> None:
        self.config, self.encoder, self.seed, self.episodes = config, encoder, seed, episodes
        self.checkpoint, self.track, self.profile = checkpoint, track, profile
        self.pause = threading.Event()  # set: cut the try short, stop before the next
        self.training: DeviceTraining | None = None
        self.curve: list[float] = []
        self.progress: Progress | None = None
        self.last: Attempt | None = None
        self._tries_s: list[float] = []  # wall time of each try (for the time left)

    @property
    def resumable(self) -> bool:
        return self.checkpoint.exists() and (
            self.training is None or self.training.done < self.episodes
        )

    def run(
        self,
        device,
        device_spec: str,
        judge: str | None,
        run_log,
        ask_start: Callable[[int, str], bool] | None,
        on_frame,
        stop: threading.Event,
        on_attempt: Callable[[Attempt], None] | None = None,
    ) -> bool:
        """Train on the open `device` until done, paused or stopped; from the
        checkpoint when there is one. True when every episode is done.
        Raises JudgeError for a judge the device cannot have."""
        self.pause.clear()
        start = load_agent(self.checkpoint) if self.checkpoint.exists() else None
        training = self.training = begin_training(
            device,
            device_spec,
            self.profile,
            self.track,
            self.config,
            self.encoder,
            self.seed,
            self.episodes,
            judge,
            start,
            0,
            run_log,
        )
        meta = training_run.agent_meta(
            self.profile,
            self.track,
            self.encoder,
            self.episodes,
            False,
            f"hil tui on {device_spec}",
        )
        self._show(training)

        def halted() -> bool:
            return stop.is_set() or self.pause.is_set()

        def ask(episode: int, direction: str) -> bool:
            if halted():
                return False
            return ask_start is None or ask_start(episode, direction)

        def frame_hook(frame, command, state, reward, telemetry) -> None:
            if halted():
                raise TryAborted
            on_frame(frame, command, state, reward)

        def attempted(attempt: Attempt) -> None:
            self.last = attempt
            self._tries_s.append(time.monotonic() - started[0])
            started[0] = time.monotonic()
            self._show(training)
            if on_attempt is not None:
                on_attempt(attempt)

        started = [time.monotonic()]
        train_on_device(
            training,
            checkpointer(training, meta, self.checkpoint),
            run_log,
            ask,
            attempted,
            on_frame=frame_hook,
        )
        return training.done >= self.episodes

    def agent(self) -> Agent:
        assert self.training is not None
        meta = training_run.agent_meta(
            self.profile,
            self.track,
            self.encoder,
            self.episodes,
            self.training.done < self.episodes,
            "hil tui",
        )
        return self.training.agent(meta)

    def _show(self, training: DeviceTraining) -> None:
        """The curve and the progress line, from the episodes learned so far."""
        curve = training.curve()
        scores = curve.score
        done = len(scores)
        recent = scores[-RECENT:]
        per_try = float(np.median(self._tries_s[-20:])) if self._tries_s else float("nan")
        ag = training.agents
        exploration = float(ag.temperature[0] if ag.annealing[0] else ag.epsilon[0])
        self.curve = scores.tolist()
        self.progress = Progress(
            done,
            self.episodes,
            float(recent.mean()) if done else float("nan"),
            float(scores.max()) if done else float("nan"),
            exploration,
            float("nan"),
            per_try * (self.episodes - done),
        )


def describe(attempt: Attempt) -> str:
    """One line for the status bar after a try that was not learned from."""
    r = attempt.result
    why = "stopped" if r.end == ABORTED else r.end
    return f"episode {attempt.episode} {why}{f': {r.detail}' if r.detail else ''}; driven again"
