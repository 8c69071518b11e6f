"""Training many independent agents at once on the batched simulator.

Each agent drives its own simulated robot; when its episode ends the robot is
put back at the start in a fresh random direction (auto-reset) and the agent
goes on. The per-step work (simulator, rules, action choice, Q-update) is one
compiled kernel that spreads the agents over the CPU's cores; agents never
share state, so results do not depend on the batch or the number of cores.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from devices.world.profiles import RobotProfile
from devices.world.sim import physics
from devices.world.sim.batch import BatchSim
from devices.world.sim.per_step import per_step
from devices.world.sim.rng import seed_states, uniform
from devices.world.tracks import Track
from hil.learning.agent_file import Agent
from hil.learning.curves import EpisodeLog
from hil.learning.encoding import StateEncoder, state, symbol, symbol_count
from hil.learning.learners import LearnerConfig
from hil.learning.qlearning import choose, q_update, q_update_shared, temperature
from hil.rules import (
    RUNNING,
    ArrayGeometry,
    EpisodeRules,
    Judging,
    begin_robot,
    is_terminal,
    judge_state,
    score_value,
    update_robot,
)
from logs.frame_json import TRAINING, TRAINING_AT as C


class Agents(NamedTuple):
    q: np.ndarray  # (N, 2, states, A) float64
    n_actions: np.ndarray  # (N,) int64
    mimo: np.ndarray  # (N,) bool
    annealing: np.ndarray  # (N,) bool
    epsilon: np.ndarray
    beta: np.ndarray
    alpha: np.ndarray
    gamma: np.ndarray
    hold: np.ndarray  # (N,) int64: samples each chosen action is held for
    shared: np.ndarray  # (N,) bool: MIMO tables update towards one shared target
    act_left: np.ndarray  # (N, A)
    act_right: np.ndarray
    rng: np.ndarray  # (N,) uint64: exploration and directions
    episode: np.ndarray  # (N,) episodes finished
    temperature: np.ndarray  # current T (annealing agents)
    schedule_from: np.ndarray  # (N,) episodes before this run that eq (24)'s t counts (fine-tuning)
    prev_symbol: np.ndarray
    held_left: np.ndarray  # (N,) samples the held action has still to run
    held: np.ndarray  # (N, 2) int64: the held action of each table
    held_state: np.ndarray  # (N,) int64: the learner state the held action was chosen in
    held_return: np.ndarray  # (N,) its rewards so far, discounted per sample
    held_discount: np.ndarray  # (N,) gamma to the power of the samples it has run
    ep_steps: np.ndarray
    ep_explored: np.ndarray
    ep_reward: np.ndarray
    # results, (N, episodes)
    r_score: np.ndarray
    r_segments: np.ndarray
    r_time: np.ndarray
    r_end: np.ndarray
    r_steps: np.ndarray
    r_reward: np.ndarray
    r_explore: np.ndarray  # fraction of exploratory actions in the episode
    r_reverse: np.ndarray
    r_param: np.ndarray  # T or epsilon during the episode


class Learner(NamedTuple):
    """The agents and how they see a frame."""

    agents: Agents
    encoder: StateEncoder


class World(NamedTuple):
    """The simulated robots and what their sensors read last."""

    params: physics.SimParams
    state: physics.SimState
    streams: np.ndarray  # (N, episodes) uint64: each episode's noise stream (episode_seeds)
    sensors: np.ndarray  # (N, count) bool
    markers: np.ndarray  # (N, 2) bool


class Capture(NamedTuple):
    """What the log keeps of training episodes: the frames of the sampled
    ones (episode numbers that are multiples of `every`), captured only while
    such an episode runs; and, for the best episode so far, not its frames
    but what it started from (Q-tables and random streams), from which
    BatchTrainer.best_frames runs it again, frame for frame. Rows: frame 0
    (no command), then each frame with the command that led to it; their
    columns are the log's (logs.frame_json.TRAINING)."""

    every: int  # 0: keep no samples
    best_on: bool
    on: np.ndarray  # (N,) bool: capturing the episode being driven
    cur: np.ndarray  # (N, L, len(TRAINING))
    cur_len: np.ndarray
    sample: np.ndarray
    sample_len: np.ndarray
    sample_ep: np.ndarray  # episode number (from 1) held in `sample`, 0 if none new
    start_q: np.ndarray  # (N, 2, states, A): the Q-tables when the current episode began
    start_rng: np.ndarray  # (N, 2) uint64: the agent's and the robot's streams then
    best_q: np.ndarray  # the same for the best episode so far
    best_rng: np.ndarray
    best_ep: np.ndarray
    best_score: np.ndarray


