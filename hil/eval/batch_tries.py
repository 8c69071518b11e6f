"""The five-try protocol for many controllers at once, on the batched simulator.

`hil eval --device sim` drives one try at a time through the one-robot loop
(hil.eval.episode.run_episode over a SimDevice): a Python call per frame. Here
every (controller, try) pair is one robot of a BatchSim, and each robot's
whole episode runs in one compiled function, the robots spread over the
cores. The results are the same, number for number: each try has the
direction and device seed of hil.eval.episode.try_seeds, the duties are quantized
as a command carries them, and the judge sees each frame as a SimDevice's
frame carries it (time in microseconds, the truth in float32), through the
same compiled rules. tests/test_batch_eval.py checks that against
hil.eval.tries.evaluate_on_device.

Controllers: trained agents (hil.learning.agent_file.Agent, or a
QController driving one), which act greedily as QController does, and the P
and PD controllers (hil.controllers.pd.PDController).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, parallel_chunksize, prange

from devices.device import DUTY_STEPS
from devices.world.profiles import RobotProfile
from devices.world.sim import physics
from devices.world.sim.batch import BatchSim
from devices.world.sim.per_step import per_step
from devices.world.sim.rng import seed_states
from devices.world.tracks import Track
from hil.controllers.pd import PDController, pd_duties
from hil.controllers.q_agent import QController
from hil.eval.episode import try_seeds
from hil.judge import EpisodeResult, verdict
from hil.learning.agent_file import Agent
from hil.learning.encoding import state, symbol, symbol_count
from hil.learning.qlearning import greedy
from hil.rules import RUNNING, ArrayGeometry, EpisodeRules, EpisodeState, begin_robot, update_robot

Evaluable = Agent | QController | PDController

Q_POLICY, PD_POLICY = 0, 1


class Policies(NamedTuple):
    """P controllers as the kernel takes them, one row per controller: a
    Q-table policy (kind 0) or a PD law (kind 1); the other kind's fields
    are unused."""

    kind: np.ndarray  # (P,) int64
    q: np.ndarray  # (P, 2, states, actions) float64, padded
    n_actions: np.ndarray  # (P,) int64
    mimo: np.ndarray  # (P,) bool
    act_left: np.ndarray  # (P, actions)
    act_right: np.ndarray
    buckets: np.ndarray  # (P,) int64: the agent's encoder
    e_max: np.ndarray
    previous: np.ndarray  # (P,) bool
    hold: np.ndarray  # (P,) int64: the agent's decision interval, in samples
    base: np.ndarray  # (P,) the PD law's gains
    kp: np.ndarray
    kd: np.ndarray


def _agent_of(c: Evaluable) -> Agent | None:
    if isinstance(c, Agent):
        return c
    if isinstance(c, QController):
        return c.agent
    return None


def policies(controllers: list[Evaluable], ts_s: float) -> Policies:
    """The controllers' parameters as arrays; TypeError for one the batch
    cannot drive (it runs only laws it can compile: Q-tables and P/PD)."""
    agents = [_agent_of(c) for c in controllers]
    for c, a in zip(controllers, agents):
        if a is None and not isinstance(c, PDController):
            raise TypeError(
                f"evaluate_batch drives trained agents and P/PD controllers,"
                f" not {type(c).__name__}: evaluate it with hil.eval.tries.evaluate"
            )
        if isinstance(c, PDController):
            if c.ts != ts_s:
                raise ValueError(
                    f"controller {c.name} is made for a {c.ts * 1e3:g} ms period"
                    f" and the robot samples every {ts_s * 1e3:g} ms"
                )
            if any(np.any(g != g[0]) for g in (c.base, c.kp, c.kd)):
                raise ValueError(
                    f"controller {c.name} holds a grid of gains: give one PDController per setting"
                )
    n = len(controllers)
    states = max([a.q.shape[1] for a in agents if a is not None], default=1)
    width = max([a.config.action_set.size for a in agents if a is not None], default=1)
    q = np.zeros((n, 2, states, width))
    act_l, act_r = np.zeros((n, width)), np.zeros((n, width))
    z, zi, zb = np.zeros(n), np.zeros(n, np.int64), np.zeros(n, bool)
    kind, n_actions, buckets, mimo, previous = zi.copy(), zi.copy(), zi.copy(), zb.copy(), zb.copy()
    hold = np.ones(n, np.int64)
    e_max, base, kp, kd = z.copy(), z.copy(), z.copy(), z.copy()
    for i, (c, a) in enumerate(zip(controllers, agents)):
        if a is None:
            kind[i] = PD_POLICY
            base[i], kp[i], kd[i] = c.base[0], c.kp[0], c.kd[0]
            continue
        aset = a.config.action_set
        kind[i] = Q_POLICY
        q[i, : a.q.shape[0], : a.q.shape[1], : aset.size] = a.q
        n_actions[i], mimo[i] = aset.size, aset.mimo
        act_l[i, : aset.size], act_r[i, : aset.size] = aset.left, aset.right
        buckets[i], e_max[i], previous[i] = a.encoder.buckets, a.encoder.e_max, a.encoder.previous
        hold[i] = a.config.hold
    return Policies(
        kind, q, n_actions, mimo, act_l, act_r, buckets, e_max, previous, hold, base, kp, kd
    )


@njit(cache=True, inline="always")
def wire_duty(d: float) -> float:
    """devices.device.quantize_one, compiled: clipped, in steps of 1e-4 (rint
    halves to even, as Python's round does)."""
    return np.rint(min(max(d, -1.0), 1.0) * DUTY_STEPS) / DUTY_STEPS


@per_step
def _drive(sp, ss, sensors, markers, rules, geometry, js, pol, p, i, reverse, stream, ts):
    """Robot i's whole try with policy p, as run_episode drives a SimDevice:
    (steps, summed reward). The order of the work, and of each sum, is the
    one-robot loop's, so every number comes out the same."""
    ss.rng[i] = stream  # SimDevice.start_episode: reseed, place, read
    physics.place_robot(sp, ss, i, reverse)
    physics.read_robot(sp, ss, i, sensors, markers)
    begin_robot(
        rules,
        geometry,
        js,
        i,
        sensors,
        markers,
        np.rint(ss.t[i] * 1e6) / 1e6,
        float(np.float32(ss.progress[i])),
        reverse,
    )
    kind, n, mimo = pol.kind[p], pol.n_actions[p], pol.mimo[p]
    buckets, e_max, use_prev = pol.buckets[p], pol.e_max[p], pol.previous[p]
    base, kp, kd = pol.base[p], pol.kp[p], pol.kd[p]
    fresh = True
    prev_symbol, prev_error = 0, 0.0
    hold, held_left, a0, a1 = pol.hold[p], 0, 0, 0
    steps, total = 0, 0.0
    while js.end[i] == RUNNING:
        e = js.error[i]
        if kind == Q_POLICY:  # QController.act
            cur = symbol(e, js.seen[i], buckets, e_max)
            prev = cur if fresh else prev_symbol
            s = state(cur, prev, symbol_count(buckets), use_prev)
            if held_left == 0:
                a0 = greedy(pol.q[p, 0], s, n)
                a1 = greedy(pol.q[p, 1], s, n) if mimo else a0
                held_left = hold
            held_left -= 1
            left, right = pol.act_left[p, a0], pol.act_right[p, a1]
            prev_symbol = cur
        else:  # hil.controllers.pd._act
            left, right = pd_duties(base, kp, kd, ts, e, e if fresh else prev_error)
            prev_error = e
        fresh = False
        left, right = wire_duty(left), wire_duty(right)
        physics.step_robot(sp, ss, i, left, right)
        physics.read_robot(sp, ss, i, sensors, markers)
        total += update_robot(
            rules,
            geometry,
            js,
            i,
            sensors,
            markers,
            np.rint(ss.t[i] * 1e6) / 1e6,
            left,
            right,
            float(np.float32(ss.progress[i])),
            float(np.float32(ss.off_track[i])),
            True,
        )
        steps += 1
    return steps, total


# The contexts come in by their parts: a parallel loop takes tuples one level deep.
@njit(parallel=True, cache=True, nogil=True)
def _drive_all(
    sp,
    ss,
    sensors,
    markers,
    rules,
    geometry,
    js,
    pol,
    policy,
    reverse,
    streams,
    ts,
    steps_out,
    reward_out,
):
    for i in prange(policy.size):
        steps_out[i], reward_out[i] = _drive(
            sp,
            ss,
            sensors,
            markers,
            rules,
            geometry,
            js,
            pol,
            policy[i],
            np.uint64(i),  # one type for the callee (hil/learning/trainer.py, _train_until)
            reverse[i],
            streams[i],
            ts,
        )


def evaluate_batch(
    controllers: list[Evaluable],
    profile: RobotProfile,
    track: Track,
    rules: EpisodeRules | None = None,
    tries: int = 5,
    seed: int = 0,
) -> list[list[EpisodeResult]]:
    """Each controller's `tries` tries on `track`, per controller and try:
    the results `hil eval --device sim --seed SEED --tries TRIES` gives each
    (the same directions and device seeds, hil.eval.episode.try_seeds(seed)).
    `rules`: those of `hil eval`, EpisodeRules.for_run(track, profile), by
    default; the operator judge needs a person and cannot run here."""
    rules = rules if rules is not None else EpisodeRules.for_run(track, profile)
    if rules.judge == "operator":
        raise ValueError(
            "the operator judge asks a person about every try: evaluate with"
            " hil.eval.tries.evaluate and a referee"
        )
    if tries < 1:
        raise ValueError(f"tries {tries}: expected at least 1")
    if not controllers:
        return []
    pol = policies(list(controllers), profile.ts_s)
    plan = try_seeds(seed, tries)
    c, n = len(controllers), len(controllers) * tries
    policy = np.repeat(np.arange(c, dtype=np.int64), tries)  # robot i: controller i // tries
    reverse = np.array([int(rev) for rev, _ in plan] * c, np.int64)
    streams = np.array([seed_states(dev_seed, 1)[0] for _, dev_seed in plan] * c, np.uint64)
    sim = BatchSim(profile, track, n=n)
    judged = EpisodeState(rules, ArrayGeometry.of(profile), n)
    sensors, markers = np.zeros((n, profile.sensor_count), bool), np.zeros((n, 2), bool)
    steps, reward = np.zeros(n, np.int64), np.zeros(n)
    # handed out a few robots at a time: a lap takes ten times as many steps as a
    # try that loses the line at once, so equal shares up front leave cores idle
    with parallel_chunksize(4):
        _drive_all(
            sim.params,
            sim.state,
            sensors,
            markers,
            *judged.judging,
            pol,
            policy,
            reverse,
            streams,
            profile.ts_s,
            steps,
            reward,
        )
    labels = [track.direction_label(bool(rev)) for rev, _ in plan]
    return [
        [
            verdict(
                judged,
                k * tries + t,
                True,
                int(steps[k * tries + t]),
                float(reward[k * tries + t]),
                labels[t],
            )
            for t in range(tries)
        ]
        for k in range(c)
    ]
