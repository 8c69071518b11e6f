"""The learner's choices beyond the paper's text (docs/learning.md): the
decision interval, the MIMO learner's shared update and joint table, the
chosen defaults beside the paper's, and their files."""

import numpy as np
import pytest

from devices.world.profiles import resolve_profile
from devices.world.tracks import resolve_track
from hil.controllers.policy_export import ExportError, q_policy
from hil.controllers.q_agent import QController
from hil.learning.actions import LEVELS21, MIMO441
from hil.learning.agent_file import Agent, AgentFileError, load_agent, save_agent
from hil.learning.encoding import StateEncoder
from hil.learning.learners import LEARNERS, PAPER_LEARNERS, learner
from hil.learning.qlearning import q_update_shared
from hil.learning.trainer import BatchTrainer
from hil.observation import Observation

PROFILE = resolve_profile("paper")


def test_the_shared_update_moves_both_tables_towards_one_target_hand_worked():
    q0, q1 = np.zeros((2, 3)), np.zeros((2, 3))
    q0[1], q1[1] = [1.0, 4.0, 2.0], [3.0, 0.0, 2.0]
    # future = (max q0[1] + max q1[1]) / 2 = (4 + 3) / 2 = 3.5; target = 1 + 0.9 * 3.5 = 4.15
    q_update_shared(q0, q1, 0, 1, 2, 1.0, 1, 3, 0.5, 0.9, False)
    assert q0[0, 1] == pytest.approx(2.075) and q1[0, 2] == pytest.approx(2.075)
    assert q0[0].sum() == pytest.approx(2.075) and q1[0].sum() == pytest.approx(2.075)
    # terminal: the target is the reward alone; 2.075 + 0.5 (1 - 2.075) = 1.5375
    q_update_shared(q0, q1, 0, 1, 2, 1.0, 1, 3, 0.5, 0.9, True)
    assert q0[0, 1] == pytest.approx(1.5375) and q1[0, 2] == pytest.approx(1.5375)


def test_the_joint_table_is_every_pair_of_levels_full_speed_first():
    assert MIMO441.size == 441 and not MIMO441.mimo
    assert (MIMO441.left[0], MIMO441.right[0]) == (1.0, 1.0)
    pairs = set(zip(MIMO441.left.tolist(), MIMO441.right.tolist()))
    assert pairs == {(a, b) for a in LEVELS21.tolist() for b in LEVELS21.tolist()}
    assert learner("sa-mimo", actions="mimo441").action_set is MIMO441
    with pytest.raises(ValueError, match="cannot use the mimo441"):
        learner("sa-miso", actions="mimo441")
    with pytest.raises(ValueError, match="cannot use the miso9"):
        learner("sa-mimo", actions="miso9")


def test_bad_choices_are_refused():
    with pytest.raises(ValueError, match="hold must be from 1 to 100"):
        learner("sa-miso", hold=0)
    with pytest.raises(ValueError, match="unknown mimo update 'both'"):
        learner("sa-mimo", mimo_update="both")


def test_the_paper_defaults_are_table_i():
    for name, c in PAPER_LEARNERS.items():
        assert (c.alpha, c.gamma, c.q_init, c.hold, c.mimo_update) == (
            0.01,
            0.99,
            50.0,
            1,
            "independent",
        )
        assert learner(name, paper=True) == c
        assert learner(name) == LEARNERS[name]
    assert PAPER_LEARNERS["eps-miso"].epsilon == 0.1 and PAPER_LEARNERS["sa-mimo"].beta == 0.05


def _trained(configs, episodes=40):
    track = resolve_track("paper-train")
    bt = BatchTrainer(
        PROFILE, track, configs, [3] * len(configs), episodes, StateEncoder.for_profile(PROFILE)
    )
    bt.run()
    return bt


