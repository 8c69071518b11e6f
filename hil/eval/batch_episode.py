"""Run one episode on each of N simulated robots at once (no device, no wire).

This is the fast path: the same rules (hil.rules) as the device loop, over a
BatchSim. `hil tune` uses it to try a grid of gains in a single batch, and
training builds on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from devices.device import quantize_duty
from devices.world.sim.batch import BatchSim
from hil.controllers.base import Controller
from hil.observation import Observation
from hil.rules import RUNNING, ArrayGeometry, EpisodeRules, EpisodeState


@dataclass(frozen=True)
class BatchResult:
    segments: np.ndarray
    time_s: np.ndarray
    score: np.ndarray
    end: np.ndarray  # codes of hil.rules
    total_reward: np.ndarray


def run_batch(
    sim: BatchSim,
    controller: Controller,
    rules: EpisodeRules,
    reverse: np.ndarray,
    progress=None,
    watch=None,
    truth: bool = True,
) -> BatchResult:
    """Every robot of `sim` drives one episode; finished robots are held still.

    `progress(steps, running)` is called every 100 steps if given;
    `watch(state)` after the first frame and after every step (the judge's
    arrays, hil calibrate records them). `truth=False` judges the robots as
    a real robot's frames are judged, without the simulator's ground truth."""
    n = sim.n
    every = np.ones(n, bool)
    geometry = ArrayGeometry.of(sim.profile)
    state = EpisodeState(rules, geometry, n)
    reading = sim.reset(every, np.asarray(reverse, bool))
    state.begin(
        every,
        reading.sensors,
        reading.markers,
        reading.t_s,
        reading.progress_m if truth else None,
        reverse,
    )
    controller.reset(every)
    if watch is not None:
        watch(state)
    total = np.zeros(n)
    steps = 0
    while np.any(state.end == RUNNING):
        steps += 1
        if progress is not None and steps % 100 == 0:
            progress(steps, int(np.count_nonzero(state.end == RUNNING)))
        live = state.end == RUNNING
        left, right = controller.act(
            Observation(reading.sensors, reading.markers, state.error, state.seen)
        )
        left = np.where(live, quantize_duty(left), 0.0)
        right = np.where(live, quantize_duty(right), 0.0)
        reading = sim.step(left, right)
        total += state.update(
            reading.sensors,
            reading.markers,
            reading.t_s,
            left,
            right,
            *((reading.progress_m, reading.off_track_m) if truth else ()),
        )
        if watch is not None:
            watch(state)
    return BatchResult(
        state.segments.copy(), state.t.copy(), state.scores(), state.end.copy(), total
    )
