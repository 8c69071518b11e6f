"""Hostile agent files (issue 28, item 4): every field checked for range and
finiteness, the zip's directory read before any member, declared sizes
bounded, and --resume short of the checkpoint's episodes a usage error."""

import io
import struct
import zipfile

import numpy as np
import pytest
from cli_output import error_lines
from npz_members import rewritten

from devices.world.profiles import default_profile
from hil.cli import main
from hil.learning.agent_file import Agent, AgentFileError, TrainingState, load_agent, save_agent
from hil.learning.curves import EpisodeLog
from hil.learning.encoding import StateEncoder
from hil.learning.learners import learner


def _base(tmp_path, training: TrainingState | None = None):
    path = tmp_path / "base.npz"
    q = np.full((1, 13, 9), 50.0)
    save_agent(Agent(learner("eps-miso"), StateEncoder(11, False, 0.66), q, 1, {}, training), path)
    return path


def _with(tmp_path, name, **changes):
    """The base agent with members changed, added (a new key) or removed (None)."""
    return rewritten(_base(tmp_path), tmp_path / name, **changes)


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"e_max": np.array(0.0)}, "'e_max' must be more than 0, is 0.0"),
        ({"e_max": np.array(np.nan)}, "'e_max' must be more than 0, is nan"),
        ({"e_max": np.array(-0.5)}, "'e_max' must be more than 0, is -0.5"),
        ({"e_max": np.array(np.inf)}, "'e_max' must be more than 0, is inf"),
        ({"alpha": np.array(np.nan)}, "'alpha' must be more than 0 and at most 1, is nan"),
        ({"alpha": np.array(0.0)}, "'alpha' must be more than 0 and at most 1, is 0.0"),
        ({"gamma": np.array(1.5)}, "'gamma' must be between 0 and 1, is 1.5"),
        ({"epsilon": np.array(-0.1)}, "'epsilon' must be between 0 and 1, is -0.1"),
        ({"beta": np.array(0.0)}, "'beta' must be more than 0, is 0.0"),
        ({"q_init": np.array(np.inf)}, "'q_init' must be a finite number, is inf"),
        ({"q_init": np.array(True)}, "'q_init' should be float, is bool"),
        ({"buckets": np.array(0)}, "'buckets' must be from 1 to 400, is 0"),
        ({"buckets": np.array(10**9)}, "'buckets' must be from 1 to 400, is 1000000000"),
        ({"seed": np.array(-3)}, "'seed' must be at least 0, is -3"),
        ({"q": np.full((1, 13, 9), np.inf)}, "Q-table holds NaN or infinite values"),
        ({"q": np.zeros((13, 9))}, r"Q-table has shape \(13, 9\)"),
        ({"act_left": np.array(["a"] * 9)}, "'act_left' does not match the miso9 action set"),
        ({"meta_json": np.array("[1, 2]")}, "'meta_json' should be a JSON object, is list"),
        (
            {"meta_json": np.array("[" * 100_000 + "]" * 100_000)},
            "'meta_json' is nested too deeply",
        ),
        ({"q": np.array([{"a": 1}], dtype=object)}, "member 'q' holds Python objects"),
    ],
)
def test_a_field_out_of_range_is_refused_naming_it(tmp_path, changes, message):
    with pytest.raises(AgentFileError, match=message):
        load_agent(_with(tmp_path, "bad.npz", **changes))


def test_e_max_zero_is_bad_input_for_hil_eval_not_a_crash_mid_episode(tmp_path, capsys):
    # it was a ZeroDivisionError in the encoder's kernel, and NaN drove blind
    for value in (0.0, np.nan):
        path = _with(tmp_path, "zero.npz", e_max=np.array(value))
        assert main(["eval", "--controller", str(path), "--no-log", "--tries", "1"]) == 2
        lines = error_lines(capsys.readouterr().err)
        assert lines == [f"hil eval: error: {path}: 'e_max' must be more than 0, is {value}"]


def _set_declared_size(path, member: str, size: int) -> None:
    """Rewrite the uncompressed size that the zip's central directory declares
    for `member` (the local header keeps its own: readers trust the directory)."""
    data = bytearray(path.read_bytes())
    name = member.encode()
    at = 0
    while (at := data.find(b"PK\x01\x02", at)) >= 0:
        (name_len,) = struct.unpack_from("<H", data, at + 28)
        if data[at + 46 : at + 46 + name_len] == name:
            struct.pack_into("<I", data, at + 24, size)
            path.write_bytes(bytes(data))
            return
        at += 4
    raise AssertionError(f"{member} not in {path}")


