"""hil train --device (hil.train.on_device): the batched trainer's learning on
one robot through a device, equal to it frame for frame on a lockstep device;
a cut-short try is not learned from; a checkpoint resumes exactly."""

import base64
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from devices.device import LinkLost
from devices.world.profiles import resolve_profile
from devices.world.sim_device import SimDevice
from devices.world.tracks import resolve_track
from hil.cli import main
from hil.commands.train_device import operator_prompt
from hil.learning.agent_file import load_agent
from hil.learning.encoding import StateEncoder
from hil.learning.learners import LEARNERS, learner
from hil.learning.trainer import BatchTrainer
from hil.rules import ArrayGeometry, EpisodeRules
from hil.train.on_device import ABORTED, DeviceTraining, TryAborted, train_on_device

ROOT = Path(__file__).resolve().parents[1]
ROBOT = resolve_profile("paper-real")  # noisy: each episode's seed matters
TRACK = resolve_track("paper-train")
ENCODER = StateEncoder.for_profile(ROBOT)


def on_sim(name: str, episodes: int, seed: int = 3, device=None, config=None) -> DeviceTraining:
    dev = device or SimDevice(ROBOT, TRACK)
    dev.open()
    return DeviceTraining(
        dev,
        config or learner(name),
        ENCODER,
        seed,
        episodes,
        EpisodeRules.for_run(TRACK, ROBOT),
        ArrayGeometry.of(ROBOT),
    )


# every learner at the paper's settings (whose ten episodes differ in length),
# and the chosen defaults and a held action (the shared update, the semi-Markov step)
CONFIGS = [(name, {"paper": True}) for name in sorted(LEARNERS)] + [
    ("sa-mimo", {}),
    ("sa-miso", {"paper": True, "hold": 3}),
]


@pytest.mark.parametrize("name, settings", CONFIGS)
def test_training_on_the_sim_device_is_the_batched_training(name, settings):
    config = learner(name, **settings)
    batch = BatchTrainer(ROBOT, TRACK, [config], [3], 10, ENCODER)
    batch.run()
    one = on_sim(name, 10, config=config)
    outcome = train_on_device(one, lambda: None)
    assert len(outcome.attempts) == 10 and all(a.learned for a in outcome.attempts)
    assert np.array_equal(one.agents.q, batch.agents.q)
    a, b = one.curve(), batch.curve(0)
    for column in vars(a):
        assert np.array_equal(getattr(a, column), getattr(b, column)), column
    assert len(set(a.reward)) > 3  # ten different episodes, not one ten times


class Flaky(SimDevice):
    """The simulator, whose link drops at frame `lose_at` of episode `episode`."""

    def __init__(self, *args, episode: int, lose_at: int) -> None:
        super().__init__(*args)
        self.lose, self.lose_at, self.episodes, self.stops = episode, lose_at, 0, 0

    def start_episode(self, reverse, seed):
        self.episodes += 1
        self.frames = 0
        return super().start_episode(reverse, seed)

    def exchange(self, command):
        self.frames += 1
        if self.episodes == self.lose and self.frames == self.lose_at:
            raise LinkLost("the cable came out")
        return super().exchange(command)

    def stop(self):
        self.stops += 1
        super().stop()


def test_a_lost_link_is_not_learned_from_and_the_episode_is_driven_again():
    flaky = on_sim("sa-miso", 6, device=Flaky(ROBOT, TRACK, episode=3, lose_at=20))
    outcome = train_on_device(flaky, lambda: None)
    ends = [(a.episode, a.learned, a.result.end) for a in outcome.attempts]
    assert ends[2] == (3, False, "link-lost") and ends[3][:2] == (3, True)
    assert [a.episode for a in outcome.attempts] == [1, 2, 3, 3, 4, 5, 6]
    again = outcome.attempts[3]
    assert (again.seed, again.reverse) == (outcome.attempts[2].seed, outcome.attempts[2].reverse)
    assert flaky.device.stops == 7  # STOP after every try, the lost one too
    # and nothing of the lost try is in the agent: it equals an agent that never lost it
    clean = on_sim("sa-miso", 6)
    train_on_device(clean, lambda: None)
    assert np.array_equal(flaky.agents.q, clean.agents.q)


def test_a_try_a_person_aborts_is_recorded_as_aborted_and_rolled_back():
    one = on_sim("eps-miso", 2)
    q0 = one.agents.q.copy()

    def abort_at_frame_5(frame, command, state, reward, telemetry):
        if frame.seq == 5:
            raise TryAborted()

    attempt = one.attempt(abort_at_frame_5)
    assert attempt.result.end == ABORTED and attempt.result.steps == 5
    assert not attempt.learned and one.done == 0
    assert np.array_equal(one.agents.q, q0)


def test_three_lost_links_in_a_row_end_the_run_with_what_was_learned():
    class Gone(Flaky):
        def exchange(self, command):
            if self.episodes >= 2:
                raise LinkLost("no robot")
            return SimDevice.exchange(self, command)

    one = on_sim("eps-miso", 5, device=Gone(ROBOT, TRACK, episode=0, lose_at=0))
    saved = []
    outcome = train_on_device(one, lambda: saved.append(one.done))
    assert [a.result.end for a in outcome.attempts][1:] == ["link-lost"] * 3
    assert one.done == 1 and saved == [1]


def test_the_operator_prompt_names_the_direction_and_q_stops():
    asked = []
    ask = operator_prompt(10, read=lambda text: asked.append(text) or "q")
    assert ask(4, "ccw") is False
    assert "episode 4/10" in asked[0] and "facing ccw" in asked[0]
    assert operator_prompt(10, read=lambda text: "")(1, "cw") is True


