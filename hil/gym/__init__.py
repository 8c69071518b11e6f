"""Gymnasium environments of the line follower (docs/gym.md).

Importing this package registers `hil/LineFollower-v0`: one robot on any
`hil eval --device` (hil.gym.env), and natively vectorised over the batched
simulator (hil.gym.vector). Gymnasium 1.x loads no plugins on its own, so
name the module in the id and gymnasium imports it:

    gymnasium.make("hil.gym:hil/LineFollower-v0", device="sim")
    gymnasium.make_vec("hil.gym:hil/LineFollower-v0", num_envs=16)
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

ENV_ID = "hil/LineFollower-v0"

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="hil.gym.env:LineFollowerEnv",
        vector_entry_point="hil.gym.vector:LineFollowerVectorEnv",
    )