def test_an_unknown_member_is_refused_from_the_directory_without_being_read(tmp_path):
    path = _base(tmp_path)
    with zipfile.ZipFile(path, "a") as z:
        z.writestr("payload.bin", b"\0" * 1000, zipfile.ZIP_DEFLATED)
    # 3 GB declared: reading it would fail on its size or CRC, never on its name
    _set_declared_size(path, "payload.bin", 3_000_000_000)
    with pytest.raises(AgentFileError) as caught:
        load_agent(path)
    assert str(caught.value) == (
        f"{path}: unknown member 'payload.bin' (3,000,000,000 bytes) is"
        f" not part of an agent file; refused without reading it"
    )


def test_a_known_member_declaring_more_than_its_shape_allows_is_refused_unread(tmp_path):
    path = _base(tmp_path)
    _set_declared_size(path, "q.npy", 3_000_000_000)
    # 1 table x 13 states x 9 actions x 8 bytes + the .npy header allowance
    with pytest.raises(
        AgentFileError,
        match=r"member 'q' declares 3,000,000,000 bytes; this"
        r" agent's 'q' takes at most 10,936$",
    ):
        load_agent(path)


def test_a_npy_header_declaring_a_huge_shape_is_refused_before_allocation(tmp_path):
    path = _with(tmp_path, "lying.npz", q=None)
    head = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        head, {"descr": "<f8", "fortran_order": False, "shape": (1, 10**9, 9)}
    )
    with zipfile.ZipFile(path, "a") as z:
        z.writestr("q.npy", head.getvalue() + np.zeros(117).tobytes())
    with pytest.raises(
        AgentFileError,
        match=r"member 'q' declares shape \(1, 1000000000, 9\)"
        r" of float64 but holds 936 bytes of data",
    ):
        load_agent(path)


def test_a_q_table_larger_than_any_training_makes_is_refused(tmp_path):
    path = _with(
        tmp_path,
        "wide.npz",
        controller=np.array("sa-mimo"),
        actions=np.array("mimo441"),
        buckets=np.array(400),
        previous=np.array(True),
    )
    with pytest.raises(AgentFileError, match="the trainer holds at most 100,000,000"):
        load_agent(path)


def test_a_duplicated_or_encrypted_member_is_refused(tmp_path):
    path = _base(tmp_path)
    with zipfile.ZipFile(path, "a") as z, pytest.warns(UserWarning, match="Duplicate name"):
        z.writestr("seed.npy", b"")
    with pytest.raises(AgentFileError, match="member 'seed.npy' appears twice"):
        load_agent(path)


def _checkpoint(tmp_path, episodes: int):
    """A checkpoint of `hil train --device` after `episodes` episodes, for the
    default robot's encoder."""
    encoder = StateEncoder.for_profile(default_profile())
    curve = EpisodeLog(**{name: np.zeros(episodes) for name in EpisodeLog.__dataclass_fields__})
    path = tmp_path / "ckpt.npz"
    config = learner("eps-miso")
    q = np.full((1, encoder.states, config.action_set.size), 50.0)
    save_agent(Agent(config, encoder, q, 0, {}, TrainingState(episodes, 12345, 0, curve)), path)
    return path


def test_resume_with_fewer_episodes_than_trained_is_a_usage_error(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = _checkpoint(tmp_path, 5)
    assert load_agent(path).training.episodes == 5
    code = main(
        [
            "train",
            "--controller",
            "eps-miso",
            "--device",
            "sim",
            "--no-log",
            "--resume",
            str(path),
            "--episodes",
            "3",
        ]
    )
    assert code == 2
    assert error_lines(capsys.readouterr().err) == [
        f"hil train: error: --resume {path}: the agent has trained 5 episodes, more than"
        f" --episodes 3 (the total to reach); give at least 5"
    ]


def test_a_curve_column_of_text_is_refused(tmp_path):
    path = _checkpoint(tmp_path, 2)
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    data["curve_score"] = np.array(["a", "b"])
    np.savez(path, **data)
    with pytest.raises(
        AgentFileError,
        match=r"'curve_score' has shape \(2,\) \(<U1\), expected"
        r" \(2,\) numbers for 2 episodes",
    ):
        load_agent(path)


def test_a_damaged_member_name_is_one_short_line(tmp_path):
    # zipfile's message for a local header that disagrees with the directory
    # quotes the header's raw bytes (a Hypothesis case: 34 kB in one message)
    path = _base(tmp_path)
    data = path.read_bytes()
    at = data.index(b"version.npy")  # the first: its local header, not the directory's
    # the local header's name length (4 bytes before the name) said to be 3000
    path.write_bytes(data[: at - 4] + struct.pack("<H", 3000) + data[at - 2 :])
    with pytest.raises(AgentFileError) as caught:
        load_agent(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: not an agent file (.npz): ")
    assert "\n" not in message and len(message) < len(str(path)) + 200