def cli_train(tmp_path, *args):
    cmd = [
        sys.executable,
        "-m",
        "hil",
        "train",
        "--controller",
        "sa-mimo",
        "--robot",
        "paper-real",
        "--track",
        "paper-train",
        "--seed",
        "5",
        "--no-log",
        *args,
    ]
    return subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=600)


def test_a_killed_run_resumes_to_the_agent_of_an_uninterrupted_one(tmp_path):
    # trained over the emulator on a real pty, killed with SIGKILL mid-run, resumed
    cmd = [
        sys.executable,
        "-m",
        "hil",
        "train",
        "--controller",
        "sa-mimo",
        "--robot",
        "paper-real",
        "--track",
        "paper-train",
        "--seed",
        "5",
        "--no-log",
        "--episodes",
        "16",
        "--device",
        "emulator",
        "--out",
        "agent.npz",
    ]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            path = tmp_path / "agent.npz"
            if path.exists() and load_agent(path).training.episodes >= 3:
                break
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    killed_at = load_agent(tmp_path / "agent.npz").training.episodes
    assert 3 <= killed_at < 16
    done = cli_train(
        tmp_path, "--episodes", "16", "--device", "emulator", "--resume", "agent.npz", "--json"
    )
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["episodes_done"] == 16
    batch = cli_train(tmp_path, "--episodes", "16", "--out", "batch.npz")
    assert batch.returncode == 0, batch.stderr
    resumed, whole = load_agent(tmp_path / "agent.npz"), load_agent(tmp_path / "batch.npz")
    assert np.array_equal(resumed.q, whole.q)
    assert (tmp_path / "agent.csv").read_text() == (tmp_path / "batch.csv").read_text()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--device", "sim", "--seeds", "2"], "--seeds must be 1"),
        (["--resume", "x.npz"], "--resume is for training on a device"),
        (["--device", "sim", "--judge", "operator"], "--judge operator"),
    ],
)
def test_train_on_a_device_refuses_what_it_cannot_do(args, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = main(["train", "--controller", "eps-miso", "--episodes", "2", "--no-log", *args])
    assert code == 2 and message in capsys.readouterr().err


def test_resume_needs_a_checkpoint_not_a_batch_agent(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert (
        main(["train", "--controller", "eps-miso", "--episodes", "2", "--no-log", "--out", "a.npz"])
        == 0
    )
    code = main(
        [
            "train",
            "--controller",
            "eps-miso",
            "--episodes",
            "4",
            "--no-log",
            "--device",
            "sim",
            "--resume",
            "a.npz",
        ]
    )
    assert code == 2 and "holds no training state" in capsys.readouterr().err


def _terminate_when(proc, ready, seconds=300.0):
    """SIGTERM `proc` once ready() holds; its exit code."""
    try:
        deadline = time.monotonic() + seconds
        while not ready() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert ready(), "the trainer never got going"
        proc.send_signal(signal.SIGTERM)
        return proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_sigterm_mid_training_stops_the_emulated_robot_before_exit(tmp_path):
    from devices.robots.emulator import Emulator
    from devices.robots.endpoint import RobotEndpoint

    robot = RobotEndpoint(SimDevice(ROBOT, TRACK), lockstep=False)  # on its own clock
    emu = Emulator(robot)
    name = emu.start()
    try:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "hil",
                "train",
                "--controller",
                "sa-mimo",
                "--robot",
                "paper-real",
                "--track",
                "paper-train",
                "--episodes",
                "2000",
                "--no-log",
                "--device",
                name,
                "--out",
                "agent.npz",
            ],
            cwd=tmp_path,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        trips = robot.watchdog_trips
        assert _terminate_when(proc, lambda: robot.in_episode and robot.duty != (0.0, 0.0)) == 130
        assert "resume with hil train" in proc.stderr.read().decode()
        deadline = time.monotonic() + 10
        while (robot.in_episode or robot.duty != (0.0, 0.0)) and time.monotonic() < deadline:
            time.sleep(0.02)  # the emulator's thread may still read the last bytes
        assert not robot.in_episode and robot.duty == (0.0, 0.0)
        assert robot.watchdog_trips == trips  # stopped by the bench, not by its watchdog
    finally:
        emu.stop()


def test_sigterm_mid_training_on_the_mock_puts_stop_last_on_the_wire(tmp_path):
    from devices.protocol import messages as m
    from devices.protocol.framing import Deframer
    from logs.reader import read_log

    log = tmp_path / "run.mcap"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hil",
            "train",
            "--controller",
            "eps-miso",
            "--robot",
            "paper-real",
            "--track",
            "paper-train",
            "--episodes",
            "2000",
            "--device",
            "mock:ok",
            "--log",
            str(log),
            "--out",
            "agent.npz",
        ],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines = []

    def three_episodes():
        line = proc.stdout.readline()
        assert line or proc.poll() is None, proc.stderr.read()
        lines.append(line)
        return sum(line.startswith("episode") for line in lines) >= 3

    assert _terminate_when(proc, three_episodes) == 130
    contents = read_log(log)  # closed whole on the way out
    tx = b"".join(
        base64.b64decode(w["data_b64"]) for w in contents.topic("/wire") if w["direction"] == "tx"
    )
    sent = Deframer().feed(tx)
    assert isinstance(sent[-1], m.Stop)
    assert any(isinstance(s, m.Command) for s in sent)
    assert load_agent(tmp_path / "agent.npz").training.episodes >= 3
