import math

import numpy as np
import pytest
from cli_output import error_lines
from npz_members import rewritten

from devices.world.sim.rng import seed_states
from devices.world.sim_device import SimDevice
from devices.world.tracks import resolve_track
from hil.controllers.q_agent import QController
from hil.eval.tries import evaluate, on_device
from hil.learning.actions import MIMO21, MISO5, MISO9
from hil.learning.agent_file import Agent, AgentFileError, load_agent, save_agent
from hil.learning.encoding import StateEncoder, encode, state, symbol
from hil.learning.learners import learner
from hil.learning.qlearning import annealing_accepts, choose, greedy, q_update, temperature
from hil.learning.trainer import BatchTrainer
from hil.observation import Observation
from hil.rules import COMPLETE, ArrayGeometry, EpisodeRules


def test_action_sets_are_the_papers():
    assert {(l, r) for l, r in zip(MISO9.left, MISO9.right)} == {
        (a, b) for a in (-1, 0, 1) for b in (-1, 0, 1)
    }
    assert MISO5.size == 5 and (MISO5.left[0], MISO5.right[0]) == (1, 1)
    assert MIMO21.size == 21 and MIMO21.mimo
    assert sorted(MIMO21.left) == pytest.approx([k / 10 for k in range(-10, 11)])


def test_state_encoding_buckets_and_lost_states(profile):
    enc = StateEncoder.for_profile(profile, buckets=11)
    assert enc.e_max == pytest.approx(math.atan2(0.0775, 0.10))
    assert enc.states == 13
    # centred line: the middle bucket; the extremes: the end buckets
    assert symbol(0.0, True, 11, enc.e_max) == 5
    assert symbol(enc.e_max, True, 11, enc.e_max) == 10
    assert symbol(-enc.e_max, True, 11, enc.e_max) == 0
    # lost, last seen left / right
    assert symbol(0.3, False, 11, enc.e_max) == 11
    assert symbol(-0.3, False, 11, enc.e_max) == 12
    with_prev = StateEncoder.for_profile(profile, buckets=11, previous=True)
    assert with_prev.states == 169
    assert state(3, 7, 13, True) == 3 * 13 + 7 and state(3, 7, 13, False) == 3
    st, sym = encode(with_prev, np.array([0.0, 0.3]), np.array([True, False]), np.array([5, 4]))
    assert sym.tolist() == [5, 11] and st.tolist() == [5 * 13 + 5, 11 * 13 + 4]


def test_q_update_is_eq22_hand_worked():
    q = np.zeros((2, 3))
    q[1] = [1.0, 4.0, 2.0]
    # Q(0,1) <- 0 + 0.5 (1 + 0.9 * 4 - 0) = 2.3
    q_update(q, 0, 1, 1.0, 1, 3, 0.5, 0.9, False)
    assert q[0, 1] == pytest.approx(2.3)
    # terminal: no future; Q(0,1) <- 2.3 + 0.5 (1 - 2.3) = 1.65
    q_update(q, 0, 1, 1.0, 1, 3, 0.5, 0.9, True)
    assert q[0, 1] == pytest.approx(1.65)


def test_greedy_ties_go_to_the_first_action():
    q = np.array([[0.0, 2.0, 2.0]])
    assert greedy(q, 0, 3) == 1
    assert greedy(np.zeros((1, 3)), 0, 3) == 0


def test_annealing_acceptance_is_algorithm_2_and_safe_at_tiny_t():
    # exp((1 - 2) / 1) = 0.3679
    assert annealing_accepts(1.0, 2.0, 1.0, 0.36)
    assert not annealing_accepts(1.0, 2.0, 1.0, 0.37)
    # T -> 0: never explore, and no overflow or NaN
    assert not annealing_accepts(1.0, 2.0, 1e-300, 0.0)
    assert not annealing_accepts(1.0, 2.0, 0.0, 0.0)
    assert annealing_accepts(2.0, 2.0, 1e-300, 0.99)  # equal values: exp(0) = 1
    assert temperature(0.05, 1) == pytest.approx(20.0)
    assert temperature(0.05, 2000) == pytest.approx(0.01)


