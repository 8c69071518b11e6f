"""The one-robot episode loop over any device, and the five-try protocol."""

from __future__ import annotations

import numpy as np

from devices.device import Device, DeviceError, MotorCommand, quantize_one
from hil.controllers.base import Controller
from hil.judge import ONE, EpisodeResult, Judge, warm_up
from hil.observation import Observation
from hil.rules import ArrayGeometry, EpisodeRules

__all__ = ["EpisodeResult", "run_episode", "try_plan", "try_seeds"]


def run_episode(
    device: Device,
    controller: Controller,
    rules: EpisodeRules,
    geometry: ArrayGeometry,
    reverse: bool,
    seed: int,
    direction: str,
    on_frame=None,
) -> EpisodeResult:
    """Drive one episode; the device is left stopped (zero duty) whatever happens.

    `on_frame(frame, command, state, reward)` sees every frame: the first with
    command None, then each with the command that led to it."""
    warm_up(rules, geometry, controller)  # before the robot's first frame, not after it
    judge = Judge(rules, geometry)
    state = judge.state
    controller.reset(ONE)
    detail = ""
    try:
        frame = device.start_episode(reverse, seed)
        judge.begin(frame, reverse)
        if on_frame is not None:
            on_frame(frame, None, state, 0.0)
        while judge.running:
            left, right = controller.act(
                Observation(judge.sensors, judge.markers, state.error, state.seen)
            )
            command = MotorCommand(
                judge.steps + 1, quantize_one(float(left[0])), quantize_one(float(right[0]))
            )
            frame = device.exchange(command)
            reward = judge.update(frame, command.left, command.right)
            if on_frame is not None:
                on_frame(frame, command, state, reward)
    except DeviceError as exc:
        detail = judge.end_by(exc)
    finally:
        device.stop()
    return judge.result(direction, detail)


def try_seeds(seed: int, tries: int) -> list[tuple[bool, int]]:
    """Direction (reverse?) and device seed for each try, all from one seed."""
    return [try_plan(child) for child in np.random.SeedSequence(seed).spawn(tries)]


def try_plan(child: np.random.SeedSequence) -> tuple[bool, int]:
    """One try's direction (reverse?) and device seed, from its SeedSequence
    child: the k-th child spawned from SeedSequence(seed) is `hil eval --seed
    seed`'s try k+1, however many are spawned (the Gymnasium environment
    spawns one per episode)."""
    rng = np.random.default_rng(child)
    return bool(rng.random() < 0.5), int(rng.integers(2**31))
