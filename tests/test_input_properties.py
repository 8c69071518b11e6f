"""Property-based tests of every input format the bench reads (issue 28):
tracks, robot profiles, the config file, sweep specs and agent files. Each
starts from a real, valid file and damages it: fields replaced by values of
any TOML type (NaN, huge, negative, wrong type, deep arrays, control
characters), fields removed or added, or the bytes themselves flipped,
inserted or cut. The property: the load succeeds, or raises the project's
error (ConfigError, AgentFileError) with one line naming the file; no other
exception, ever. (The damaged MCAP logs' properties are in the logs' tests.)

Examples are few (the suite must stay fast on two cores); Hypothesis draws
new ones each run, and prints the failing file's content when one breaks."""

from __future__ import annotations

import io
import json
import math
import os
import tempfile
import tomllib
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, note, settings, strategies as st

from devices.world.config import ConfigError
from devices.world.profiles import load_profile
from devices.world.tracks import load_track
from hil import cli
from hil.learning.agent_file import AgentFileError, load_agent
from hil.sweep.spec import load_spec

ROOT = Path(__file__).parents[1]
PROPERTY = settings(
    max_examples=30, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow]
)

# ---- TOML documents, damaged -------------------------------------------------------------


def toml_value(value: Any) -> str:
    """`value` in TOML, inline (tables as {...}, arrays of tables as [{...}])."""
    if isinstance(value, Deep):
        return "[" * value + "]" * value
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        # JSON's escapes are TOML's, but for DEL, which TOML wants escaped too
        return json.dumps(value, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return (
        "{" + ", ".join(f"{toml_value(str(k))} = {toml_value(v)}" for k, v in value.items()) + "}"
    )


def toml_document(doc: dict) -> str:
    return "".join(f"{toml_value(str(k))} = {toml_value(v)}\n" for k, v in doc.items())


scalars = st.one_of(
    st.booleans(),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.sampled_from([0, 1, -1, 2, 1000, 10**6, 10**9, 2**31, 2**63 - 1]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, 0.1, 0.5, 1.0, 100.0, math.nan, math.inf]),
    st.text(st.characters(exclude_categories=("Cs",)), max_size=30),
    st.sampled_from(
        [
            "",
            "\0",
            "x" * 5000,
            "paper",
            "paper-train",
            "straight",
            "arc",
            "../x.toml",
            "eps-miso",
            "sa-mimo",
            "p",
            "grid",
            "random",
            "a/b.toml",
        ]
    ),
)
toml_values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)


class Deep(int):
    """An array nested this deep, written as text (a Python list that deep
    would be too deep for this file's own recursion)."""


# a deep nest, past the parser's recursion, now and then
deep = st.integers(min_value=1, max_value=5000).map(Deep)


def _paths(value: Any, prefix: tuple = ()) -> list[tuple]:
    """Every place in a document: keys of tables, indices of arrays."""
    out = []
    items = (
        value.items()
        if isinstance(value, dict)
        else enumerate(value)
        if isinstance(value, list)
        else ()
    )
    for k, v in items:
        out.append(prefix + (k,))
        out += _paths(v, prefix + (k,))
    return out


@st.composite
def damaged_documents(draw, base: dict) -> dict:
    """`base` with one to four places replaced, removed or given a new key."""
    doc = json.loads(json.dumps(base))  # a deep copy, of TOML's types
    for _ in range(draw(st.integers(1, 4))):
        places = _paths(doc)
        if not places:
            break
        place = draw(st.sampled_from(places))
        parent = doc
        for k in place[:-1]:
            parent = parent[k]
        action = draw(st.sampled_from(["replace", "replace", "remove", "add", "deep"]))
        if action == "replace":
            parent[place[-1]] = draw(toml_values)
        elif action == "deep":
            parent[place[-1]] = draw(deep)
        elif action == "remove":
            del parent[place[-1]]
        elif isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=10))] = draw(toml_values)
        else:
            parent.append(draw(toml_values))
    return doc


@st.composite
def damaged_bytes(draw, data: bytes) -> bytes:
    """`data` with bytes flipped, inserted or cut."""
    data = bytearray(data)
    for _ in range(draw(st.integers(1, 6))):
        at = draw(st.integers(0, max(len(data) - 1, 0)))
        action = draw(st.sampled_from(["flip", "insert", "cut", "truncate"]))
        if action == "flip" and data:
            data[at] ^= draw(st.integers(1, 255))
        elif action == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=8))
        elif action == "cut":
            del data[at : at + draw(st.integers(1, 16))]
        else:
            del data[at:]
    return bytes(data)


def toml_inputs(base_file: Path):
    """A damaged copy of `base_file`: by document, or by bytes."""
    base = tomllib.loads(base_file.read_text())
    return st.one_of(
        damaged_documents(base).map(lambda d: toml_document(d).encode()),
        damaged_bytes(base_file.read_bytes()),
    )


@contextmanager
def written(data: bytes, name: str):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / name
        path.write_bytes(data)
        yield path


def assert_one_line(error: Exception, path: Path) -> None:
    message = str(error)
    assert "\n" not in message and "\r" not in message, message
    assert message.startswith(str(path)), message
    assert len(message) < 2000, message


def loads_or_one_line_error(load, data: bytes, name: str, errors: type | tuple) -> None:
    note(f"the file: {data[:3000]!r}")
    with written(data, name) as path:
        try:
            load(path)
        except errors as exc:
            assert_one_line(exc, path)


