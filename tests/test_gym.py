"""hil.gym: the line follower as a Gymnasium environment, single and vector."""

import json
import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import hil.gym
from hil.eval.episode import try_seeds
from hil.eval.tries import evaluate_on_device
from hil.gym import spaces
from hil.gym.env import LineFollowerEnv
from hil.gym.vector import LineFollowerVectorEnv
from hil.judge import ONE
from hil.observation import Observation
from hil.options import setup
from hil.rules import TERMINAL_ENDS

TRACK = "paper-train"


@pytest.fixture
def make_env():
    made = []

    def make(**kwargs):
        env = LineFollowerEnv(**{"track": TRACK, **kwargs})
        made.append(env)
        return env

    yield make
    for env in made:
        env.close()


@pytest.mark.parametrize(
    "observation, actions",
    [("bits", "duties"), ("dict", "miso9"), ("bits", "mimo21"), ("dict", "miso5")],
)
def test_gymnasiums_checker_passes(make_env, observation, actions):
    env = make_env(observation=observation, actions=actions)
    check_env(env, skip_render_check=True)


def test_the_spaces_are_the_frames_bits_and_the_duties(make_env):
    env = make_env()
    assert env.observation_space == gymnasium.spaces.MultiBinary(34)  # 32 sensors, 2 markers
    assert env.action_space == gymnasium.spaces.Box(-1, 1, (2,), np.float64)
    obs, info = env.reset(seed=1)
    j = env.judge
    assert np.array_equal(obs, np.concatenate([j.sensors[0], j.markers[0]]).astype(np.int8))
    assert make_env(actions="miso9").action_space == gymnasium.spaces.Discrete(9)
    assert make_env(actions="mimo21").action_space == gymnasium.spaces.MultiDiscrete([21, 21])
    d = make_env(observation="dict").observation_space
    assert set(d.spaces) == {"sensors", "markers", "error", "seen"}
    assert d["error"].high[0] == pytest.approx(env.geometry.e_max)


def test_discrete_actions_are_the_learners_pairs_and_levels():
    assert [d.tolist() for d in spaces.duties("miso9", [0, 3, 8], 3)] == [[1, 1, -1], [1, -1, -1]]
    assert [d.tolist() for d in spaces.duties("miso5", [1], 1)] == [[0], [1]]
    left, right = spaces.duties("mimo21", [[0, 20], [10, 1]], 2)
    assert left.tolist() == [1.0, 0.0] and right.tolist() == pytest.approx([-1.0, 0.9])
    with pytest.raises(ValueError, match="miso9 actions are integers 0..8, got \\[9\\]"):
        spaces.duties("miso9", [9], 1)
    with pytest.raises(ValueError, match="duties must be finite"):
        spaces.duties("duties", [np.nan, 0.0], 1)
    with pytest.raises(ValueError, match="unknown actions 'mimo9'"):
        spaces.action_space("mimo9")


def test_the_reward_is_eq_25(make_env):
    """r = |e0| - |e1| + (yl + yr)/2 - delta_t |e1| (docs/episode.md): on the
    start line the error is 0, so veering right on one wheel (1, 0) earns 0.5
    a step until the error first appears, when delta_t is one period."""
    env = make_env(actions="miso9")
    _, info = env.reset(seed=2)
    assert info["error"] == 0.0
    rewards = []
    while info["error"] == 0.0:
        _, reward, _, _, info = env.step(1)
        rewards.append(reward)
    e = abs(info["error"])
    assert len(rewards) > 1 and rewards[:-1] == [0.5] * (len(rewards) - 1)
    assert rewards[-1] == pytest.approx(-e + 0.5 - env.profile.ts_s * e, abs=1e-12)


def test_each_reset_plays_hil_evals_next_try_and_options_override(make_env):
    env = make_env()
    plan = try_seeds(7, 4)
    seen = [env.reset(seed=7)[1]] + [env.reset()[1] for _ in range(3)]
    assert [(i["reverse"], i["device_seed"]) for i in seen] == plan
    info = env.reset(seed=7, options={"reverse": not plan[0][0], "device_seed": 5})[1]
    assert (info["reverse"], info["device_seed"]) == (not plan[0][0], 5)
    assert info["direction"] == env.track.direction_label(not plan[0][0])
    with pytest.raises(ValueError, match="unknown reset option 'speed'"):
        env.reset(options={"speed": 2})


def drive_pd(env, seed: int, tries: int) -> list[dict]:
    """hil eval's PD controller, with its tuned defaults, through the Env."""
    controller = setup.controller("pd", env.profile)
    finals = []
    for k in range(tries):
        obs, _ = env.reset(seed=seed) if k == 0 else env.reset()
        controller.reset(ONE)
        while True:
            left, right = controller.act(
                Observation(
                    obs["sensors"][None].astype(bool),
                    obs["markers"][None].astype(bool),
                    obs["error"],
                    np.array([obs["seen"] == 1]),
                )
            )
            obs, _, terminated, truncated, info = env.step([left[0], right[0]])
            if terminated or truncated:
                assert terminated == (info["end"] in TERMINAL_ENDS)
                finals.append(info)
                break
    return finals


