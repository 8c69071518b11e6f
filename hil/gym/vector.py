"""N line followers at once on the batched simulator, as a native
gymnasium.vector.VectorEnv with next-step autoreset (Gymnasium 1.x's default).

Sub-environment i is the single environment on device `sim` reset with seed
`seed + i`: the same simulator (hil's BatchSim, whose robot 0 is the `sim`
device), frames at the precision the device gives them (time in microseconds,
ground truth in float32), and the same compiled rules (hil.rules through
EpisodeState), so the same seed and actions give the same observations and
rewards as N single environments (tests/test_gym.py checks it).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from devices.device import quantize_duty
from devices.world.sim import physics
from devices.world.sim.batch import BatchSim
from hil.gym import spaces
from hil.gym.env import (
    DEFAULT_TRACK,
    RENDER_MODES,
    EpisodePlan,
    check_render_mode,
    make_rules,
    render_metadata,
)
from hil.gym.render import TrackPicture
from hil.judge import verdict
from hil.options import setup
from hil.options.arguments import DEFAULT_ROBOT
from hil.rules import RUNNING, TERMINAL, ArrayGeometry, EpisodeState


class LineFollowerVectorEnv(VectorEnv):
    metadata = {"render_modes": RENDER_MODES, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        device: str = "sim",
        robot: str | None = DEFAULT_ROBOT,
        track: str = DEFAULT_TRACK,
        judge: str | None = None,
        model: str | None = None,
        observation: str = "bits",
        actions: str = "duties",
        render_mode: str | None = None,
    ) -> None:
        if device != "sim":
            raise ValueError(
                f"device {device!r}: the native vector environment runs the batched"
                f" simulator (device 'sim'); for other devices use"
                f" gymnasium.make_vec(..., vectorization_mode='sync')"
            )
        self.render_mode = check_render_mode(render_mode)
        if int(num_envs) < 1:
            raise ValueError(f"num_envs {num_envs}: expected at least 1")
        n = self.num_envs = int(num_envs)
        self.profile = setup.robot(robot, model)
        self.track = setup.track(track)
        self.metadata = render_metadata(type(self).metadata, self.profile.ts_s)
        self.observation_kind = spaces.check_choice("observation", observation, spaces.OBSERVATIONS)
        self.action_kind = spaces.check_choice("actions", actions, spaces.ACTIONS)
        self.geometry = ArrayGeometry.of(self.profile)
        # the sim device's own info says which judge it supports
        self.rules = make_rules(
            self.profile, self.track, judge, setup.device("sim", self.profile, self.track).info
        )
        self.single_observation_space = spaces.observation_space(
            observation, self.profile.sensor_count, self.geometry.e_max
        )
        self.single_action_space = spaces.action_space(actions)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self.sim = BatchSim(self.profile, self.track, n=n, seed=0)
        self.state = EpisodeState(self.rules, self.geometry, n)
        self.sensors = np.zeros((n, self.profile.sensor_count), bool)
        self.markers = np.zeros((n, 2), bool)
        self.plans: list[EpisodePlan] = []
        self.reverse = np.zeros(n, bool)
        self.steps = np.zeros(n, np.int64)
        self.total_reward = np.zeros(n)
        self.autoreset = np.zeros(n, bool)
        self.began = False
        self.picture = TrackPicture(self.track, self.geometry) if render_mode else None

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ):
        super().reset(seed=seed if isinstance(seed, int) else None)
        seeds = self._seeds(seed)
        if seed is not None or not self.plans:
            self.plans = [EpisodePlan(s) for s in seeds]
        every = np.ones(self.num_envs, bool)
        infos = self._start(every, self._options(options))
        self.autoreset[:] = False
        self.began = True
        return self._observation(), infos

    def step(self, actions):
        if not self.began:
            raise RuntimeError("call reset() before step()")
        n = self.num_envs
        left, right = spaces.duties(self.action_kind, actions, n)
        live = ~self.autoreset
        left = np.where(live, quantize_duty(left), 0.0)
        right = np.where(live, quantize_duty(right), 0.0)
        reading = self.sim.step(left, right)
        self.sensors[live], self.markers[live] = reading.sensors[live], reading.markers[live]
        t_s, progress, off = self._as_device(reading.t_s, reading.progress_m, reading.off_track_m)
        # robots whose episode ended on the last step are not RUNNING: reward 0, unchanged
        rewards = self.state.update(self.sensors, self.markers, t_s, left, right, progress, off)
        self.steps[live] += 1
        self.total_reward[live] += rewards[live]
        ended = live & (self.state.end != RUNNING)
        terminated = ended & np.isin(self.state.end, TERMINAL)
        truncated = ended & ~terminated
        infos = self._progress()
        for i in np.nonzero(ended)[0]:
            result = verdict(
                self.state,
                int(i),
                True,
                int(self.steps[i]),
                float(self.total_reward[i]),
                self.track.direction_label(self.reverse[i]),
            )
            self._add_info(infos, result.as_dict(), int(i))
        if np.any(self.autoreset):
            # next-step autoreset: the robots that ended last step start again, their
            # actions ignored; their reward is 0 and their info the reset's
            infos = self._merge(infos, self._start(self.autoreset, {}))
        self.autoreset = ended
        return self._observation(), rewards, terminated, truncated, infos

    def restart(self, which: np.ndarray):
        """Start robots `which` on their next episode now, rather than on the
        next step: for a caller that resets in the step that ended the episode
        (hil.gym.sb3). Their first observations (all robots') and reset infos."""
        which = np.asarray(which, bool)
        infos = self._start(which, {})
        self.autoreset &= ~which
        return self._observation(), infos

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One frame per robot (hil.gym.render), drawn as the single environment draws
        its robot (from the simulator's pose, where the sim device sends it in float32)."""
        if self.picture is None:
            return None
        s = self.sim.state
        return tuple(
            self.picture.frame((s.x[i], s.y[i], s.heading[i]), self.sensors[i])
            for i in range(self.num_envs)
        )

    def _seeds(self, seed) -> list[int | None]:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, int):
            return [seed + i for i in range(self.num_envs)]
        if len(seed) != self.num_envs:
            raise ValueError(f"{len(seed)} seeds for {self.num_envs} environments")
        return list(seed)

    def _options(self, options: dict | None) -> list[dict]:
        """Each robot's reset options: a value given for all, or a sequence of N."""
        per_robot = [{} for _ in range(self.num_envs)]
        for key, value in (options or {}).items():
            values = value if np.ndim(value) == 1 else [value] * self.num_envs
            if len(values) != self.num_envs:
                raise ValueError(
                    f"reset option {key!r}: {len(values)} values for {self.num_envs} environments"
                )
            for i, v in enumerate(values):
                per_robot[i][key] = v
        return per_robot

    def _start(self, which: np.ndarray, options) -> dict:
        """Start robots `which` on their next episode, as the sim device does
        (reseeded, placed, read), and begin judging them; their reset infos."""
        sim, infos = self.sim, {}
        for i in np.nonzero(which)[0]:
            i = int(i)
            reverse, device_seed = self.plans[i].next(options[i] if options else None)
            sim.reseed(i, device_seed)
            physics.place_robot(sim.params, sim.state, i, int(reverse))
            physics.read_robot(sim.params, sim.state, i, self.sensors, self.markers)
            self.reverse[i] = reverse
            self._add_info(
                infos,
                {
                    "direction": self.track.direction_label(reverse),
                    "reverse": reverse,
                    "device_seed": device_seed,
                },
                i,
            )
        s = sim.state
        t_s, progress, _ = self._as_device(s.t, s.progress, s.off_track)
        self.state.begin(which, self.sensors, self.markers, t_s, progress, self.reverse)
        self.steps[which] = 0
        self.total_reward[which] = 0.0
        progress_info = self._progress()
        for key, value in progress_info.items():
            if not key.startswith("_"):
                infos[key], infos[f"_{key}"] = value, which.copy()
        return infos

    def _merge(self, infos: dict, reset_infos: dict) -> dict:
        """The step's infos, with the reset infos of the robots that restarted
        in place of theirs."""
        for key, value in reset_infos.items():
            if key.startswith("_"):
                continue
            mask = reset_infos[f"_{key}"]
            if key in infos:
                infos[key] = np.where(mask, value, infos[key])
                infos[f"_{key}"] = infos[f"_{key}"] | mask
            else:
                infos[key], infos[f"_{key}"] = value, mask.copy()
        return infos

    @staticmethod
    def _as_device(t, progress, off):
        """Time and ground truth at the precision the sim device sends them:
        microseconds, and float32 (devices/world/sim_device.py)."""
        return (
            np.rint(np.asarray(t) * 1e6) / 1e6,
            np.asarray(progress).astype(np.float32).astype(float),
            np.asarray(off).astype(np.float32).astype(float),
        )

    def _observation(self):
        return spaces.observe(
            self.observation_kind, self.sensors, self.markers, self.state.error, self.state.seen
        )

    def _progress(self) -> dict:
        s, every = self.state, np.ones(self.num_envs, bool)
        info = {
            "time_s": s.t.copy(),
            "segments": s.segments.copy(),
            "error": s.error.copy(),
            "seen": s.seen.copy(),
        }
        return {**info, **{f"_{k}": every.copy() for k in info}}
