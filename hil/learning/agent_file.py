"""Trained agents as .npz files: Q-tables, state encoder, action set,
hyperparameters, seed and training metadata.

Files are written atomically and read with allow_pickle=False; a file of
another kind, version or shape gets an AgentFileError naming the problem.
"""

from __future__ import annotations

import io
import json
import math
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.lib.format as npy

from devices.world.config import printable
from hil.files import atomic_write
from hil.learning.actions import ACTION_SETS
from hil.learning.curves import EpisodeLog
from hil.learning.encoding import StateEncoder
from hil.learning.learners import (
    LEARNERS,
    LEARNING_RANGES,
    MAX_HOLD,
    MIMO_UPDATES,
    LearnerConfig,
    range_text,
    within,
)
from hil.limits import MAX_BUCKETS, MAX_EPISODES, MAX_Q_VALUES

FORMAT = "hil-agent"
VERSION = 1
ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")  # what np.load checks for (.npz, empty .npz)
# the file's members (each NAME.npy), as save_agent writes them
SMALL_MEMBERS = (
    "format",
    "version",
    "controller",
    "actions",
    "annealing",
    "alpha",
    "gamma",
    "epsilon",
    "beta",
    "q_init",
    "hold",
    "mimo_update",
    "buckets",
    "previous",
    "e_max",
    "act_left",
    "act_right",
    "seed",
    "meta_json",
    "train_episodes",
    "train_rng",
    "train_schedule_from",
)
# members whose size the small ones fix (the Q-table, the training curve's columns)
SIZED = ("q", *(f"curve_{name}" for name in EpisodeLog.__dataclass_fields__))
MEMBERS = frozenset((*SMALL_MEMBERS, *SIZED))
SMALL_BYTES = 1 << 20  # a scalar, an action set's levels or the metadata: far less
NPY_HEADER_BYTES = 10_000  # numpy's own limit on a .npy header it reads
# the bounds of hil.learning.learners.within
ANY_FINITE = (-math.inf, False, None, False)
POSITIVE = (0.0, False, None, False)


class AgentFileError(ValueError):
    """An agent file is missing, corrupt, or not one this version can use."""


@dataclass
class TrainingState:
    """What resuming a training run needs besides the tables (a checkpoint
    of `hil train --device`): episodes done, the agent's random stream, the
    episodes before this run that the annealing schedule counts, the curve."""

    episodes: int
    rng: int  # the agent's stream state (uint64)
    schedule_from: int
    curve: EpisodeLog


@dataclass
class Agent:
    config: LearnerConfig
    encoder: StateEncoder
    q: np.ndarray  # (tables, states, actions): 1 table MISO, 2 MIMO
    seed: int
    meta: dict = field(default_factory=dict)
    training: TrainingState | None = None

    @property
    def tables(self) -> int:
        return 2 if self.config.action_set.mimo else 1


def save_agent(agent: Agent, path: Path) -> None:
    c, e = agent.config, agent.encoder
    arrays = {
        "format": np.array(FORMAT),
        "version": np.array(VERSION),
        "controller": np.array(c.name),
        "actions": np.array(c.actions),
        "annealing": np.array(c.annealing),
        "alpha": np.array(c.alpha),
        "gamma": np.array(c.gamma),
        "epsilon": np.array(c.epsilon),
        "beta": np.array(c.beta),
        "q_init": np.array(c.q_init),
        "hold": np.array(c.hold),
        "mimo_update": np.array(c.mimo_update),
        "buckets": np.array(e.buckets),
        "previous": np.array(e.previous),
        "e_max": np.array(e.e_max),
        "q": np.ascontiguousarray(agent.q, float),
        "act_left": c.action_set.left,
        "act_right": c.action_set.right,
        "seed": np.array(agent.seed),
        "meta_json": np.array(json.dumps(agent.meta, sort_keys=True)),
    }
    t = agent.training
    if t is not None:
        arrays.update(
            {
                "train_episodes": np.array(t.episodes),
                "train_rng": np.array(t.rng, np.uint64),
                "train_schedule_from": np.array(t.schedule_from),
            }
        )
        arrays.update({f"curve_{k}": np.asarray(v) for k, v in vars(t.curve).items()})
    with atomic_write(Path(path)) as f:
        np.savez_compressed(f, **arrays)


