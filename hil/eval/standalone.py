"""A policy running on board (stand-alone mode) as a `Play` for the
evaluation runner (hil.eval.tries): the firmware drives from its own sensor
pins with no host; the harness plays the operator (placing the robot,
pressing start and stop) and the bench's judge (hil.judge) judges each
episode from the world's frames and the motor pins."""

from __future__ import annotations

from devices.device import MotorCommand
from devices.robots.fil.rig import Rig
from hil.eval.tries import Play
from hil.judge import EpisodeResult, Judge
from hil.rules import ArrayGeometry, EpisodeRules

SLICE_S = 0.01
OPERATOR_HEADROOM_S = 0.1  # the press and the firmware's debounce, before the first sample
GRACE_S = 1.0  # beyond the time limit before we call it stuck (it never should be)


def standalone_episode(
    rig: Rig,
    rules: EpisodeRules,
    geometry: ArrayGeometry,
    reverse: bool,
    seed: int,
    direction: str,
    on_frame=None,
) -> EpisodeResult:
    """One episode on board. `on_frame(frame, command, state, reward)` sees
    every frame as in hil.eval.episode.run_episode, the command being the duties
    the motor pins carried through the step."""
    judge = Judge(rules, geometry)

    def judge_step(frame, duties) -> None:
        if not judge.running:
            return
        reward = judge.update(frame, duties[0], duties[1])
        if on_frame is not None:
            on_frame(frame, MotorCommand(judge.steps, *duties), judge.state, reward)

    rig.start(reverse, seed, host=False)
    judge.begin(rig.world.frame, reverse)
    if on_frame is not None:
        on_frame(rig.world.frame, None, judge.state, 0.0)
    rig.on_step = judge_step
    h = rig.h
    give_up = h.cycle + h.cycles(OPERATOR_HEADROOM_S + rules.time_limit_s + GRACE_S)
    while judge.running and h.cycle < give_up:
        rig.advance(h.cycle + h.cycles(SLICE_S))
    rig.on_step = None
    rig.halt()
    rig.press_once()  # the operator picks the robot up: motors off
    settle = h.cycle + h.cycles(0.1)
    while h.cycle < settle:
        rig.advance(settle)
    if judge.running:
        return judge.result(direction, "the episode did not end within its time limit", "timeout")
    return judge.result(direction)


def on_board(rig: Rig, rules: EpisodeRules, geometry: ArrayGeometry) -> Play:
    """The policy on board, one try at a time."""

    def play(reverse: bool, seed: int, direction: str, on_frame) -> EpisodeResult:
        return standalone_episode(rig, rules, geometry, reverse, seed, direction, on_frame)

    return play