@pytest.mark.parametrize("robot", ["paper", "paper-real"])
def test_pd_through_the_env_scores_as_hil_eval(make_env, robot):
    env = make_env(robot=robot, observation="dict")
    profile, track = setup.robot(robot, None), setup.track(TRACK)
    with setup.device("sim", profile, track) as device:
        _, results = evaluate_on_device(
            device, setup.controller("pd", profile), profile, track, 3, 11
        )
    finals = drive_pd(env, 11, 3)
    for final, result in zip(finals, results):
        assert {k: final[k] for k in result.as_dict()} == result.as_dict()
    assert any(r.end == "complete" for r in results)  # the comparison covers a real lap


def test_the_same_env_on_the_emulator_over_a_pty(make_env):
    """The wire: the emulator served on a pty, judged by the same rules."""
    wire = drive_pd(make_env(device="emulator", robot="paper", observation="dict"), 3, 2)
    sim = drive_pd(make_env(device="sim", robot="paper", observation="dict"), 3, 2)
    assert wire == sim and wire[0]["end"] == "complete"


def test_a_device_that_goes_quiet_truncates_the_episode(make_env):
    env = make_env(device="mock:disconnect:0.05", robot="paper")
    env.reset(seed=0)
    while True:
        _, reward, terminated, truncated, info = env.step([0.5, 0.5])
        if terminated or truncated:
            break
    assert truncated and not terminated and info["end"] == "link-lost" and reward == 0.0
    assert info["detail"]
    with pytest.raises(RuntimeError, match="call reset"):
        env.step([0.5, 0.5])


def test_a_robot_without_truth_is_judged_by_its_markers(make_env):
    env = make_env(device="mock:blind", robot="paper")
    assert env.rules.judge == "markers"
    with pytest.raises(ValueError, match="'truth' needs ground truth"):
        make_env(device="mock:blind", robot="paper", judge="truth")
    with pytest.raises(ValueError, match="judge 'operator' needs a person"):
        make_env(judge="operator")
    with pytest.raises(ValueError, match="unknown device 'usb:1'"):
        make_env(device="usb:1")


def test_the_vector_env_is_n_single_envs_with_next_step_autoreset():
    n, seed = 3, 5
    venv = gymnasium.make_vec(
        "hil/LineFollower-v0",
        num_envs=n,
        robot="paper-real",
        track=TRACK,
        vectorization_mode="vector_entry_point",
    )
    assert isinstance(venv, LineFollowerVectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    singles = [LineFollowerEnv(robot="paper-real", track=TRACK) for _ in range(n)]
    obs, infos = venv.reset(seed=seed)
    for i, env in enumerate(singles):
        single_obs, single_info = env.reset(seed=seed + i)
        assert np.array_equal(obs[i], single_obs)
        assert infos["device_seed"][i] == single_info["device_seed"]
    rng = np.random.default_rng(1)
    done, restarts, finals = [False] * n, 0, 0
    for _ in range(1500):
        speed = rng.uniform(-0.2, 1.0, n)
        actions = np.clip(np.stack([speed, speed + rng.normal(0, 0.3, n)], 1), -1, 1)
        obs, rewards, terminated, truncated, infos = venv.step(actions)
        assert venv.observation_space.contains(obs)
        for i, env in enumerate(singles):
            if done[i]:  # the vector env restarts it, ignoring its action
                expected, reward, term, trunc = env.reset()[0], 0.0, False, False
                assert infos["_device_seed"][i] and infos["time_s"][i] == 0.0
                restarts += 1
            else:
                expected, reward, term, trunc, info = env.step(actions[i])
                if term or trunc:
                    assert infos["_score"][i] and infos["score"][i] == info["score"]
                    assert infos["end"][i] == info["end"]
                    finals += 1
            assert np.array_equal(obs[i], expected)
            assert rewards[i] == reward and terminated[i] == term and truncated[i] == trunc
            done[i] = term or trunc
    assert restarts > 10 and finals >= restarts
    venv.close()
    for env in singles:
        env.close()


def test_the_vector_env_takes_discrete_actions_and_refuses_devices():
    venv = LineFollowerVectorEnv(
        2, track=TRACK, robot="paper", actions="mimo21", observation="dict"
    )
    obs, _ = venv.reset(seed=0)
    assert venv.observation_space.contains(obs)
    obs, rewards, *_ = venv.step(np.array([[0, 0], [20, 20]]))  # full ahead, full back
    assert rewards[0] > rewards[1]
    with pytest.raises(ValueError, match="runs the batched simulator"):
        LineFollowerVectorEnv(2, device="emulator")


FRESH = """
import sys, json, gymnasium
assert "hil" not in sys.modules
env = gymnasium.make("hil.gym:hil/LineFollower-v0", device="sim", track="paper-train")
obs, info = env.reset(seed=0)
venv = gymnasium.make_vec("hil/LineFollower-v0", num_envs=2, track="paper-train")
vobs, _ = venv.reset(seed=0)
print(json.dumps({"obs": obs.tolist(), "vobs": vobs[0].tolist(), "spec": env.spec.id,
                  "vector": type(venv).__name__}))
"""


def test_registered_for_a_fresh_interpreter():
    out = subprocess.run(
        [sys.executable, "-c", FRESH], capture_output=True, text=True, check=True
    ).stdout
    doc = json.loads(out)
    assert doc["spec"] == hil.gym.ENV_ID and doc["vector"] == "LineFollowerVectorEnv"
    assert doc["obs"] == doc["vobs"] and len(doc["obs"]) == 34
