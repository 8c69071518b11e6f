"""The native vector environment as a Stable-Baselines3 VecEnv (docs/gym.md,
"Stable-Baselines3"); needs the `sb3` extra (pip install 'hil[sb3]').

    from stable_baselines3 import PPO
    from hil.gym.sb3 import LineFollowerSB3VecEnv
    env = LineFollowerSB3VecEnv(64, seed=0, actions="miso9", track="paper-train")
    PPO("MlpPolicy", env).learn(100_000)

SB3's VecEnv differs from Gymnasium's vector API in three ways, which this
adapter bridges: reset() returns the observations alone (the infos go to
`reset_infos`); a step returns (obs, rewards, dones, infos) with one info
dict per robot; and a robot whose episode ends is reset in that same step:
its returned observation is its next episode's first, its last one is in
`infos[i]["terminal_observation"]`. So robot i runs the episodes that a
single environment reset with seed + i runs, as SB3's own DummyVecEnv runs
them over `make_vec_env(..., seed=seed)`'s environments, step for step
(tests/test_gym_sb3.py), without the native environment's idle autoreset step.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices

from hil.gym.vector import LineFollowerVectorEnv


def _per_robot(infos: dict, n: int) -> list[dict]:
    """Gymnasium's batched infos (a value array and a `_key` mask per key) as one dict a robot."""
    out: list[dict] = [{} for _ in range(n)]
    for key, values in infos.items():
        if key.startswith("_"):
            continue
        mask = infos[f"_{key}"]
        items = values.tolist() if isinstance(values, np.ndarray) else values
        for i in np.nonzero(mask)[0]:
            out[i][key] = items[i]
    return out


class LineFollowerSB3VecEnv(VecEnv):
    """N line followers on the batched simulator, in SB3's VecEnv API.

    `num_envs` and the keywords (robot, track, judge, model, observation,
    actions, render_mode) are LineFollowerVectorEnv's; `seed` seeds the first
    reset as `VecEnv.seed(seed)` does (robot i from seed + i)."""

    def __init__(self, num_envs: int = 1, seed: int | None = None, **kwargs: Any) -> None:
        self.native = LineFollowerVectorEnv(num_envs, **kwargs)
        super().__init__(
            self.native.num_envs,
            self.native.single_observation_space,
            self.native.single_action_space,
        )
        self.metadata = {**self.native.metadata, **self.metadata}
        self.actions: np.ndarray | None = None
        if seed is not None:
            self.seed(seed)

    def reset(self):
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        keys = sorted({k for options in self._options for k in options})
        options = {k: [o.get(k) for o in self._options] for k in keys}
        obs, infos = self.native.reset(seed=seeds, options=options or None)
        self.reset_infos = _per_robot(infos, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self.actions = actions

    def step_wait(self):
        if self.actions is None:
            raise RuntimeError("step_wait() without step_async()")
        actions, self.actions = self.actions, None
        obs, rewards, terminated, truncated, batched = self.native.step(actions)
        dones = terminated | truncated
        infos = _per_robot(batched, self.num_envs)
        for i in range(self.num_envs):
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        if dones.any():
            last = {i: obs_row for i, obs_row in self._rows(obs, np.nonzero(dones)[0])}
            obs, reset = self.native.restart(dones)
            reset_infos = _per_robot(reset, self.num_envs)
            for i, final in last.items():
                infos[i]["terminal_observation"] = final
                self.reset_infos[i] = reset_infos[i]
        # float32, as SB3's own VecEnvs return rewards (its buffers hold float32)
        return obs, rewards.astype(np.float32), dones, infos

    def _rows(self, obs, which: np.ndarray):
        """(i, robot i's observation) for each i in `which`, copied out of the batch."""
        for i in which:
            i = int(i)
            if isinstance(obs, dict):
                yield i, {k: np.array(v[i]) for k, v in obs.items()}
            else:
                yield i, np.array(obs[i])

    def close(self) -> None:
        self.native.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.native.render()
        return [None] * self.num_envs if frames is None else list(frames)

    # The robots are rows of one native environment, not N objects: an
    # attribute is that environment's, the same for every index asked.
    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.native, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._all(indices, f"set_attr({attr_name!r})")
        setattr(self.native, attr_name, value)

    def env_method(
        self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs
    ) -> list[Any]:
        self._all(indices, f"env_method({method_name!r})")
        result = getattr(self.native, method_name)(*method_args, **method_kwargs)
        return [result for _ in range(self.num_envs)]

    def env_is_wrapped(self, wrapper_class, indices: VecEnvIndices = None) -> list[bool]:
        # no gymnasium.Wrapper is around the robots (wrap the VecEnv: VecMonitor, VecNormalize)
        return [False for _ in self._get_indices(indices)]

    def _all(self, indices: VecEnvIndices, what: str) -> None:
        if sorted(self._get_indices(indices)) != list(range(self.num_envs)):
            raise ValueError(
                f"{what} for some robots only: the {self.num_envs} robots are one"
                f" simulator, so it applies to all of them (indices=None)"
            )