@per_step
def _capture_row(cap, w, js, i, left, right, reward, st, a0, a1, explored):
    j = cap.cur_len[i]
    if j >= cap.cur.shape[1]:
        return
    row = cap.cur[i, j]
    ss, sensors, markers = w.state, w.sensors, w.markers
    mask = 0
    for b in range(sensors.shape[1]):
        if sensors[i, b]:
            mask |= 1 << b
    row[C.t_s] = ss.t[i]
    row[C.sensors] = mask
    row[C.markers] = (1 if markers[i, 0] else 0) | (2 if markers[i, 1] else 0)
    row[C.left], row[C.right], row[C.reward] = left, right, reward
    row[C.state], row[C.a0], row[C.a1] = st, a0, a1
    row[C.explored] = 1.0 if explored else 0.0
    row[C.x], row[C.y], row[C.heading] = ss.x[i], ss.y[i], ss.heading[i]
    row[C.progress_m], row[C.off_track_m] = ss.progress[i], ss.off_track[i]
    row[C.error] = js.error[i]
    cap.cur_len[i] = j + 1


@njit(cache=True, inline="always")
def _copy_row(dst, src, i, first=-1):
    """dst[i, :first] = src[i, :first] (all of row i by default), element by
    element: numba's slice assignment may allocate, which a per_step function
    cannot."""
    a, b = dst[i].reshape(-1), src[i].reshape(-1)
    stop = a.size if first < 0 else first * (a.size // dst.shape[1])
    for k in range(stop):
        a[k] = b[k]


@per_step
def _remember_start(cap, ag, ss, i):
    """Before episode ag.episode[i] + 1 draws anything: what it starts from."""
    cap.on[i] = cap.every > 0 and (ag.episode[i] + 1) % cap.every == 0
    if cap.best_on:
        _copy_row(cap.start_q, ag.q, i)
        cap.start_rng[i, 0] = ag.rng[i]
        cap.start_rng[i, 1] = ss.rng[i]


@per_step
def _keep(cap, i, episode, score):
    n = cap.cur_len[i]
    if cap.on[i]:
        _copy_row(cap.sample, cap.cur, i, n)
        cap.sample_len[i] = n
        cap.sample_ep[i] = episode
    if cap.best_on and score > cap.best_score[i]:
        _copy_row(cap.best_q, cap.start_q, i)
        _copy_row(cap.best_rng, cap.start_rng, i)
        cap.best_ep[i] = episode
        cap.best_score[i] = score


def make_capture(n: int, every: int, best: bool, max_steps: int, q_shape: tuple) -> Capture:
    """every: keep episodes every, 2 every, ... (0: none); best: and the best one."""
    rows = max_steps + 2 if every > 0 else 1
    z = lambda shape, dtype=float: np.zeros(shape, dtype)  # noqa: E731
    q = (n, *q_shape) if best else (n, 1, 1, 1)
    width = len(TRAINING)
    return Capture(
        every,
        best,
        z(n, bool),
        z((n, rows, width)),
        z(n, np.int64),
        z((n, rows, width)),
        z(n, np.int64),
        z(n, np.int64),
        z(q),
        z((n, 2), np.uint64),
        z(q),
        z((n, 2), np.uint64),
        z(n, np.int64),
        np.full(n, -np.inf),
    )


@per_step
def draw_direction(ag, i) -> int:
    """The next episode's direction (1: reverse), from agent i's stream."""
    return 1 if uniform(ag.rng, i) < 0.5 else 0


@per_step
def start_learning(ag, enc, js, i):
    """Agent i's episode begins, once the judge has begun it (js)."""
    ag.prev_symbol[i] = symbol(js.error[i], js.seen[i], enc.buckets, enc.e_max)
    ag.held_left[i] = 0  # the first frame chooses
    ag.held_return[i], ag.held_discount[i] = 0.0, 1.0
    ag.temperature[i] = temperature(ag.beta[i], ag.schedule_from[i] + ag.episode[i] + 1)  # eq (24)
    ag.ep_steps[i] = 0
    ag.ep_explored[i] = 0
    ag.ep_reward[i] = 0.0


# The learning of one frame, in the pieces the batched kernel (_step) and the
# device loop (choose_step, learn_step) both call. Each takes arrays and
# numbers, not the Agents tuple, and they and _step are inlined (numba's
# inline="always") into _train_agent: a call that takes a context's tuples
# passes every field of every array in them (hundreds of words a step), and
# under numba's reference counting each array was counted on the way in and
# out. The per-step functions are compiled without those counts (per_step);
# the calls left each step are the physics' and the rules'.
@njit(cache=True, inline="always")
def _choose(
    q,
    rng,
    i,
    prev,
    n,
    mimo,
    annealing,
    eps,
    temp,
    error,
    seen,
    buckets,
    e_max,
    previous,
    hold,
    held_left,
    held,
    held_state,
):
    """Agent i's choice for its frame: (the frame's symbol, the learner state,
    the action of each table, explored?); q: its tables (2, states, A). An
    action is chosen every `hold` frames and held in between (held_left,
    held, held_state: agent i's countdown, held actions and the state they
    were chosen in); a held frame draws nothing."""
    cur = symbol(error, seen, buckets, e_max)
    s = state(cur, prev, symbol_count(buckets), previous)
    if held_left[i] > 0:
        held_left[i] -= 1
        return cur, s, held[i, 0], held[i, 1], False
    a0, x0 = choose(q[0], s, n, annealing, eps, temp, rng, i)
    a1, x1 = a0, False
    if mimo:
        a1, x1 = choose(q[1], s, n, annealing, eps, temp, rng, i)
    held_left[i] = hold - 1
    held[i, 0], held[i, 1] = a0, a1
    held_state[i] = s
    return cur, s, a0, a1, x0 or x1


@njit(cache=True, inline="always")
def _learn(
    q,
    i,
    cur,
    a0,
    a1,
    r,
    n,
    mimo,
    shared,
    alpha,
    gamma,
    error,
    seen,
    end,
    buckets,
    e_max,
    previous,
    held_left,
    held_state,
    held_return,
    held_discount,
):
    """Eq (22) on each table for the decision that frame (error, seen) and
    the judge's end closed: with actions held for several frames, an update
    at the end of the hold (or of the episode) from the state the action was
    chosen in, its rewards discounted per frame and the future by gamma to
    the frames it ran (a semi-Markov step; one frame: eq (22) as written)."""
    g = held_return[i] + held_discount[i] * r
    discount = held_discount[i] * gamma
    if held_left[i] > 0 and end == RUNNING:
        held_return[i], held_discount[i] = g, discount
        return
    held_return[i], held_discount[i] = 0.0, 1.0
    s = held_state[i]
    nxt = symbol(error, seen, buckets, e_max)
    s2 = state(nxt, cur, symbol_count(buckets), previous)
    terminal = is_terminal(end)
    if mimo and shared:
        q_update_shared(q[0], q[1], s, a0, a1, g, s2, n, alpha, discount, terminal)
        return
    q_update(q[0], s, a0, g, s2, n, alpha, discount, terminal)
    if mimo:
        q_update(q[1], s, a1, g, s2, n, alpha, discount, terminal)


@njit(cache=True, inline="always")
def _tally(prev_symbol, ep_steps, ep_explored, ep_reward, i, cur, explored, r):
    prev_symbol[i] = cur
    ep_steps[i] += 1
    if explored:
        ep_explored[i] += 1
    ep_reward[i] += r


@per_step
def finish_episode(ag, js, i) -> None:
    """Agent i's ended episode into its results; its episode count goes on."""
    k = ag.episode[i]
    ag.r_score[i, k] = score_value(js.segments[i], js.t[i])
    ag.r_segments[i, k] = js.segments[i]
    ag.r_time[i, k] = js.t[i]
    ag.r_end[i, k] = js.end[i]
    ag.r_steps[i, k] = ag.ep_steps[i]
    ag.r_reward[i, k] = ag.ep_reward[i]
    ag.r_explore[i, k] = ag.ep_explored[i] / ag.ep_steps[i]
    ag.r_reverse[i, k] = 1 if js.reverse[i] else 0
    ag.r_param[i, k] = ag.temperature[i] if ag.annealing[i] else ag.epsilon[i]
    ag.episode[i] = k + 1


@per_step
def choose_step(ag, enc, js, i):
    """Agent i's action for the frame the judge saw last: (the frame's symbol,
    the learner state, the action of each table, explored?)."""
    return _choose(
        ag.q[i],
        ag.rng,
        i,
        ag.prev_symbol[i],
        ag.n_actions[i],
        ag.mimo[i],
        ag.annealing[i],
        ag.epsilon[i],
        ag.temperature[i],
        js.error[i],
        js.seen[i],
        enc.buckets,
        enc.e_max,
        enc.previous,
        ag.hold[i],
        ag.held_left,
        ag.held,
        ag.held_state,
    )


@per_step
def learn_step(ag, enc, js, i, cur, s, a0, a1, explored, r) -> bool:
    """Eq (22) for the transition the judge just closed (reward r); at the
    episode's end, its results. True when the episode ended."""
    _learn(
        ag.q[i],
        i,
        cur,
        a0,
        a1,
        r,
        ag.n_actions[i],
        ag.mimo[i],
        ag.shared[i],
        ag.alpha[i],
        ag.gamma[i],
        js.error[i],
        js.seen[i],
        js.end[i],
        enc.buckets,
        enc.e_max,
        enc.previous,
        ag.held_left,
        ag.held_state,
        ag.held_return,
        ag.held_discount,
    )
    _tally(ag.prev_symbol, ag.ep_steps, ag.ep_explored, ag.ep_reward, i, cur, explored, r)
    if js.end[i] == RUNNING:
        return False
    finish_episode(ag, js, i)
    return True


@per_step
def _start(w, jd, le, cap, i):
    ag, enc, ss, js = le.agents, le.encoder, w.state, jd.state
    _remember_start(cap, ag, ss, i)
    rev = draw_direction(ag, i)
    ss.rng[i] = w.streams[i, ag.episode[i]]  # the episode's noise, from its seed
    physics.place_robot(w.params, ss, i, rev)
    physics.read_robot(w.params, ss, i, w.sensors, w.markers)
    begin_robot(
        jd.rules,
        jd.geometry,
        js,
        i,
        w.sensors,
        w.markers,
        0.0,
        float(np.float32(ss.progress[i])),
        rev,
    )
    start_learning(ag, enc, js, i)
    cap.cur_len[i] = 0
    if cap.on[i]:
        _capture_row(cap, w, js, i, np.nan, np.nan, 0.0, -1, -1, -1, False)


@njit(cache=True, inline="always")
def _step(sp, ss, streams, sensors, markers, rules, geometry, js, ag, enc, cap, i):
    """One step of agent i; returns True when its episode ended. It takes the
    contexts' parts (World, Judging, Learner in turn), not the contexts, and
    does choose_step's and learn_step's work by their pieces: see _choose."""
    cur, s, a0, a1, explored = _choose(
        ag.q[i],
        ag.rng,
        i,
        ag.prev_symbol[i],
        ag.n_actions[i],
        ag.mimo[i],
        ag.annealing[i],
        ag.epsilon[i],
        ag.temperature[i],
        js.error[i],
        js.seen[i],
        enc.buckets,
        enc.e_max,
        enc.previous,
        ag.hold[i],
        ag.held_left,
        ag.held,
        ag.held_state,
    )
    dl, dr = ag.act_left[i, a0], ag.act_right[i, a1]
    physics.step_robot(sp, ss, i, dl, dr)
    physics.read_robot(sp, ss, i, sensors, markers)
    # judged at the wire's precision, as a device's frame carries it (SimDevice)
    r = update_robot(
        rules,
        geometry,
        js,
        i,
        sensors,
        markers,
        np.rint(ss.t[i] * 1e6) / 1e6,
        dl,
        dr,
        float(np.float32(ss.progress[i])),
        float(np.float32(ss.off_track[i])),
        True,
    )
    _learn(
        ag.q[i],
        i,
        cur,
        a0,
        a1,
        r,
        ag.n_actions[i],
        ag.mimo[i],
        ag.shared[i],
        ag.alpha[i],
        ag.gamma[i],
        js.error[i],
        js.seen[i],
        js.end[i],
        enc.buckets,
        enc.e_max,
        enc.previous,
        ag.held_left,
        ag.held_state,
        ag.held_return,
        ag.held_discount,
    )
    _tally(ag.prev_symbol, ag.ep_steps, ag.ep_explored, ag.ep_reward, i, cur, explored, r)
    if cap.on[i]:
        _capture_row(
            cap, World(sp, ss, streams, sensors, markers), js, i, dl, dr, r, s, a0, a1, explored
        )
    if js.end[i] == RUNNING:
        return False
    finish_episode(ag, js, i)
    if cap.on[i] or cap.best_on:
        k = ag.episode[i]
        _keep(cap, i, k, ag.r_score[i, k - 1])
    return True


@per_step
def _start_all(w, jd, le, cap):
    for i in range(w.state.x.size):
        _start(w, jd, le, cap, i)


@per_step
def _run_one_episode(w, jd, le, cap):
    """Agent 0's next episode from start to end (re-running a kept one)."""
    _start(w, jd, le, cap, 0)
    while not _step(
        w.params,
        w.state,
        w.streams,
        w.sensors,
        w.markers,
        jd.rules,
        jd.geometry,
        jd.state,
        le.agents,
        le.encoder,
        cap,
        0,
    ):
        pass


@per_step
def _train_agent(
    sim_params,
    sim_state,
    streams,
    sensors,
    markers,
    rules,
    geometry,
    judge,
    agents,
    encoder,
    cap,
    i,
    target,
):
    """Agent i's steps until it has trained `target` episodes; how many it took.
    _step is inlined here (see _choose)."""
    steps = 0
    while agents.episode[i] < target:
        steps += 1
        if _step(
            sim_params,
            sim_state,
            streams,
            sensors,
            markers,
            rules,
            geometry,
            judge,
            agents,
            encoder,
            cap,
            i,
        ):
            if agents.episode[i] < agents.r_score.shape[1]:
                _start(
                    World(sim_params, sim_state, streams, sensors, markers),
                    Judging(rules, geometry, judge),
                    Learner(agents, encoder),
                    cap,
                    i,
                )
    return steps


# nogil: a terminal UI (or any other thread) keeps running while agents train.
# The contexts come in by their parts: a parallel loop takes tuples one level deep.
@njit(parallel=True, cache=True, nogil=True)
def _train_until(
    sim_params,
    sim_state,
    streams,
    sensors,
    markers,
    rules,
    geometry,
    judge,
    agents,
    encoder,
    cap,
    target,
    steps_out,
):
    for i in prange(target.size):
        # np.uint64: prange's index is int64 as numba types the loop and uint64
        # in the parallel loop it makes, so the callee was compiled twice (the
        # trainer's about a minute each); uint64, the one that ran, indexes
        # without the negative-index check: int64 here cost 12-14% of the rate
        steps_out[i] += _train_agent(
            sim_params,
            sim_state,
            streams,
            sensors,
            markers,
            rules,
            geometry,
            judge,
            agents,
            encoder,
            cap,
            np.uint64(i),
            target[i],
        )


@dataclass
class Progress:
    episodes_done: int  # the slowest agent's count
    episodes_total: int
    recent_mean: float  # mean score over the last 100 episodes of all agents
    best: float
    exploration: float  # mean T or epsilon now
    steps_per_s: float
    eta_s: float


def episode_seeds(seed: int, episodes: int) -> np.ndarray:
    """The device seed of each of an agent's episodes (what EpisodeStart
    carries): from the agent's seed and the episode's number alone, so a
    batched run, a run on a device and a resumed run drive the same episodes."""
    return np.random.default_rng([seed, 0x5EED]).integers(2**31, size=episodes)


def episode_streams(seeds: np.ndarray) -> np.ndarray:
    """The noise stream each seed gives a simulated robot (BatchSim.reseed)."""
    return np.array([seed_states(int(s), 1)[0] for s in seeds], np.uint64)


def make_agents(
    learners: list[LearnerConfig], seeds: list[int], episodes: int, encoder: StateEncoder
) -> Agents:
    """N fresh agents, each with its own stream from its seed alone."""
    n = len(learners)
    width = max(c.action_set.size for c in learners)
    z = lambda dtype=float: np.zeros(n, dtype)  # noqa: E731
    zr = lambda dtype=float: np.zeros((n, episodes), dtype)  # noqa: E731
    act_l, act_r = np.zeros((n, width)), np.zeros((n, width))
    for i, c in enumerate(learners):
        act_l[i, : c.action_set.size] = c.action_set.left
        act_r[i, : c.action_set.size] = c.action_set.right
    return Agents(
        q=np.repeat(
            np.array([c.q_init for c in learners], float), 2 * encoder.states * width
        ).reshape(n, 2, encoder.states, width),
        n_actions=np.array([c.action_set.size for c in learners], np.int64),
        mimo=np.array([c.action_set.mimo for c in learners]),
        annealing=np.array([c.annealing for c in learners]),
        epsilon=np.array([c.epsilon for c in learners], float),
        beta=np.array([c.beta for c in learners], float),
        alpha=np.array([c.alpha for c in learners], float),
        gamma=np.array([c.gamma for c in learners], float),
        hold=np.array([c.hold for c in learners], np.int64),
        shared=np.array([c.mimo_update == "shared" for c in learners]),
        act_left=act_l,
        act_right=act_r,
        rng=np.array([seed_states(s, 2)[0] for s in seeds], np.uint64),  # exploration, directions
        episode=z(np.int64),
        temperature=z(),
        schedule_from=z(np.int64),
        prev_symbol=z(np.int64),
        held_left=z(np.int64),
        held=np.zeros((n, 2), np.int64),
        held_state=z(np.int64),
        held_return=z(),
        held_discount=np.ones(n),
        ep_steps=z(np.int64),
        ep_explored=z(np.int64),
        ep_reward=z(),
        r_score=zr(),
        r_segments=zr(np.int64),
        r_time=zr(),
        r_end=zr(np.int8),
        r_steps=zr(np.int64),
        r_reward=zr(),
        r_explore=zr(),
        r_reverse=zr(np.int8),
        r_param=zr(),
    )


def agent_of(
    config: LearnerConfig, encoder: StateEncoder, agents: Agents, i: int, seed: int, meta: dict
) -> Agent:
    """Agent i of a batch as an agent file holds it."""
    tables = 2 if config.action_set.mimo else 1
    q = agents.q[i, :tables, :, : config.action_set.size].copy()
    return Agent(config, encoder, q, seed, meta)


def curve_of(agents: Agents, i: int) -> EpisodeLog:
    """Agent i's episodes so far."""
    a, k = agents, int(agents.episode[i])
    return EpisodeLog(
        score=a.r_score[i, :k].copy(),
        segments=a.r_segments[i, :k].copy(),
        time_s=a.r_time[i, :k].copy(),
        end=a.r_end[i, :k].copy(),
        steps=a.r_steps[i, :k].copy(),
        reward=a.r_reward[i, :k].copy(),
        explored=a.r_explore[i, :k].copy(),
        reverse=a.r_reverse[i, :k].copy(),
        exploration=a.r_param[i, :k].copy(),
    )


class BatchTrainer:
    """N independent agents (learner configs and seeds), trained together."""

    def __init__(
        self,
        profile: RobotProfile,
        track: Track,
        learners: list[LearnerConfig],
        seeds: list[int],
        episodes: int,
        encoder: StateEncoder,
        rules: EpisodeRules | None = None,
        capture_every: int = 0,
        capture_best: bool = False,
    ) -> None:
        assert len(learners) == len(seeds)
        self.profile, self.track, self.learners, self.seeds = profile, track, learners, seeds
        self.episodes, self.encoder = episodes, encoder
        n = len(learners)
        self.rules = rules or EpisodeRules.for_run(track, profile)
        sim = BatchSim(profile, track, n=n)
        # one stream per episode, which depends on the seed alone: seeds shared by
        # several agents (learners x seeds) are worked out once
        by_seed = {s: episode_streams(episode_seeds(s, episodes)) for s in set(seeds)}
        streams = np.array([by_seed[s] for s in seeds])
        self.world = World(
            sim.params,
            sim.state,
            streams,
            np.zeros((n, profile.sensor_count), bool),
            np.zeros((n, 2), bool),
        )
        self.judging = Judging(self.rules, ArrayGeometry.of(profile), judge_state(n))
        agents = make_agents(learners, seeds, episodes, encoder)
        self.learner = Learner(agents, encoder)
        self.steps = np.zeros(n, np.int64)
        self.elapsed_s = 0.0
        self.max_steps = int(np.ceil(self.rules.time_limit_s / profile.ts_s))
        self.capture = make_capture(
            n, capture_every, capture_best, self.max_steps, agents.q.shape[1:]
        )
        _start_all(self.world, self.judging, self.learner, self.capture)

    @property
    def agents(self) -> Agents:
        return self.learner.agents

    def run(
        self, progress=None, report_every_s: float = 0.25, on_episodes=None, on_frames=None
    ) -> None:
        """Train every agent for its episodes; `progress(Progress)` now and then,
        `on_episodes(agent, first, last)` for the episodes each agent finished
        since the last report (read them with `curve`), and
        `on_frames(agent, episode, rows)` for each captured sample episode."""
        started = time.perf_counter()
        self._reported = self.agents.episode.copy()
        self._on_episodes = on_episodes
        self._on_frames = on_frames
        try:
            self._run(started, progress, report_every_s)
        except BaseException:
            # a Ctrl-C lands as the compiled loop returns: the episodes it just
            # trained are in the agents, so they go to the callbacks (the log) too
            with contextlib.suppress(Exception):  # the first error is the one to raise
                self._report()
            raise
        finally:
            self.elapsed_s += time.perf_counter() - started

    def _run(self, started: float, progress, report_every_s: float) -> None:
        chunk, done = 1, int(self.agents.episode.min())
        every = self.capture.every
        while done < self.episodes:
            end = min(done + chunk, self.episodes)
            if every > 0:  # a chunk ends on the next kept episode: one sample per call
                end = min(end, (done // every + 1) * every)
            target = np.full(len(self.seeds), end, np.int64)
            t0 = time.perf_counter()
            _train_until(
                *self.world, *self.judging, *self.learner, self.capture, target, self.steps
            )
            took = time.perf_counter() - t0
            done = int(target[0])
            # aim for a report every report_every_s
            chunk = max(1, min(500, int(chunk * report_every_s / max(took, 1e-3))))
            self._report()
            if progress is not None:
                progress(self.progress(done, started))

    def _report(self) -> None:
        """The sample episodes captured and the episodes finished since the
        last report, to the callbacks; nothing twice."""
        if self._on_frames is not None:
            for i in np.nonzero(self.capture.sample_ep)[0]:
                n = int(self.capture.sample_len[i])
                episode = int(self.capture.sample_ep[i])
                self.capture.sample_ep[i] = 0
                self._on_frames(int(i), episode, self.capture.sample[i, :n])
        if self._on_episodes is not None:
            for i in range(len(self.seeds)):
                now_done, first = int(self.agents.episode[i]), int(self._reported[i])
                if now_done > first:
                    self._reported[i] = now_done
                    self._on_episodes(i, first, now_done)

    def best_frames(self, i: int) -> tuple[int, np.ndarray] | None:
        """The best episode so far of agent i and its frames, if kept: run
        again from the Q-tables and random streams it started from (the same
        compiled step, so the same frames); ValueError if it came out
        otherwise than recorded."""
        cap = self.capture
        if not cap.best_on or cap.best_ep[i] == 0:
            return None
        episode = int(cap.best_ep[i])
        one = slice(i, i + 1)
        ag = Agents(*(a[one].copy() for a in self.agents))
        ag.q[0], ag.rng[0], ag.episode[0] = cap.best_q[i], cap.best_rng[i, 0], episode - 1
        w = self.world
        ss = type(w.state)(*(a[one].copy() for a in w.state))
        ss.rng[0] = cap.best_rng[i, 1]
        rerun = make_capture(1, 1, False, self.max_steps, ())
        _run_one_episode(
            World(w.params, ss, w.streams[one], w.sensors[one].copy(), w.markers[one].copy()),
            self.judging._replace(state=judge_state(1)),
            Learner(ag, self.encoder),
            rerun,
        )
        k = episode - 1
        if (ag.r_score[0, k], ag.r_steps[0, k]) != (
            self.agents.r_score[i, k],
            self.agents.r_steps[i, k],
        ):
            raise ValueError(
                f"agent {i}, episode {episode}: run again it scored"
                f" {ag.r_score[0, k]} in {ag.r_steps[0, k]} steps, not"
                f" {self.agents.r_score[i, k]} in {self.agents.r_steps[i, k]}"
            )
        return episode, rerun.cur[0, : int(rerun.cur_len[0])].copy()

    def agent(self, i: int, meta: dict) -> Agent:
        """Agent i as trained so far (its Q-tables, config and seed)."""
        return agent_of(
            self.learners[i],
            self.encoder,
            self.agents,
            i,
            self.seeds[i],
            {**meta, "episodes": int(self.agents.episode[i])},
        )

    def curve(self, i: int) -> EpisodeLog:
        """Agent i's episodes so far."""
        return curve_of(self.agents, i)

    def progress(self, done: int, started: float) -> Progress:
        elapsed = time.perf_counter() - started
        lo = max(0, done - 100)
        recent = self.agents.r_score[:, lo:done]
        rate = self.steps.sum() / max(elapsed, 1e-9)
        eta = elapsed / max(done, 1) * (self.episodes - done)
        param = np.where(self.agents.annealing, self.agents.temperature, self.agents.epsilon)
        return Progress(
            done,
            self.episodes,
            float(recent.mean()) if done else float("nan"),
            float(self.agents.r_score[:, :done].max()) if done else float("nan"),
            float(param.mean()),
            rate,
            eta,
        )
