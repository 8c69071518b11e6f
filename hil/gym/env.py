"""The line follower as a gymnasium.Env, on any device the bench drives.

One step is one frame of the bench's episode loop (hil/eval/episode.py): the
action's duties are quantised as the wire carries them, sent to the device,
and the frame that comes back is judged by the one judged-episode driver
(hil.judge.Judge), so the reward is eq (25), the score eq (28) and the ends
those of docs/episode.md, exactly as `hil eval` judges them.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from devices.device import Device, DeviceError, MotorCommand, quantize_one
from hil.eval.episode import try_plan
from hil.eval.tries import check_fits_profile, choose_judge
from hil.gym import spaces
from hil.gym.render import TrackPicture
from hil.judge import Judge, warm_up
from hil.options import setup
from hil.options.arguments import DEFAULT_ROBOT
from hil.rules import TERMINAL_ENDS, ArrayGeometry, EpisodeRules

DEFAULT_TRACK = "paper-complex"  # hil eval's
OPTIONS = ("reverse", "device_seed")
RENDER_MODES = ["rgb_array"]


def check_render_mode(render_mode: str | None) -> str | None:
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(
            f"render_mode {render_mode!r}: the line follower draws 'rgb_array' frames"
            f" only (watch a run live in hil tui, or a log in Foxglove)"
        )
    return render_mode


def render_metadata(cls_metadata: dict, ts_s: float) -> dict:
    """An instance's metadata: a video plays the frames at the robot's own rate."""
    return {**cls_metadata, "render_fps": 1.0 / ts_s}


def make_rules(profile, track, judge: str | None, info) -> EpisodeRules:
    """The rules `hil eval` judges by on this device; the operator judge asks a
    person after each try, which an environment has no one to ask."""
    if judge == "operator":
        raise ValueError(
            "judge 'operator' needs a person to credit each episode's segments;"
            " an environment takes truth or markers"
        )
    return EpisodeRules.for_run(track, profile, choose_judge(judge, info, track))


class EpisodePlan:
    """Each episode's direction and device seed, as `hil eval --seed S` draws
    its tries: the environment reset with seed S plays try 1, the next reset
    try 2, and so on; without a seed, a plan from fresh entropy."""

    def __init__(self, seed: int | None = None) -> None:
        self.sequence = np.random.SeedSequence(seed)

    def next(self, options: dict | None) -> tuple[bool, int]:
        reverse, device_seed = try_plan(self.sequence.spawn(1)[0])
        options = options or {}
        unknown = sorted(set(options) - set(OPTIONS))
        if unknown:
            raise ValueError(
                f"unknown reset option {', '.join(map(repr, unknown))}"
                f" (expected {', '.join(OPTIONS)})"
            )
        if options.get("reverse") is not None:
            reverse = bool(options["reverse"])
        if options.get("device_seed") is not None:
            device_seed = int(options["device_seed"])
        return reverse, device_seed


class LineFollowerEnv(gym.Env):
    """One robot on a track: `device` is any `hil eval --device` string."""

    metadata = {"render_modes": RENDER_MODES}

    def __init__(
        self,
        device: str = "sim",
        robot: str | None = DEFAULT_ROBOT,
        track: str = DEFAULT_TRACK,
        judge: str | None = None,
        model: str | None = None,
        observation: str = "bits",
        actions: str = "duties",
        render_mode: str | None = None,
    ) -> None:
        self.render_mode = check_render_mode(render_mode)
        self.profile = setup.robot(robot, model)
        self.track = setup.track(track)
        self.metadata = render_metadata(type(self).metadata, self.profile.ts_s)
        self.observation_kind = spaces.check_choice("observation", observation, spaces.OBSERVATIONS)
        self.action_kind = spaces.check_choice("actions", actions, spaces.ACTIONS)
        self.geometry = ArrayGeometry.of(self.profile)
        self.observation_space = spaces.observation_space(
            observation, self.profile.sensor_count, self.geometry.e_max
        )
        self.action_space = spaces.action_space(actions)
        self.device_spec = device
        self.device: Device | None = None
        device_made = setup.device(device, self.profile, self.track)
        device_made.open()
        self.device = device_made
        try:
            check_fits_profile(self.device.info, self.profile, self.track)
            self.rules = make_rules(self.profile, self.track, judge, self.device.info)
        except Exception:
            self.close()
            raise
        # the kernels load now, not at the first frame (a robot's watchdog would trip)
        warm_up(self.rules, self.geometry)
        self.picture = TrackPicture(self.track, self.geometry) if render_mode else None
        self.pose: tuple[float, float, float] | None = None  # the last frame's truth
        self.judge: Judge | None = None
        self.plan: EpisodePlan | None = None
        self.direction = ""

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None or self.plan is None:
            self.plan = EpisodePlan(seed)
        reverse, device_seed = self.plan.next(options)
        device = self._open_device()
        if device.refused:
            raise RuntimeError(
                f"device {self.device_spec} refused the session (ERROR 5):"
                f" no further episode can run; close this environment"
            )
        self.judge = Judge(self.rules, self.geometry)
        self.direction = self.track.direction_label(reverse)
        try:
            frame = device.start_episode(reverse, device_seed)
        except DeviceError:
            device.stop()
            self.judge = None
            raise
        self.judge.begin(frame, reverse)
        self._see(frame)
        info = {
            "direction": self.direction,
            "reverse": reverse,
            "device_seed": device_seed,
            **self._progress(),
        }
        return self._observation(), info

    def step(self, action):
        judge = self.judge
        if judge is None or not judge.running:
            raise RuntimeError("the episode is over (or never began): call reset()")
        left, right = spaces.duties(self.action_kind, action, 1)
        command = MotorCommand(
            judge.steps + 1, quantize_one(float(left[0])), quantize_one(float(right[0]))
        )
        detail, reward = "", 0.0
        try:
            frame = self.device.exchange(command)
            reward = judge.update(frame, command.left, command.right)
            self._see(frame)
        except DeviceError as exc:
            detail = judge.end_by(exc)
        info = self._progress()
        terminated = truncated = False
        if not judge.running:
            self.device.stop()
            result = judge.result(self.direction, detail)
            terminated = result.end in TERMINAL_ENDS
            truncated = not terminated
            info.update(result.as_dict())
        return self._observation(), reward, terminated, truncated, info

    def render(self):
        """The track, and the robot where the last frame's ground truth puts it;
        a device that sends none (a real robot) shows the track alone."""
        if self.picture is None:
            gym.logger.warn(
                "render() without render_mode: make the environment with render_mode='rgb_array'"
            )
            return None
        sensors = None if self.judge is None else self.judge.sensors[0]
        return self.picture.frame(self.pose, sensors)

    def _see(self, frame) -> None:
        t = frame.truth
        self.pose = None if t is None else (t.x, t.y, t.heading)

    def close(self) -> None:
        if self.device is not None:
            device, self.device = self.device, None
            try:
                device.stop()
            finally:
                device.close()

    def _open_device(self) -> Device:
        if self.device is None:
            raise RuntimeError("this environment is closed")
        return self.device

    def _observation(self):
        j = self.judge
        return spaces.row(
            spaces.observe(
                self.observation_kind, j.sensors, j.markers, j.state.error, j.state.seen
            ),
            0,
        )

    def _progress(self) -> dict:
        """What every step's info says: the episode's time on the device's clock,
        the segments credited so far, the error and whether the line is seen."""
        s = self.judge.state
        return {
            "time_s": float(s.t[0]),
            "segments": int(s.segments[0]),
            "error": float(s.error[0]),
            "seen": bool(s.seen[0]),
        }