def load_agent(path: str | Path) -> Agent:
    path = Path(path)
    try:
        with path.open("rb") as f:
            magic = f.read(4)
    except FileNotFoundError:
        raise AgentFileError(f"{path}: no such agent file") from None
    except IsADirectoryError:
        raise AgentFileError(f"{path}: is a folder, not an agent file (.npz)") from None
    except OSError as exc:
        raise AgentFileError(f"{path}: cannot read the agent file: {exc.strerror}") from None
    # without the zip magic np.load takes the file for a pickle (or a bare .npy)
    # and its error advises unpickling it: say what the file is not instead
    if magic not in ZIP_MAGIC:
        raise AgentFileError(f"{path}: not an agent file (.npz): it is not a zip archive")
    try:
        with zipfile.ZipFile(path) as z:
            # the zip's directory first: an unknown member is refused unread,
            # and each known one is read only up to the size its kind can have
            members = _directory(path, z)
            data = {
                k: _array(path, z, info, SMALL_BYTES)
                for k, info in members.items()
                if k not in SIZED
            }
            _kind(path, data)
            for key, limit in _sized_limits(path, data).items():
                if key in members:
                    data[key] = _array(path, z, members[key], limit)
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError) as exc:
        # zipfile quotes the damaged header's raw bytes: cut, on one line
        raise AgentFileError(f"{path}: not an agent file (.npz): {printable(str(exc))}") from None
    return _validate(path, data)


def _directory(path: Path, z: zipfile.ZipFile) -> dict[str, zipfile.ZipInfo]:
    """The archive's members by field name, each one an agent file can hold."""
    out: dict[str, zipfile.ZipInfo] = {}
    for info in z.infolist():
        key = info.filename.removesuffix(".npy")
        if key not in MEMBERS or not info.filename.endswith(".npy"):
            raise AgentFileError(
                f"{path}: unknown member {_shown(info.filename)}"
                f" ({info.file_size:,} bytes) is not part of an agent file;"
                f" refused without reading it"
            )
        if key in out:
            raise AgentFileError(f"{path}: member {_shown(info.filename)} appears twice")
        if info.flag_bits & 0x1:
            raise AgentFileError(f"{path}: member {_shown(info.filename)} is encrypted")
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise AgentFileError(
                f"{path}: member {_shown(info.filename)} uses compression"
                f" method {info.compress_type}; agent files are deflated"
            )
        out[key] = info
    return out


def _shown(name: str) -> str:
    """A member's name as a message shows it: quoted, escaped, at most 80 characters."""
    return repr(name if len(name) <= 80 else name[:77] + "...")


def _array(path: Path, z: zipfile.ZipFile, info: zipfile.ZipInfo, limit: int) -> np.ndarray:
    """One member as an array, refused before any allocation if it declares
    more than `limit` bytes (in the zip's directory or in its .npy header)."""
    key = info.filename.removesuffix(".npy")
    if info.file_size > limit:
        raise AgentFileError(
            f"{path}: member '{key}' declares {info.file_size:,} bytes; this"
            f" agent's '{key}' takes at most {limit:,}"
        )
    with z.open(info) as f:
        raw = f.read(limit + 1)  # zipfile stops at the declared size
    buf = io.BytesIO(raw)
    try:
        version = npy.read_magic(buf)
        if version not in ((1, 0), (2, 0)):
            raise ValueError(f".npy version {version[0]}.{version[1]}")
        read_header = npy.read_array_header_1_0 if version == (1, 0) else npy.read_array_header_2_0
        shape, _, dtype = read_header(buf)
    except ValueError as exc:  # numpy's words for a bad magic or header
        raise AgentFileError(f"{path}: member '{key}' is not a .npy array: {exc}") from None
    if dtype.hasobject:
        raise AgentFileError(
            f"{path}: member '{key}' holds Python objects; agent files hold numbers and text only"
        )
    if buf.tell() + math.prod(shape) * dtype.itemsize != len(raw):
        raise AgentFileError(
            f"{path}: member '{key}' declares shape {shape} of {dtype} but"
            f" holds {len(raw) - buf.tell():,} bytes of data"
        )
    buf.seek(0)
    return npy.read_array(buf, allow_pickle=False)