def test_exploration_rates():
    q = np.zeros((1, 9))
    q[0, 4] = 1.0
    rng = seed_states(3, 1)
    picks = [choose(q, 0, 9, False, 0.2, 0.0, rng, 0) for _ in range(20000)]
    explored = np.mean([x for _, x in picks])
    # epsilon 0.2, and 8 of 9 random picks differ from the greedy action
    assert explored == pytest.approx(0.2 * 8 / 9, abs=0.01)
    assert all(a == 4 for a, x in picks if not x)
    # annealing at high T explores nearly always; at low T never
    hot = np.mean([choose(q, 0, 9, True, 0.0, 1e6, rng, 0)[1] for _ in range(5000)])
    cold = np.mean([choose(q, 0, 9, True, 0.0, 1e-6, rng, 0)[1] for _ in range(5000)])
    assert hot == pytest.approx(8 / 9, abs=0.02) and cold == 0


def train(profile, names, seeds, episodes=300, paper=True, **kw):
    track = resolve_track("paper-train")
    configs = [learner(n, paper=paper, **kw) for n in names]
    bt = BatchTrainer(profile, track, configs, seeds, episodes, StateEncoder.for_profile(profile))
    bt.run()
    return bt


def test_agents_do_not_depend_on_their_batch(profile):
    alone = train(profile, ["sa-mimo"], [4], episodes=60)
    together = train(profile, ["eps-miso", "sa-mimo", "sa-miso"], [1, 4, 2], episodes=60)
    assert np.array_equal(alone.agents.q[0], together.agents.q[1])
    assert np.array_equal(alone.curve(0).score, together.curve(1).score)


def test_training_learns_to_complete_the_track_and_annealing_stops_exploring(profile):
    bt = train(profile, ["eps-miso", "sa-miso", "sa-mimo"], [0, 0, 0], episodes=600)
    for i in range(3):
        log = bt.curve(i)
        assert len(log) == 600
        assert log.score[:5].mean() < log.score[-50:].mean() - 30  # poor at first
        assert (log.end[-50:] == COMPLETE).mean() >= 0.9
        assert log.score[-50:].mean() > 75
        # eq (28) on every logged episode
        assert np.allclose(log.score, 10 * log.segments - log.time_s / np.maximum(log.segments, 1))
    eps, sa = bt.curve(0), bt.curve(1)
    assert eps.explored[-100:].mean() == pytest.approx(0.1 * 8 / 9, abs=0.02)
    assert sa.explored[-100:].mean() < 0.01 < sa.explored[:10].mean()
    assert np.allclose(sa.exploration, 1 / (0.05 * np.arange(1, 601)))


def test_agent_file_round_trip_and_greedy_eval(profile, tmp_path):
    bt = train(profile, ["sa-mimo"], [0], episodes=400)
    path = tmp_path / "a.npz"
    save_agent(bt.agent(0, {"track": "paper-train"}), path)
    agent = load_agent(path)
    assert agent.q.shape == (2, 13, 21) and np.array_equal(agent.q, bt.agents.q[0, :, :, :21])
    assert agent.meta == {"track": "paper-train", "episodes": 400} and agent.seed == 0
    track = resolve_track("paper-train")
    dev = SimDevice(profile, track)
    dev.open()
    rules = EpisodeRules.for_run(track, profile)
    results = evaluate(
        on_device(dev, QController(agent), rules, ArrayGeometry.of(profile)), track, rules, 5, 0
    )
    assert all(r.end == "complete" for r in results)


def _corrupt(tmp_path, name, **changes):
    base = tmp_path / "base.npz"
    if not base.exists():
        q = np.full((1, 13, 9), 50.0)
        save_agent(Agent(learner("eps-miso"), StateEncoder(11, False, 0.66), q, 1, {}), base)
    return rewritten(base, tmp_path / name, **changes)