def test_a_held_action_is_chosen_once_per_hold_and_learned_from_once():
    c1 = learner("sa-miso", paper=True)
    held = learner("sa-miso", paper=True, hold=3)
    bt = _trained([c1, held], episodes=30)
    steps = bt.agents.r_steps
    # the held agent draws fewer random numbers, so it takes other episodes;
    # every episode of it still ends, and its Q-table has moved from q_init
    assert (steps[1] > 0).all()
    q = bt.agents.q[1, 0, :, :9]
    assert np.any(q != 50.0)
    # a hold of 1 is eq (22) as before: the same agent as one trained alone
    alone = _trained([c1], episodes=30)
    assert np.array_equal(alone.agents.q[0], bt.agents.q[0])


def test_a_hold_updates_once_with_the_discounted_rewards_of_its_frames():
    """Hand-worked semi-Markov step through the trainer's own pieces: three
    frames of one held action, rewards 1, 2, 3, gamma 0.5, alpha 1: the
    target is 1 + 0.5 * 2 + 0.25 * 3 + 0.125 * max Q(s')."""
    from hil.learning.trainer import _learn
    from hil.rules import RUNNING

    q = np.zeros((2, 13, 9))
    q[0, 6] = 8.0  # max Q(s') = 8 in the state the frames lead to
    held_left = np.array([2])
    held_state, ret, disc = np.array([4]), np.zeros(1), np.ones(1)
    e_max = 0.66
    e6 = (6.5 / 11 * 2 - 1) * e_max  # the middle of bucket 6
    for r in (1.0, 2.0, 3.0):
        _learn(
            q,
            0,
            6,
            0,
            0,
            r,
            9,
            False,
            False,
            1.0,
            0.5,
            e6,
            True,
            RUNNING,
            11,
            e_max,
            False,
            held_left,
            held_state,
            ret,
            disc,
        )
        if held_left[0] > 0:
            assert q[0, 4, 0] == 0.0  # nothing learned mid-hold
            held_left[0] -= 1  # what _choose does on the next held frame
    assert q[0, 4, 0] == pytest.approx(1 + 0.5 * 2 + 0.25 * 3 + 0.125 * 8)
    assert (ret[0], disc[0]) == (0.0, 1.0)


def test_the_greedy_controller_holds_as_trained():
    q = np.zeros((1, 13, 9))
    q[0, 5, 1] = 1.0  # centred: action 1
    q[0, 10, 2] = 1.0  # line far left: action 2
    agent = Agent(learner("sa-miso", paper=True, hold=2), StateEncoder(11, False, 0.66), q, 0, {})
    ctl = QController(agent)

    def act(e):
        obs = Observation(
            np.zeros((1, 3), bool), np.zeros((1, 2), bool), np.array([e]), np.ones(1, bool)
        )
        ctl.act(obs)
        return list(ctl.last[1:])

    # a decision at frames 1 and 3: frame 2 keeps frame 1's action whatever it sees
    assert [act(0.0), act(0.6), act(0.6), act(0.0)] == [[1, 1], [1, 1], [2, 2], [2, 2]]


def test_agent_files_keep_the_choices_and_old_files_load_with_the_papers(tmp_path):
    c = learner("sa-mimo", paper=True, hold=4, mimo_update="shared")
    enc = StateEncoder.for_profile(PROFILE)
    path = tmp_path / "a.npz"
    save_agent(Agent(c, enc, np.full((2, 13, 21), 50.0), 5, {}), path)
    assert load_agent(path).config == c
    with np.load(path) as z:
        data = {k: z[k] for k in z.files if k not in ("hold", "mimo_update")}
    old = tmp_path / "old.npz"
    np.savez(old, **data)
    back = load_agent(old).config
    assert (back.hold, back.mimo_update) == (1, "independent")
    data["hold"] = np.array(0)
    np.savez(tmp_path / "bad.npz", **data)
    with pytest.raises(AgentFileError, match="'hold' must be from 1 to 100 samples, is 0"):
        load_agent(tmp_path / "bad.npz")


def test_a_held_agent_is_not_exported_to_the_firmware():
    agent = Agent(
        learner("sa-miso", paper=True, hold=2),
        StateEncoder.for_profile(PROFILE),
        np.zeros((1, 13, 9)),
        0,
        {},
    )
    with pytest.raises(ExportError, match="holds each action for 2 samples"):
        q_policy(agent, PROFILE, "test")