def _sized_limits(path: Path, data: dict) -> dict[str, int]:
    """The most bytes the Q-table and the curve's columns can take, from the
    fields that fix their shapes (8 bytes a value, and a .npy header)."""
    actions = _field(path, data, "actions", "str")
    if actions not in ACTION_SETS:
        raise AgentFileError(f"{path}: unknown action set '{printable(actions)}'")
    aset = ACTION_SETS[actions]
    states = StateEncoder(_buckets(path, data), _field(path, data, "previous", "bool")).states
    # the trainer holds two tables as wide as the action set for every agent
    # (hil.options.arguments.q_values_per_state): past its bound no training made this file
    if 2 * states * aset.size > MAX_Q_VALUES:
        raise AgentFileError(
            f"{path}: a {actions} agent over {states:,} states needs"
            f" {2 * states * aset.size:,} Q-values in training; the trainer"
            f" holds at most {MAX_Q_VALUES:,}"
        )
    limits = {"q": (2 if aset.mimo else 1) * states * aset.size * 8 + NPY_HEADER_BYTES}
    if "train_episodes" in data:
        limits.update(
            {
                f"curve_{name}": _episodes(path, data) * 8 + NPY_HEADER_BYTES
                for name in EpisodeLog.__dataclass_fields__
            }
        )
    return limits


def _buckets(path: Path, data: dict) -> int:
    buckets = _field(path, data, "buckets", "int")
    if not 1 <= buckets <= MAX_BUCKETS:
        raise AgentFileError(f"{path}: 'buckets' must be from 1 to {MAX_BUCKETS}, is {buckets}")
    return buckets


def _episodes(path: Path, data: dict) -> int:
    episodes = _field(path, data, "train_episodes", "int")
    if not 0 <= episodes <= MAX_EPISODES:
        raise AgentFileError(
            f"{path}: 'train_episodes' must be from 0 to {MAX_EPISODES:,}, is {episodes}"
        )
    return episodes


def _field(path: Path, data: dict, key: str, kind: str):
    if key not in data:
        raise AgentFileError(f"{path}: agent file lacks '{key}'")
    value = data[key]
    if kind == "array":
        return value
    if value.shape != ():
        raise AgentFileError(f"{path}: '{key}' should be a single value, has shape {value.shape}")
    item = value.item()
    checks = {"str": str, "int": int, "float": (int, float), "bool": bool}
    if not isinstance(item, checks[kind]) or (kind in ("int", "float") and isinstance(item, bool)):
        raise AgentFileError(f"{path}: '{key}' should be {kind}, is {type(item).__name__}")
    return item


def _number(path: Path, data: dict, key: str, bounds: tuple) -> float:
    """A float field inside `bounds` (hil.learning.learners.within)."""
    value = _field(path, data, key, "float")
    if not within(value, bounds):
        wanted = "a finite number" if bounds == ANY_FINITE else range_text(bounds)
        raise AgentFileError(f"{path}: '{key}' must be {wanted}, is {value}")
    return float(value)


def _kind(path: Path, data: dict) -> None:
    if data.get("format", np.array("")).shape != () or str(data.get("format")) != FORMAT:
        raise AgentFileError(f"{path}: not a hil agent file (no format '{FORMAT}')")
    version = _field(path, data, "version", "int")
    if version != VERSION:
        raise AgentFileError(
            f"{path}: agent file version {version}; this hil reads version {VERSION}"
        )