def test_an_agent_file_as_version_1_wrote_it_loads_with_its_encoder(tmp_path):
    # the keys and types of a version 1 file, written by hand, not by save_agent
    aset = MISO9
    q = np.arange(169 * 9, dtype=float).reshape(1, 169, 9)
    path = tmp_path / "v1.npz"
    np.savez_compressed(
        path,
        format=np.array("hil-agent"),
        version=np.array(1),
        controller=np.array("eps-miso"),
        actions=np.array("miso9"),
        annealing=np.array(False),
        alpha=np.array(0.1),
        gamma=np.array(0.9),
        epsilon=np.array(0.1),
        beta=np.array(0.01),
        q_init=np.array(50.0),
        buckets=np.array(11),
        previous=np.array(True),
        e_max=np.array(0.66),
        q=q,
        act_left=aset.left,
        act_right=aset.right,
        seed=np.array(7),
        meta_json=np.array('{"track": "paper-train"}'),
    )
    agent = load_agent(path)
    assert agent.encoder == StateEncoder(11, True, 0.66) and agent.encoder.states == 13 * 13
    assert np.array_equal(agent.q, q) and agent.seed == 7 and agent.meta == {"track": "paper-train"}
    # the encoder drives as it did: line seen at e = 0 now and before -> bucket 5 twice
    ctl = QController(agent)
    obs = Observation(np.zeros((1, 3), bool), np.zeros((1, 2), bool), np.zeros(1), np.ones(1, bool))
    ctl.act(obs)
    assert ctl.last[0] == 5 * 13 + 5


def test_bad_agent_files_get_clear_errors(tmp_path):
    cases = [
        (
            _corrupt(tmp_path, "shape.npz", q=np.zeros((1, 13, 8))),
            r"Q-table has shape \(1, 13, 8\).*needs \(1, 13, 9\)",
        ),
        (
            _corrupt(tmp_path, "version.npz", version=np.array(7)),
            "agent file version 7; this hil reads version 1",
        ),
        (_corrupt(tmp_path, "kind.npz", format=np.array("something")), "not a hil agent file"),
        (_corrupt(tmp_path, "nan.npz", q=np.full((1, 13, 9), np.nan)), "NaN"),
        (_corrupt(tmp_path, "lack.npz", seed=None), "lacks 'seed'"),
        (_corrupt(tmp_path, "who.npz", controller=np.array("dqn")), "unknown learner 'dqn'"),
        (
            _corrupt(tmp_path, "obj.npz", q=np.array([{"a": 1}], dtype=object)),
            "holds Python objects",
        ),
    ]
    for path, message in cases:
        with pytest.raises(AgentFileError, match=message):
            load_agent(path)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip at all")
    with pytest.raises(AgentFileError, match="not an agent file"):
        load_agent(junk)
    with pytest.raises(AgentFileError, match="no such agent file"):
        load_agent(tmp_path / "absent.npz")


@pytest.mark.parametrize(
    "content", [b"a text file\n", b"\x89MCAP0\r\n" + b"\0" * 32, b"\x93NUMPY\x01\x00", b""]
)
def test_a_file_that_is_not_a_zip_is_named_as_such_not_offered_to_unpickle(
    tmp_path, capsys, content
):
    from hil.cli import main

    path = tmp_path / "some.txt"
    path.write_bytes(content)
    with pytest.raises(AgentFileError) as caught:
        load_agent(path)
    assert str(caught.value) == f"{path}: not an agent file (.npz): it is not a zip archive"
    assert main(["eval", "--controller", str(path), "--no-log"]) == 2
    err = capsys.readouterr().err
    assert f"{path}: not an agent file (.npz): it is not a zip archive" in err
    assert "pickle" not in err and len(error_lines(err)) == 1


def test_a_folder_is_not_an_agent_file(tmp_path, capsys):
    from hil.cli import main

    assert main(["eval", "--controller", str(tmp_path), "--no-log"]) == 2
    err = capsys.readouterr().err
    assert f"{tmp_path}: is a folder, not an agent file (.npz)" in err
    assert len(error_lines(err)) == 1
