"""hil.gym.minari_dataset: episodes written as a Minari dataset, read back with Minari."""

import json

import gymnasium
import minari
import numpy as np
import pytest

from hil.gym.minari_dataset import EpisodeError, episode_from_frames, write_dataset

COUNT = 32
ENDS = ["complete", "timeout", "line-lost", "link-lost", None]


def frames(seed: int, n: int) -> dict:
    rng = np.random.default_rng(seed)
    return {
        "sensors": rng.random((n + 1, COUNT)) < 0.2,
        "markers": rng.random((n + 1, 2)) < 0.1,
        "duties": np.round(rng.uniform(-1, 1, (n, 2)), 4),
        "rewards": rng.normal(size=n),
        "action_index": rng.integers(-1, 9, (n, 2)),
    }


def synthetic(k: int) -> list[dict]:
    return [{**frames(i, 3 + 5 * i), "end": ENDS[i % len(ENDS)]} for i in range(k)]


def as_episode(f: dict, i: int):
    return episode_from_frames(
        f["sensors"],
        f["markers"],
        f["duties"],
        f["rewards"],
        f["end"],
        f["action_index"],
        options={"reverse": i % 2 == 1, "device_seed": i},
        metadata={"score": 10.0 * i, "source": f"log{i}.mcap", "truth": None},
    )


@pytest.fixture
def datasets(tmp_path, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "datasets"))
    return tmp_path / "datasets"


def test_a_written_dataset_loads_in_minari_with_every_array(datasets):
    episodes = synthetic(7)
    path = write_dataset(
        "hil/pd-paper-train-v0",
        (as_episode(f, i) for i, f in enumerate(episodes)),
        sensor_count=COUNT,
        ts_s=0.01,
        batch_episodes=3,
        metadata={"source_logs": ["runs/a.mcap", "runs/b.mcap"], "track": "t"},
    )
    assert path == datasets / "hil" / "pd-paper-train-v0"
    dataset = minari.load_dataset("hil/pd-paper-train-v0")
    assert dataset.total_episodes == 7
    assert dataset.total_steps == sum(len(f["rewards"]) for f in episodes)
    assert dataset.observation_space == gymnasium.spaces.MultiBinary(COUNT + 2)
    assert dataset.action_space == gymnasium.spaces.Box(-1, 1, (2,), np.float64)
    meta = dataset.storage.metadata
    assert meta["ts_s"] == 0.01 and meta["sensor_count"] == COUNT and meta["track"] == "t"
    assert meta["source_logs"] == ["runs/a.mcap", "runs/b.mcap"]
    for got, f in zip(dataset.iterate_episodes(), episodes):
        n = len(f["rewards"])
        bits = np.concatenate([f["sensors"], f["markers"]], axis=1)
        assert got.observations.dtype == np.int8 and np.array_equal(got.observations, bits)
        assert np.array_equal(got.actions, f["duties"]) and np.array_equal(
            got.rewards, f["rewards"]
        )
        terminal = f["end"] in ("complete", "line-lost")
        assert got.terminations.tolist() == [False] * (n - 1) + [terminal]
        assert got.truncations.tolist() == [False] * (n - 1) + [not terminal]
        # Minari's infos have one entry per observation, the reset's first
        assert got.infos["action_index"][0].tolist() == [-1, -1]
        assert np.array_equal(got.infos["action_index"][1:], f["action_index"])
    first, second = dataset.storage.get_episode_metadata([0, 1])
    assert first["end"] == "complete" and first["source"] == "log0.mcap" and "truth" not in first
    assert (bool(second["options"]["reverse"]), int(second["options"]["device_seed"])) == (True, 1)
    assert "hil/pd-paper-train-v0" in minari.list_local_datasets()


def test_episodes_are_written_a_batch_at_a_time(datasets):
    """The writer holds one batch: when episode k is asked for, every full
    batch before it is on disk already."""
    on_disk = []

    def stream():
        for i, f in enumerate(synthetic(7)):
            found = list(datasets.glob("hil/.stream-v0.partial-*/data/metadata.json"))
            on_disk.append(json.loads(found[0].read_text())["total_episodes"] if found else 0)
            yield as_episode(f, i)

    write_dataset("hil/stream-v0", stream(), sensor_count=COUNT, ts_s=0.01, batch_episodes=2)
    assert on_disk == [0, 0, 2, 2, 4, 4, 6]
    assert minari.load_dataset("hil/stream-v0").total_episodes == 7


