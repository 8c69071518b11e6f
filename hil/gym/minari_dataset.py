"""Episodes as a Minari dataset (docs/gym.md, "Minari datasets"), in the
observation and action format of hil.gym's environment: observations the
"bits" space (sensor bits then the two marker bits, MultiBinary(count + 2)),
actions the two duties (Box [-1, 1]^2), and in the infos the discrete action
index each learner chose.

`episode_from_frames` turns one replayed episode's per-frame arrays into an
`Episode`; `write_dataset` streams episodes into Minari's own storage (HDF5),
a batch at a time, so that no more than a batch is ever held in memory.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from minari import __version__ as minari_version
from minari.data_collector import EpisodeBuffer
from minari.dataset.minari_dataset import parse_dataset_id
from minari.dataset.minari_storage import MinariStorage
from minari.namespace import NAMESPACE_METADATA_FILENAME
from minari.storage import get_dataset_path

from hil.gym import ENV_ID, spaces
from hil.rules import END_NAMES, TERMINAL_ENDS

DATA_FORMAT = "hdf5"  # Minari's default storage
BATCH_EPISODES = 32
NO_ACTION = -1  # an action index that was not logged (or no action: the reset)
# what Minari writes or reserves in a dataset's metadata: not for a caller to set
MINARI_KEYS = {
    "dataset_id",
    "observation_space",
    "action_space",
    "env_spec",
    "data_format",
    "jpeg_encoding",
    "minari_version",
    "total_episodes",
    "total_steps",
    "dataset_size",
    "author",
    "author_email",
    "code_permalink",
    "algorithm_name",
    "description",
    "eval_env_spec",
    "ref_min_score",
    "ref_max_score",
    "num_episodes_average_score",
    "requirements",
    "combined_datasets",
}


class EpisodeError(ValueError):
    """An episode whose arrays do not fit the dataset's format."""


@dataclass(frozen=True)
class Episode:
    """One episode of n steps in the environment's format."""

    observations: np.ndarray  # (n + 1, count + 2) int8: the first frame's to the last's
    actions: np.ndarray  # (n, 2) float64: the duties commanded
    rewards: np.ndarray  # (n,) eq (25)
    terminations: np.ndarray  # (n,) bool
    truncations: np.ndarray  # (n,) bool
    action_index: np.ndarray  # (n, 2) int64: the learner's action (MISO: column 0), or -1
    # the environment's reset options that replay the episode's start
    # ({"reverse": ..., "device_seed": ...}), and what else to keep of it (its end, score)
    options: dict | None = None
    metadata: dict = field(default_factory=dict)

    @property
    def steps(self) -> int:
        return len(self.rewards)

    def check(self, count: int) -> None:
        """An EpisodeError naming the first array that does not fit `count` sensors."""
        n = self.steps
        if n == 0:
            raise EpisodeError(
                "an episode of no steps (it ended before its first command)"
                " has no transition to store"
            )
        expected = {
            "observations": (n + 1, count + 2),
            "actions": (n, 2),
            "rewards": (n,),
            "terminations": (n,),
            "truncations": (n,),
            "action_index": (n, 2),
        }
        for name, shape in expected.items():
            got = np.shape(getattr(self, name))
            if got != shape:
                raise EpisodeError(
                    f"episode {name}: shape {got}, expected {shape} ({n} steps, {count} sensors)"
                )
        if not np.isin(self.observations, (0, 1)).all():
            raise EpisodeError("episode observations: bits are 0 or 1")
        for key, value in {**self.metadata, **(self.options or {})}.items():
            # stored as HDF5 attributes, which hold scalars (None is left out)
            if value is not None and not isinstance(value, (str, int, float, bool, np.generic)):
                raise EpisodeError(
                    f"episode metadata {key}: a {type(value).__name__}, expected"
                    f" a string, a number or a bool"
                )


def episode_from_frames(
    sensors: np.ndarray,
    markers: np.ndarray,
    duties: np.ndarray,
    rewards: np.ndarray,
    end: str | None,
    action_index: np.ndarray | None = None,
    *,
    options: dict | None = None,
    metadata: dict | None = None,
) -> Episode:
    """One replayed episode as an `Episode`: sensors (n+1, count) and markers
    (n+1, 2) of every frame from the first, the duties (n, 2) and rewards (n,)
    of each step, the learners' action index (n, 2) (-1 where none was logged;
    None: none at all), and the end reason (hil.rules.END_NAMES), which makes
    the last step a termination (TERMINAL_ENDS) or a truncation; None is an
    episode the log cut short, a truncation too. An EpisodeError (ValueError)
    names what does not fit, e.g. an episode of no steps."""
    if end is not None and end not in END_NAMES.values():
        raise EpisodeError(
            f"unknown end '{end}' (expected one of"
            f" {', '.join(END_NAMES.values())}, or None for a cut-short episode)"
        )
    sensors, markers = np.asarray(sensors, bool), np.asarray(markers, bool)
    if sensors.ndim != 2 or markers.shape != (len(sensors), 2):
        raise EpisodeError(
            f"episode frames: sensors {sensors.shape} and markers {markers.shape},"
            f" expected (frames, count) and (frames, 2)"
        )
    rewards = np.asarray(rewards, np.float64)
    n = len(rewards)
    terminal = end in TERMINAL_ENDS
    terminations, truncations = np.zeros(n, bool), np.zeros(n, bool)
    if n:
        terminations[-1], truncations[-1] = terminal, not terminal
    index = (
        np.full((n, 2), NO_ACTION, np.int64)
        if action_index is None
        else np.asarray(action_index, np.int64)
    )
    episode = Episode(
        spaces.observe("bits", sensors, markers, None, None),
        np.asarray(duties, np.float64),
        rewards,
        terminations,
        truncations,
        index,
        options,
        {**(metadata or {}), "end": end or "cut-short"},
    )
    episode.check(sensors.shape[1])
    return episode


