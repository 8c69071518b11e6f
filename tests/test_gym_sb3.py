"""hil.gym.sb3: the native vector environment as a Stable-Baselines3 VecEnv,
held to SB3's own DummyVecEnv over make_vec_env's single environments."""

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

import hil.gym  # noqa: F401  (registers the id)
from hil.gym.sb3 import LineFollowerSB3VecEnv

TRACK = "paper-train"
ID = "hil.gym:hil/LineFollower-v0"
KEYS = (
    "time_s",
    "segments",
    "error",
    "seen",
    "score",
    "end",
    "steps",
    "total_reward",
    "direction",
    "TimeLimit.truncated",
)


def test_make_vec_env_makes_the_env_with_sb3s_render_mode():
    venv = make_vec_env(ID, n_envs=2, seed=0, env_kwargs={"track": TRACK})
    try:
        assert isinstance(venv, DummyVecEnv) and venv.render_mode == "rgb_array"
        venv.reset()
        assert venv.render().shape == (2 * 240, 240, 3)  # SB3 tiles the two frames
    finally:
        venv.close()


def test_the_adapter_runs_the_episodes_of_make_vec_env_step_for_step():
    """Robot i is make_vec_env's environment i (seed + i): the same
    observations, rewards, dones and verdicts, the episode's last observation
    in terminal_observation and the next one's first returned in its place."""
    n, seed, kwargs = 3, 5, {"robot": "paper-real", "track": TRACK}
    ours = LineFollowerSB3VecEnv(n, seed=seed, **kwargs)
    theirs = make_vec_env(ID, n_envs=n, seed=seed, env_kwargs=kwargs)
    assert ours.observation_space == theirs.observation_space
    assert ours.action_space == theirs.action_space
    obs = ours.reset()
    assert np.array_equal(obs, theirs.reset()) and obs.shape == (n, 34) and obs.dtype == np.int8
    assert [r["device_seed"] for r in ours.reset_infos] == [
        r["device_seed"] for r in theirs.reset_infos
    ]
    rng = np.random.default_rng(1)
    ends = 0
    for _ in range(1200):
        speed = rng.uniform(-0.2, 1.0, n)
        actions = np.clip(np.stack([speed, speed + rng.normal(0, 0.3, n)], 1), -1, 1)
        obs, rewards, dones, infos = ours.step(actions)
        their_obs, their_rewards, their_dones, their_infos = theirs.step(actions)
        assert np.array_equal(obs, their_obs) and ours.observation_space.contains(obs[0])
        assert rewards.dtype == np.float32 and np.array_equal(rewards, their_rewards)
        assert dones.dtype == bool and np.array_equal(dones, their_dones)
        for i in range(n):
            assert {k: infos[i].get(k) for k in KEYS} == {k: their_infos[i].get(k) for k in KEYS}
            if dones[i]:
                ends += 1
                final = infos[i]["terminal_observation"]
                assert np.array_equal(final, their_infos[i]["terminal_observation"])
                assert ours.reset_infos[i]["device_seed"] == theirs.reset_infos[i]["device_seed"]
            else:
                assert "terminal_observation" not in infos[i]
    assert ends >= 10
    ours.close()
    theirs.close()


def test_seeds_options_attributes_and_frames():
    env = LineFollowerSB3VecEnv(
        2, track=TRACK, observation="dict", actions="miso9", render_mode="rgb_array"
    )
    assert env.seed(3) == [3, 4]
    env.set_options({"reverse": True, "device_seed": 9})
    obs = env.reset()
    assert set(obs) == {"sensors", "markers", "error", "seen"} and obs["sensors"].shape == (2, 32)
    assert [(r["reverse"], r["device_seed"]) for r in env.reset_infos] == [(True, 9)] * 2
    assert env.get_attr("num_envs") == [2, 2] and env.get_attr("render_mode", 1) == ["rgb_array"]
    assert env.env_is_wrapped(VecMonitor) == [False, False]
    env.set_attr("spare", 1)
    assert env.get_attr("spare") == [1, 1]
    with pytest.raises(ValueError, match="for some robots only: the 2 robots are one simulator"):
        env.set_attr("spare", 2, indices=[0])
    obs, rewards, dones, infos = env.step(np.array([0, 8]))  # full ahead, full back
    assert rewards[0] > rewards[1] and obs["error"].shape == (2, 1)
    assert env.render().shape == (2 * 240, 240, 3)
    with pytest.raises(RuntimeError, match="without step_async"):
        env.step_wait()
    env.close()


def test_ppo_trains_through_the_adapter():
    env = VecMonitor(LineFollowerSB3VecEnv(8, seed=0, track=TRACK, actions="miso9"))
    model = PPO(
        "MlpPolicy",
        env,
        n_steps=256,
        batch_size=256,
        n_epochs=2,
        seed=0,
        device="cpu",
        policy_kwargs={"net_arch": [32]},
    )
    model.learn(2048)
    assert model.num_timesteps == 2048
    lengths = [e["l"] for e in model.ep_info_buffer]
    assert lengths and all(0 < n <= 2048 for n in lengths)  # VecMonitor saw whole episodes
    action, _ = model.predict(env.reset(), deterministic=True)
    assert action.shape == (8,) and env.action_space.contains(int(action[0]))
    env.close()