# ---- the properties ----------------------------------------------------------------------


@PROPERTY
@given(toml_inputs(ROOT / "tests" / "tracks" / "open-course.toml"))
def test_a_damaged_track_loads_or_is_one_line(data):
    loads_or_one_line_error(load_track, data, "track.toml", ConfigError)


@PROPERTY
@given(toml_inputs(ROOT / "devices" / "world" / "profiles" / "builtin" / "paper-real.toml"))
def test_a_damaged_robot_profile_loads_or_is_one_line(data):
    loads_or_one_line_error(load_profile, data, "robot.toml", ConfigError)


@PROPERTY
@given(toml_inputs(ROOT / "docs" / "examples" / "sweep-small.toml"))
def test_a_damaged_sweep_spec_loads_or_is_one_line(data):
    loads_or_one_line_error(load_spec, data, "spec.toml", ConfigError)


def _load_config(path: Path) -> None:
    """The config file as the command line reads it: every command's options
    given its values (hil.cli.build_parser, which raises ConfigError)."""
    old = os.environ.get("HIL_CONFIG")
    os.environ["HIL_CONFIG"] = str(path)
    try:
        cli.build_parser()
    finally:
        if old is None:
            del os.environ["HIL_CONFIG"]
        else:
            os.environ["HIL_CONFIG"] = old


def _config_inputs():
    text = (
        'device = "sim"\nrobot = "paper-real"\ntrack = "paper-train"\nlog-dir = "runs"\n'
        'judge = "truth"\n[eval]\njudge = "markers"\ntrack = "paper-complex"\n'
        '[train]\nrobot = "paper"\n'
    )
    base = tomllib.loads(text)
    return st.one_of(
        damaged_documents(base).map(lambda d: toml_document(d).encode()),
        damaged_bytes(text.encode()),
    )


@PROPERTY
@given(_config_inputs())
def test_a_damaged_config_file_is_taken_or_is_one_line(data):
    loads_or_one_line_error(_load_config, data, "config.toml", ConfigError)


# ---- agent files -------------------------------------------------------------------------


def _agent_members() -> dict[str, np.ndarray]:
    """A real checkpoint's members (save_agent's own file, read back)."""
    from hil.learning.agent_file import Agent, TrainingState, save_agent
    from hil.learning.curves import EpisodeLog
    from hil.learning.encoding import StateEncoder
    from hil.learning.learners import learner

    curve = EpisodeLog(**{name: np.arange(3.0) for name in EpisodeLog.__dataclass_fields__})
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "a.npz"
        save_agent(
            Agent(
                learner("sa-mimo"),
                StateEncoder(11, False, 0.66),
                np.full((2, 13, 21), 5.0),
                3,
                {"track": "paper-train"},
                TrainingState(3, 99, 0, curve),
            ),
            path,
        )
        with np.load(path) as z:
            return {k: z[k] for k in z.files}


MEMBERS = _agent_members()
arrays = st.one_of(
    st.builds(np.array, scalars.filter(lambda v: not isinstance(v, str) or "\0" not in v)),
    st.builds(
        lambda shape, v: np.full(shape, v),
        st.lists(st.integers(0, 4), max_size=3).map(tuple),
        st.floats(allow_nan=True),
    ),
    st.builds(
        lambda shape: np.zeros(shape, np.int64), st.lists(st.integers(0, 30), max_size=3).map(tuple)
    ),
    st.sampled_from(
        [
            np.array("x" * 1000),
            np.array([1, 2, 3], np.uint8),
            np.array(2**64 - 1, np.uint64),
            np.array([{"a": 1}], dtype=object),
            np.array(1 + 2j),
            np.zeros((2, 13, 21), np.float32),
        ]
    ),
)


@st.composite
def agent_files(draw) -> bytes:
    members = dict(MEMBERS)
    for _ in range(draw(st.integers(1, 3))):
        key = draw(st.sampled_from(sorted(members) + ["extra", "q.npy.bak"]))
        action = draw(st.sampled_from(["replace", "replace", "remove"]))
        if action == "remove":
            members.pop(key, None)
        else:
            members[key] = draw(arrays)
    buf = io.BytesIO()
    np.savez(buf, **members)
    data = buf.getvalue()
    return draw(damaged_bytes(data)) if draw(st.booleans()) else data


@PROPERTY
@given(agent_files())
def test_a_damaged_agent_file_loads_or_is_one_line(data):
    loads_or_one_line_error(load_agent, data, "agent.npz", AgentFileError)


def test_the_strategies_start_from_files_that_load():
    # the properties would hold trivially if their starting files were refused
    load_track(ROOT / "tests" / "tracks" / "open-course.toml")
    load_profile(ROOT / "devices" / "world" / "profiles" / "builtin" / "paper-real.toml")
    load_spec(ROOT / "docs" / "examples" / "sweep-small.toml")
    with written(
        toml_document(
            tomllib.loads((ROOT / "tests" / "tracks" / "open-course.toml").read_text())
        ).encode(),
        "t.toml",
    ) as path:
        assert (
            load_track(path).segments
            == load_track(ROOT / "tests" / "tracks" / "open-course.toml").segments
        )
    buf = io.BytesIO()
    np.savez(buf, **MEMBERS)
    with written(buf.getvalue(), "a.npz") as path:
        assert load_agent(path).training.episodes == 3