def test_a_dataset_knows_its_environment(datasets):
    write_dataset(
        "line-v0",
        [as_episode(f, i) for i, f in enumerate(synthetic(1))],
        sensor_count=COUNT,
        ts_s=0.01,
        env_kwargs={"device": "sim", "track": "paper-train"},
    )
    env = minari.load_dataset("line-v0").recover_environment()
    try:
        assert env.unwrapped.track.name == "paper-train"
        assert env.observation_space == minari.load_dataset("line-v0").observation_space
    finally:
        env.close()


def test_an_existing_dataset_is_never_overwritten_and_a_failed_write_leaves_nothing(tmp_path):
    good = [as_episode(f, i) for i, f in enumerate(synthetic(2))]
    write_dataset("kept-v0", good, sensor_count=COUNT, ts_s=0.01, datasets_path=tmp_path)
    with pytest.raises(FileExistsError, match="kept-v0 exists already"):
        write_dataset("kept-v0", good, sensor_count=COUNT, ts_s=0.01, datasets_path=tmp_path)
    assert minari.MinariDataset(tmp_path / "kept-v0" / "data").total_episodes == 2

    def broken():
        yield good[0]
        yield episode_from_frames(
            np.zeros((3, 16), bool),
            np.zeros((3, 2), bool),
            np.zeros((2, 2)),
            np.zeros(2),
            "timeout",
        )

    with pytest.raises(EpisodeError, match=r"observations: shape \(3, 18\), expected \(3, 34\)"):
        write_dataset(
            "broken-v0",
            broken(),
            sensor_count=COUNT,
            ts_s=0.01,
            datasets_path=tmp_path,
            batch_episodes=1,
        )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept-v0"]


def test_bad_input_is_named():
    f = frames(0, 4)
    with pytest.raises(EpisodeError, match="unknown end 'crashed'"):
        episode_from_frames(f["sensors"], f["markers"], f["duties"], f["rewards"], "crashed")
    with pytest.raises(EpisodeError, match="no steps"):
        episode_from_frames(f["sensors"][:1], f["markers"][:1], np.zeros((0, 2)), [], "link-lost")
    with pytest.raises(EpisodeError, match=r"actions: shape \(3, 2\), expected \(4, 2\)"):
        episode_from_frames(f["sensors"], f["markers"], f["duties"][:3], f["rewards"], "timeout")
    with pytest.raises(ValueError, match="metadata total_steps, ts_s: set by the writer"):
        write_dataset(
            "x-v0", [], sensor_count=COUNT, ts_s=0.01, metadata={"total_steps": 1, "ts_s": 2}
        )
    with pytest.raises(ValueError, match="Malformed dataset ID"):
        write_dataset("no version", [], sensor_count=COUNT, ts_s=0.01)
    unlogged = episode_from_frames(f["sensors"], f["markers"], f["duties"], f["rewards"], None)
    assert unlogged.action_index.tolist() == [[-1, -1]] * 4
    assert unlogged.truncations[-1] and unlogged.metadata["end"] == "cut-short"


@pytest.fixture(scope="module")
def training_log(tmp_path_factory):
    """A training run's log, every fourth episode frame by frame (made once)."""
    from hil.cli import main

    folder = tmp_path_factory.mktemp("train")
    log = folder / "train.mcap"
    assert (
        main(
            [
                "train",
                "--controller",
                "sa-mimo",
                "--episodes",
                "12",
                "--track",
                "paper-train",
                "--log",
                str(log),
                "--log-frames",
                "every:4",
                "--out",
                str(folder / "a.npz"),
                "--no-figure",
                "--json",
            ]
        )
        == 0
    )
    return log