def dataset_spaces(count: int) -> tuple[gymnasium.spaces.Space, gymnasium.spaces.Space]:
    """The dataset's observation and action spaces, the environment's defaults."""
    return spaces.observation_space("bits", count, 1.0), spaces.action_space("duties")


def write_dataset(
    dataset_id: str,
    episodes: Iterable[Episode],
    *,
    sensor_count: int,
    ts_s: float,
    metadata: Mapping[str, Any] | None = None,
    datasets_path: str | os.PathLike | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    description: str | None = None,
    batch_episodes: int = BATCH_EPISODES,
) -> Path:
    """Write `episodes` as the Minari dataset `dataset_id` ((namespace/)name-vN)
    under `datasets_path` (default: Minari's own, $MINARI_DATASETS_PATH or
    ~/.minari/datasets), where `minari.load_dataset(dataset_id)` finds it.

    The dataset's metadata holds the spaces, `ts_s`, `sensor_count` and each
    key of `metadata` (e.g. source_logs, robot, track); with `env_kwargs`
    (hil.gym's constructor keywords: device, robot, track, ...) also the
    environment's spec, so `dataset.recover_environment()` makes it. Episodes
    are written `batch_episodes` at a time into a hidden folder beside the
    dataset's, renamed into place when all are in: a dataset that exists is
    never overwritten, and a failed write leaves nothing. Returns the
    dataset's folder."""
    given = dict(metadata or {})
    reserved = sorted((MINARI_KEYS | {"ts_s", "sensor_count"}).intersection(given))
    if reserved:
        raise ValueError(f"metadata {', '.join(reserved)}: set by the writer, not by its caller")
    try:
        json.dumps(given)
    except TypeError as exc:
        raise ValueError(f"metadata must be JSON: {exc}") from None
    if batch_episodes < 1:
        raise ValueError(f"batch_episodes {batch_episodes}: expected at least 1")
    namespace, _, _ = parse_dataset_id(dataset_id)  # a ValueError names a malformed id
    root = Path(datasets_path) if datasets_path is not None else get_dataset_path()
    final = root / dataset_id
    if final.exists():
        raise FileExistsError(
            f"a Minari dataset {dataset_id} exists already at {final}:"
            f" delete it or give another name or version"
        )
    final.parent.mkdir(parents=True, exist_ok=True)
    partial = final.parent / f".{final.name}.partial-{os.getpid()}"
    shutil.rmtree(partial, ignore_errors=True)
    observation_space, action_space = dataset_spaces(sensor_count)
    try:
        partial.mkdir()
        storage = MinariStorage.new(
            partial / "data",
            observation_space=observation_space,
            action_space=action_space,
            env_spec=_env_spec(env_kwargs),
            data_format=DATA_FORMAT,
        )
        storage.update_metadata(
            {
                "dataset_id": dataset_id,
                "minari_version": minari_version,
                "description": description or "hil line-follower episodes (docs/gym.md)",
                "ts_s": float(ts_s),
                "sensor_count": int(sensor_count),
                **given,
            }
        )
        _write_episodes(storage, episodes, sensor_count, batch_episodes)
        partial.rename(final)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    _mark_namespaces(root, namespace)
    return final


def _env_spec(env_kwargs: Mapping[str, Any] | None):
    if env_kwargs is None:
        return None
    spec = gymnasium.spec(ENV_ID)
    return gymnasium.envs.registration.EnvSpec(
        spec.id,
        spec.entry_point,
        kwargs=dict(env_kwargs),
        vector_entry_point=spec.vector_entry_point,
    )


def _write_episodes(
    storage: MinariStorage, episodes: Iterable[Episode], count: int, batch_episodes: int
) -> None:
    batch: list[Episode] = []
    first = 0
    for episode in episodes:
        episode.check(count)
        batch.append(episode)
        if len(batch) == batch_episodes:
            first = _flush(storage, batch, first)
            batch = []
    if batch:
        _flush(storage, batch, first)


def _flush(storage: MinariStorage, batch: list[Episode], first: int) -> int:
    """Write one batch; the index of the next episode."""
    storage.update_episodes([_buffer(e) for e in batch])
    storage.update_episode_metadata(
        [{k: v for k, v in e.metadata.items() if v is not None} for e in batch],
        range(first, first + len(batch)),
    )
    return first + len(batch)


def _buffer(episode: Episode) -> EpisodeBuffer:
    # infos follow Minari's convention: one per observation, the reset's first,
    # so step t's action index is at t + 1 (the reset took no action)
    index = np.concatenate([np.full((1, 2), NO_ACTION, np.int64), episode.action_index])
    return EpisodeBuffer(
        options=episode.options,
        observations=np.asarray(episode.observations, np.int8),
        actions=np.asarray(episode.actions, np.float64),
        rewards=np.asarray(episode.rewards, np.float64),
        terminations=np.asarray(episode.terminations, bool),
        truncations=np.asarray(episode.truncations, bool),
        infos={"action_index": index},
    )


def _mark_namespaces(root: Path, namespace: str | None) -> None:
    """Minari lists a dataset in a namespace only where each level of it has
    its metadata file (minari.namespace.create_namespace writes them the same)."""
    if namespace is None:
        return
    parts = namespace.split("/")
    for depth in range(1, len(parts) + 1):
        marker = root.joinpath(*parts[:depth], NAMESPACE_METADATA_FILENAME)
        if not marker.exists():
            marker.write_text("{}")