def _validate(path: Path, data: dict) -> Agent:
    _kind(path, data)
    name = _field(path, data, "controller", "str")
    if name not in LEARNERS:
        raise AgentFileError(
            f"{path}: unknown learner '{printable(name)}' (expected one of {', '.join(LEARNERS)})"
        )
    actions = _field(path, data, "actions", "str")  # a known set: _sized_limits checked
    config = LearnerConfig(
        name,
        actions,
        _field(path, data, "annealing", "bool"),
        **{key: _number(path, data, key, bounds) for key, bounds in LEARNING_RANGES.items()},
        q_init=_number(path, data, "q_init", ANY_FINITE),
        **_decision(path, data),
    )
    # e_max divides every error (hil.learning.encoding.symbol): 0 or NaN would
    # drive blind or stop mid-episode
    encoder = StateEncoder(
        _buckets(path, data),
        _field(path, data, "previous", "bool"),
        _number(path, data, "e_max", POSITIVE),
    )
    q = _field(path, data, "q", "array")
    aset = config.action_set
    tables = 2 if aset.mimo else 1
    want = (tables, encoder.states, aset.size)
    if q.shape != want or q.dtype.kind != "f":
        raise AgentFileError(
            f"{path}: Q-table has shape {q.shape} ({q.dtype}); a {name} agent"
            f" with {encoder.describe()} and {aset.size} actions needs {want}"
        )
    if not np.all(np.isfinite(q)):
        raise AgentFileError(f"{path}: Q-table holds NaN or infinite values")
    for key, expected in (("act_left", aset.left), ("act_right", aset.right)):
        got = _field(path, data, key, "array")
        if (
            got.shape != expected.shape
            or got.dtype.kind not in "iuf"
            or not np.allclose(got, expected)
        ):
            raise AgentFileError(f"{path}: '{key}' does not match the {actions} action set")
    seed = _field(path, data, "seed", "int")
    if seed < 0:
        raise AgentFileError(f"{path}: 'seed' must be at least 0, is {seed}")
    try:
        meta = json.loads(_field(path, data, "meta_json", "str"))
    except json.JSONDecodeError as exc:
        raise AgentFileError(f"{path}: 'meta_json' is not JSON: {exc}") from None
    except RecursionError:
        raise AgentFileError(f"{path}: 'meta_json' is nested too deeply") from None
    if not isinstance(meta, dict):
        raise AgentFileError(
            f"{path}: 'meta_json' should be a JSON object, is {type(meta).__name__}"
        )
    return Agent(config, encoder, q.astype(float), seed, meta, _training(path, data))


def _decision(path: Path, data: dict) -> dict:
    """The decision interval and the MIMO update; a file written before
    they existed held every action one sample and updated independently."""
    out = {}
    if "hold" in data:
        hold = _field(path, data, "hold", "int")
        if not 1 <= hold <= MAX_HOLD:
            raise AgentFileError(f"{path}: 'hold' must be from 1 to {MAX_HOLD} samples, is {hold}")
        out["hold"] = hold
    if "mimo_update" in data:
        update = _field(path, data, "mimo_update", "str")
        if update not in MIMO_UPDATES:
            raise AgentFileError(
                f"{path}: unknown 'mimo_update' '{printable(update)}' (expected one of"
                f" {', '.join(MIMO_UPDATES)})"
            )
        out["mimo_update"] = update
    return out


def _training(path: Path, data: dict) -> TrainingState | None:
    """The checkpoint's training state, if the file has one."""
    if "train_episodes" not in data:
        return None
    episodes = _episodes(path, data)
    rng = _field(path, data, "train_rng", "array")
    if rng.shape != () or rng.dtype != np.uint64:
        raise AgentFileError(
            f"{path}: 'train_rng' should be one uint64, is {rng.dtype} {rng.shape}"
        )
    columns = {}
    for name in EpisodeLog.__dataclass_fields__:
        values = _field(path, data, f"curve_{name}", "array")
        if values.shape != (episodes,) or values.dtype.kind not in "biuf":
            raise AgentFileError(
                f"{path}: 'curve_{name}' has shape {values.shape} ({values.dtype}),"
                f" expected ({episodes},) numbers for {episodes} episodes"
            )
        columns[name] = values
    schedule_from = _field(path, data, "train_schedule_from", "int")
    if schedule_from < 0:
        raise AgentFileError(
            f"{path}: 'train_schedule_from' must be at least 0, is {schedule_from}"
        )
    return TrainingState(episodes, int(rng), schedule_from, EpisodeLog(**columns))