def test_hil_export_writes_a_training_logs_episodes_with_the_learners_actions(
    datasets, capsys, training_log
):
    from hil.cli import main
    from hil.learning.learners import learner
    from hil.offline.transitions import LogEpisodes, log_paths

    log = training_log
    capsys.readouterr()
    assert main(["export", str(log), "--format", "minari", "--out", "hil/train-v0", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    expected = list(LogEpisodes(log_paths([str(log)]), quiet=True, telemetry=True))
    assert doc["episodes"] == len(expected) >= 3 and doc["logs"][0]["log"] == str(log)
    dataset = minari.load_dataset("hil/train-v0")
    meta = dataset.storage.metadata
    assert meta["ts_s"] == 0.01 and meta["source_logs"] == [str(log)]
    assert meta["robot"] == "paper-real" and meta["track"] == "paper-train"
    actions = learner("sa-mimo").action_set
    for got, t in zip(dataset.iterate_episodes(), expected):
        n = len(t)
        duties = np.stack([t.episode.arrays.left[:n], t.episode.arrays.right[:n]], axis=1)
        assert np.array_equal(got.actions, duties) and np.array_equal(got.rewards, t.rewards)
        # the trainer logged its MIMO action, one level per motor, for every command
        index = got.infos["action_index"][1:]
        assert np.array_equal(index, t.action_index) and (index >= 0).all()
        assert np.array_equal(actions.left[index[:, 0]], duties[:, 0])
        assert np.array_equal(actions.right[index[:, 1]], duties[:, 1])
    assert main(["export", str(log), "--format", "minari", "--out", "hil/train-v0"]) == 2
    assert "exists already" in capsys.readouterr().err


def replay_every_episode(dataset_id: str) -> int:
    """Each episode of the dataset again, on the environment the dataset
    recovers: reset with the episode's options, then its actions one by one;
    every observation and end exactly as recorded. The steps replayed."""
    dataset = minari.load_dataset(dataset_id)
    env = dataset.recover_environment()
    steps = 0
    try:
        for episode in dataset.iterate_episodes():
            options = next(iter(dataset.storage.get_episode_metadata([episode.id])))["options"]
            assert set(options) == {"reverse", "device_seed"}
            obs, _ = env.reset(options=options)
            observed, rewards, ends = [obs], [], []
            for action in episode.actions:
                obs, reward, terminated, truncated, _ = env.step(action)
                observed.append(obs)
                rewards.append(reward)
                ends.append((terminated, truncated))
            assert np.array_equal(np.array(observed), episode.observations)
            # the log's rewards are its replay's (hil.offline.replay), computed from the duties as
            # logged; the environment's from the duties it quantised: the same to 1e-12
            assert np.allclose(rewards, episode.rewards, rtol=0, atol=1e-12)
            assert ends == list(zip(episode.terminations, episode.truncations))
            steps += len(rewards)
    finally:
        env.close()
    return steps


@pytest.mark.parametrize("kind", ["train", "eval"])
def test_an_exported_log_replays_exactly_on_the_recovered_env(
    datasets, tmp_path, capsys, kind, training_log
):
    """The noisy paper-real robot: without its device seed an episode
    diverges within a few dozen steps (issue 29)."""
    from hil.cli import main

    log = training_log
    if kind == "eval":
        log = tmp_path / "eval.mcap"
        assert (
            main(
                [
                    "eval",
                    "--tries",
                    "2",
                    "--track",
                    "paper-train",
                    "--seed",
                    "3",
                    "--log",
                    str(log),
                    "--json",
                ]
            )
            == 0
        )
    assert main(["export", str(log), "--format", "minari", "--out", f"hil/{kind}-v0"]) == 0
    capsys.readouterr()
    spec = minari.load_dataset(f"hil/{kind}-v0").env_spec
    assert spec.id == "hil/LineFollower-v0"
    assert spec.kwargs == {
        "device": "sim",
        "robot": "paper-real",
        "track": "paper-train",
        "judge": "truth",
    }
    assert replay_every_episode(f"hil/{kind}-v0") > 500
    # the same actions from the same direction, on another noise stream, drive elsewhere
    dataset = minari.load_dataset(f"hil/{kind}-v0")
    episode = next(dataset.iterate_episodes())
    options = next(iter(dataset.storage.get_episode_metadata([0])))["options"]
    env = dataset.recover_environment()
    env.reset(options={"reverse": options["reverse"], "device_seed": options["device_seed"] + 1})
    observed = [env.step(a)[0] for a in episode.actions[:100]]
    env.close()
    assert not np.array_equal(observed, episode.observations[1:101])
