"""evaluate_batch against the one-robot loop of `hil eval --device sim`: the
same tries, number for number."""

import numpy as np
import pytest

from devices.world.profiles import default_profile, resolve_profile
from devices.world.sim_device import SimDevice
from devices.world.tracks import resolve_track
from hil.controllers.pd import make_p, make_pd
from hil.controllers.q_agent import QController
from hil.eval.batch_tries import evaluate_batch
from hil.eval.episode import try_seeds
from hil.eval.tries import evaluate_on_device
from hil.learning.agent_file import Agent
from hil.learning.encoding import StateEncoder
from hil.learning.learners import learner
from hil.learning.trainer import BatchTrainer
from hil.reproduce.run import reproduce
from hil.rules import EpisodeRules

COMPLEX = resolve_track("paper-complex")
TRIES, SEED = 5, 3  # seed 3's five tries go both ways (checked below)


def on_device(controller, profile, track, tries=TRIES, seed=SEED, judge=None):
    """What `hil eval --device sim` runs: evaluate_on_device on an open SimDevice."""
    device = SimDevice(profile, track)
    device.open()
    try:
        return evaluate_on_device(device, controller, profile, track, tries, seed, judge)[1]
    finally:
        device.close()


def trained(profile, episodes=150):
    """Agents of four learners, seeds and action sets, trained briefly (the
    batched trainer, as hil reproduce trains them) on paper-train."""
    configs = [
        learner("eps-miso"),
        learner("sa-miso"),
        learner("sa-mimo"),
        learner("sa-miso", actions="miso5"),
    ]
    seeds = [0, 1, 2, 5]
    enc = StateEncoder.for_profile(profile)
    bt = BatchTrainer(profile, resolve_track("paper-train"), configs, seeds, episodes, enc)
    bt.run()
    return [bt.agent(i, {}) for i in range(len(configs))]


@pytest.mark.parametrize("robot", ["paper", "paper-real"])
def test_every_try_equals_hil_eval_on_the_sim_device(robot):
    profile = default_profile() if robot == "paper" else resolve_profile(robot)
    assert profile.name == robot
    agents = trained(profile)
    controllers = [*agents, QController(agents[0]), make_p(profile.ts_s), make_pd(profile.ts_s)]
    batch = evaluate_batch(controllers, profile, COMPLEX, tries=TRIES, seed=SEED)
    assert len(batch) == len(controllers) and all(len(b) == TRIES for b in batch)
    for k, c in enumerate(controllers):
        one = QController(c) if isinstance(c, Agent) else c
        device = on_device(one, profile, COMPLEX)
        assert batch[k] == device, f"controller {k} ({one.name})"
    ends = {r.end for b in batch for r in b}
    # the comparison covers driving: laps completed (PD) and episodes that end otherwise
    assert "complete" in ends and len(ends) >= 2
    # and both directions of the course
    assert {r.direction for b in batch for r in b} == {
        COMPLEX.direction_label(False),
        COMPLEX.direction_label(True),
    }


def test_a_try_plan_of_both_directions():
    assert {rev for rev, _ in try_seeds(SEED, TRIES)} == {False, True}


def test_the_markers_judge_and_another_track_as_hil_eval_judges_them():
    profile = default_profile()
    track = resolve_track("paper-train")
    rules = EpisodeRules.for_run(track, profile, "markers")
    pd = make_pd(profile.ts_s, kp=6.0)
    batch = evaluate_batch([pd], profile, track, rules, tries=3, seed=11)
    assert batch[0] == on_device(make_pd(profile.ts_s, kp=6.0), profile, track, 3, 11, "markers")
    assert {r.judge for r in batch[0]} == {"markers"}


def test_results_do_not_depend_on_the_rest_of_the_batch():
    profile = default_profile()
    p, pd = make_p(profile.ts_s), make_pd(profile.ts_s)
    alone = evaluate_batch([pd], profile, COMPLEX, tries=2, seed=1)
    together = evaluate_batch([p, pd, p], profile, COMPLEX, tries=2, seed=1)
    assert together[1] == alone[0] and together[0] == together[2]


def test_what_the_batch_cannot_drive_gets_a_clear_error():
    profile = default_profile()
    with pytest.raises(TypeError, match="not object: evaluate it with hil.eval.tries.evaluate"):
        evaluate_batch([object()], profile, COMPLEX)
    with pytest.raises(ValueError, match="operator judge asks a person"):
        evaluate_batch(
            [make_p(profile.ts_s)],
            profile,
            COMPLEX,
            EpisodeRules.for_run(COMPLEX, profile, "operator"),
        )
    with pytest.raises(ValueError, match="holds a grid of gains"):
        evaluate_batch([make_p(profile.ts_s, n=2, kp=np.array([1.0, 2.0]))], profile, COMPLEX)
    with pytest.raises(ValueError, match="made for a 5 ms period"):
        evaluate_batch([make_p(0.005)], profile, COMPLEX)
    assert evaluate_batch([], profile, COMPLEX) == []


def test_reproduce_scores_every_controller_as_hil_eval_does():
    profile = default_profile()
    rep = reproduce(
        profile, resolve_track("paper-train"), COMPLEX, seeds=[4], episodes=40, tries=2, eval_seed=9
    )
    for run in rep.runs:
        if run.agent is not None:
            controller = QController(run.agent)
        else:
            controller = (make_p if run.name == "p" else make_pd)(profile.ts_s)
        assert run.tries == on_device(controller, profile, COMPLEX, 2, 9), run.name
