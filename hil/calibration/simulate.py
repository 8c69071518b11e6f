"""The logged tries driven again in the simulator, on a candidate profile.

Each try is driven closed loop by its own controller (the logged gains) from
the start line, the way it was driven on the robot, and judged by the log's
rules without ground truth, as the robot's frames were. Open-loop replay of
the logged commands would leave the line within a second, since nothing
re-anchors a simulated pose to a real robot's unknown one; the closed loop
keeps both on the line, so their statistics are comparable segment by
segment (docs/calibration.md).

Each simulated try runs whole in one compiled function, the tries spread
over the cores, tallying the statistics of hil.calibration.course_stats as
it goes: a fit asks for a few hundred of these batches, and a Python call
per frame made each one five times dearer (benchmarks/calibration_sim.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit, parallel_chunksize, prange

from devices.world.profiles import RobotProfile
from devices.world.sim import physics
from devices.world.sim.batch import BatchSim
from devices.world.sim.per_step import per_step
from devices.world.tracks import Track
from hil.calibration.course_stats import CourseStats
from hil.calibration.logged import LoggedTry
from hil.controllers.pd import pd_duties
from hil.eval.batch_tries import wire_duty
from hil.rules import (
    COMPLETE,
    RUNNING,
    ArrayGeometry,
    EpisodeRules,
    EpisodeState,
    begin_robot,
    update_robot,
)


@njit(cache=True, inline="always")
def _tally(js, i, reached, boundaries, sums, abs_sums, counts) -> int:
    """Fold robot i's frame into its statistics; return the segments whose
    boundary is now timed (the judge may credit two in one frame)."""
    segment = js.segments[i]
    while reached < segment:
        boundaries[i, reached] = js.t[i]
        reached += 1
    if js.seen[i] and segment < sums.shape[1]:
        sums[i, segment] += js.error[i]
        abs_sums[i, segment] += abs(js.error[i])
        counts[i, segment] += 1
    return reached


@per_step
def _drive_try(sp, ss, sensors, markers, rules, geometry, js, gains, ts, i, reverse, stats) -> None:
    """Robot i's whole try under its PD law (gains[i]: base, kp, kd), judged
    without ground truth, as hil.eval.batch_episode.run_batch drives a BatchSim."""
    boundaries, sums, abs_sums, counts = stats
    base, kp, kd = gains[i, 0], gains[i, 1], gains[i, 2]
    physics.place_robot(sp, ss, i, reverse)
    physics.read_robot(sp, ss, i, sensors, markers)
    begin_robot(rules, geometry, js, i, sensors, markers, ss.t[i], 0.0, reverse)
    reached = _tally(js, i, 0, boundaries, sums, abs_sums, counts)
    previous = js.error[i]  # a fresh controller's error "before" is the first one
    while js.end[i] == RUNNING:
        e = js.error[i]
        left, right = pd_duties(base, kp, kd, ts, e, previous)
        previous = e
        left, right = wire_duty(left), wire_duty(right)
        physics.step_robot(sp, ss, i, left, right)
        physics.read_robot(sp, ss, i, sensors, markers)
        update_robot(
            rules, geometry, js, i, sensors, markers, ss.t[i], left, right, 0.0, 0.0, False
        )
        reached = _tally(js, i, reached, boundaries, sums, abs_sums, counts)


@njit(parallel=True, cache=True, nogil=True)
def _drive_all(sp, ss, sensors, markers, rules, geometry, js, gains, ts, reverse, stats):
    for i in prange(reverse.size):
        k = np.uint64(i)  # one type for the callee (hil/learning/trainer.py, _train_until)
        _drive_try(sp, ss, sensors, markers, rules, geometry, js, gains, ts, k, reverse[k], stats)


def simulate_tries(
    profile: RobotProfile,
    track: Track,
    rules: EpisodeRules,
    tries: list[LoggedTry],
    replicas: int,
    seed: int = 0,
) -> list[list[CourseStats]]:
    """Each try's statistics on `profile`, `replicas` times with the noise
    streams of seeds seed.. (the same for every candidate profile, so that
    the fit compares profiles, not noise draws)."""
    n = len(tries) * replicas
    who = np.repeat(np.arange(len(tries)), replicas)
    gains = np.array([[g.base, g.kp, g.kd] for g in (tries[k].gains for k in who)], float)
    gains = gains.reshape(n, 3)
    reverse = np.array([int(tries[k].reverse) for k in who], np.int64)
    sim = BatchSim(profile, track, n=n, seed=seed)
    judged = EpisodeState(rules, ArrayGeometry.of(profile), n)
    sensors, markers = np.zeros((n, profile.sensor_count), bool), np.zeros((n, 2), bool)
    width = rules.segments + 1
    stats = (np.zeros((n, width)), np.zeros((n, width)), np.zeros((n, width)), np.zeros((n, width)))
    # a few tries at a time: a lap takes ten times the steps of a try that
    # loses the line at once, so equal shares up front leave a core idle
    with parallel_chunksize(2):
        _drive_all(
            sim.params,
            sim.state,
            sensors,
            markers,
            *judged.judging,
            gains,
            profile.ts_s,
            reverse,
            stats,
        )
    out = [_stats_of(judged, i, stats) for i in range(n)]
    return [out[k * replicas : (k + 1) * replicas] for k in range(len(tries))]


def _stats_of(judged: EpisodeState, i: int, stats) -> CourseStats:
    boundaries, sums, abs_sums, counts = stats
    credited = int(judged.judge.segments[i])
    seen = np.maximum(counts[i, :credited], 1)  # a segment without a seen frame: 0, as course_stats
    return CourseStats(
        boundaries[i, :credited].copy(),
        sums[i, :credited] / seen,
        abs_sums[i, :credited] / seen,
        credited,
        int(judged.judge.end[i]) == COMPLETE,
        float(judged.judge.t[i]),
    )
