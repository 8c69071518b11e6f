"""What learning adds to the loop of a real-time robot: training against
evaluation on `hil emulate --mode realtime` (paper-real, Ts = 10 ms), over a pty.

    .venv/bin/python benchmarks/train_latency.py [--steps 10000] [--learner sa-mimo]

The emulator runs as its own process; the bench here drives it one episode
after another on paper-train until --steps frames have been answered, in two
modes on one emulator process:
- training: `hil train --device`'s loop (DeviceTraining): the command for a
  frame is sent after the rules and the action choice, and the Q-update of
  the frame's transition follows it on the wire;
- evaluation: `hil eval`'s loop (run_episode) with the same learner's greedy
  agent (the tables the training run ended with).
Figures per mode:
- bench latency, p50/p99: from a sensor frame read off the port to the
  command answering it written (perf_counter in this process);
- missed deadlines: ticks at which the robot had no answer to its previous
  sample (counted by the emulator, over every episode), against its frames.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

from devices.device import DeviceInFront
from devices.transports.serial import SerialDevice
from devices.world.profiles import resolve_profile
from devices.world.tracks import resolve_track
from hil.controllers.q_agent import QController
from hil.eval.episode import run_episode
from hil.judge import warm_up
from hil.learning.encoding import StateEncoder
from hil.learning.learners import learner
from hil.rules import ArrayGeometry, EpisodeRules
from hil.train.on_device import DeviceTraining

TRACK = "paper-train"


class Timed(DeviceInFront):
    """A device whose commands are timed against the frame they answer."""

    def __init__(self, device) -> None:
        super().__init__(device)
        self.latency_s: list[float] = []
        self._frame_at: float | None = None

    def _sent(self) -> None:
        if self._frame_at is not None:
            self.latency_s.append(time.perf_counter() - self._frame_at)
            self._frame_at = None

    def start_episode(self, reverse, seed):
        frame = super().start_episode(reverse, seed)
        self._frame_at = time.perf_counter()
        return frame

    def send(self, command) -> None:
        self._sent()
        super().send(command)

    def receive(self):
        frame = super().receive()
        self._frame_at = time.perf_counter()
        return frame

    def exchange(self, command):
        self._sent()
        frame = super().exchange(command)
        self._frame_at = time.perf_counter()
        return frame

    def stop(self) -> None:
        self._frame_at = None  # a try's last frame is answered by STOP, not timed
        super().stop()


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def _emulated(robot: str, run) -> tuple[dict, dict]:
    """run(device) against a fresh `hil emulate` in real time: (its figures,
    the robot's report)."""
    cmd = [
        sys.executable,
        "-m",
        "hil",
        "emulate",
        "--mode",
        "realtime",
        "--robot",
        robot,
        "--track",
        TRACK,
    ]
    emu = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        raw = SerialDevice(emu.stdout.readline().strip()[len("serial:") :])
        raw.open()
        timed = Timed(raw)
        t0 = time.perf_counter()
        figures = run(timed)
        figures.update(latency_s=timed.latency_s, wall_s=time.perf_counter() - t0)
        raw.close()
    finally:
        emu.terminate()
        _, err = emu.communicate(timeout=10)
    return figures, json.loads(err.strip().splitlines()[-1].split("hil emulate: ", 1)[1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=10_000, help="frames per mode (default 10000)")
    ap.add_argument("--learner", default="sa-mimo")
    args = ap.parse_args()
    robot = "paper-real"
    profile, track = resolve_profile(robot), resolve_track(TRACK)
    rules, geometry = EpisodeRules.for_run(track, profile), ArrayGeometry.of(profile)
    encoder = StateEncoder.for_profile(profile)
    trained = {}

    def train(device) -> dict:
        training = DeviceTraining(
            device, learner(args.learner), encoder, 0, 100_000, rules, geometry
        )
        training.warm_up()  # as hil train --device: compiled before the first frame
        while training.steps < args.steps:
            training.attempt()
        trained["agent"] = training.agent({})
        return {"episodes": training.done}

    def evaluate(device) -> dict:
        controller = QController(trained["agent"])
        warm_up(rules, geometry, controller)
        steps = episodes = 0
        while steps < args.steps:
            res = run_episode(device, controller, rules, geometry, episodes % 2 == 1, episodes, "")
            if res.end == "link-lost":
                raise RuntimeError(res.detail)
            steps, episodes = steps + res.steps, episodes + 1
        return {"episodes": episodes}

    modes = {"training": _emulated(robot, train), "evaluation": _emulated(robot, evaluate)}
    print(
        f"{args.learner} on paper-real (Ts = {profile.ts_s * 1e3:g} ms), {TRACK}, the emulator"
        f" in real time in its own process over a pty"
    )
    print(
        f"{'mode':<12} {'frames':>7} {'episodes':>9} {'latency p50':>12} {'p99':>9} {'max':>9}"
        f" {'missed deadlines':>22}"
    )
    for mode, (f, robot_side) in modes.items():
        lat = f["latency_s"]
        print(
            f"{mode:<12} {len(lat):>7} {f['episodes']:>9} {percentile(lat, 0.5) * 1e3:>10.3f}ms"
            f" {percentile(lat, 0.99) * 1e3:>7.3f}ms {max(lat) * 1e3:>7.3f}ms"
            f" {robot_side['missed_ticks_total']:>8} of {robot_side['sensor_frames']:<6}"
        )
    tr, ev = modes["training"][0]["latency_s"], modes["evaluation"][0]["latency_s"]
    print(
        f"added by training: p50 {(percentile(tr, 0.5) - percentile(ev, 0.5)) * 1e3:+.3f} ms,"
        f" p99 {(percentile(tr, 0.99) - percentile(ev, 0.99)) * 1e3:+.3f} ms"
    )


if __name__ == "__main__":
    main()
