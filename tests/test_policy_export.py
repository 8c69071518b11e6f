"""hil export-policy and the firmware's stand-alone mode."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from cli_output import error_lines

from hil.cli import main
from hil.controllers.policy_export import bucket_thresholds, onboard_bucket
from hil.learning.encoding import StateEncoder, symbol
from hil.options import setup
from hil.rules import ArrayGeometry, error_of_row


def test_the_onboard_bucket_rule_equals_the_bench_encoder_on_random_readings():
    profile = setup.robot("paper", None)
    enc = StateEncoder.for_profile(profile)
    geometry = ArrayGeometry.of(profile)
    thresholds = bucket_thresholds(enc, profile)
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(3000):
        width = rng.integers(1, 6)  # a line 1-5 sensors wide, with stray bits
        row = np.zeros((1, 32), bool)
        start = rng.integers(0, 33 - width)
        row[0, start : start + width] = True
        row[0, rng.integers(0, 32, rng.integers(0, 3))] = True
        e, seen = error_of_row(row, 0, geometry.lateral_m, geometry.ahead_m)
        idx = np.flatnonzero(row[0])
        assert onboard_bucket(len(idx), int(idx.sum()), thresholds) == symbol(
            e, seen, enc.buckets, enc.e_max
        )
        checked += 1
    assert checked == 3000


def test_thresholds_for_the_paper_robot_by_hand():
    # the middle bucket (5 of 11) holds the centred line: sensors 15 and 16
    profile = setup.robot("paper", None)
    thresholds = bucket_thresholds(StateEncoder.for_profile(profile), profile)
    assert len(thresholds) == 10
    assert onboard_bucket(2, 31, thresholds) == 5
    assert onboard_bucket(1, 0, thresholds) == 10  # under the leftmost sensor: far left
    assert onboard_bucket(1, 31, thresholds) == 0  # under the rightmost one
    assert all(a > b for a, b in itertools.pairwise(thresholds))


def test_export_policy_errors_name_the_problem(tmp_path, capsys):
    bad = tmp_path / "agent.npz"
    bad.write_bytes(b"not a zip")
    assert main(["export-policy", str(bad), "--out", str(tmp_path / "p.h")]) == 2
    assert "agent.npz" in capsys.readouterr().err
    out = tmp_path / "p.h"
    out.write_text("keep me")
    assert main(["export-policy", "pd", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err and out.read_text() == "keep me"


@pytest.mark.firmware
@pytest.mark.parametrize("source", ["agent", "pd"])
def test_a_standalone_policy_on_board_completes_paper_train(tmp_path, capsys, source):
    if source == "agent":
        agent = tmp_path / "mimo.npz"
        assert (
            main(
                [
                    "train",
                    "--controller",
                    "sa-mimo",
                    "--out",
                    str(agent),
                    "--no-log",
                    "--robot",
                    "paper",
                    "--json",
                ]
            )
            == 0
        )
        capsys.readouterr()
        source = str(agent)
    header = tmp_path / "policy.h"
    assert main(["export-policy", source, "--out", str(header), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["kind"] == ("pd" if source == "pd" else "q")
    assert (
        main(
            [
                "fil",
                "--standalone",
                str(header),
                "--track",
                "paper-train",
                "--json",
                "--robot",
                "paper",
                "--no-log",
            ]
        )
        == 0
    )
    run = json.loads(capsys.readouterr().out)
    assert [t["end"] for t in run["tries"]] == ["complete"] * 5
    assert all(t["segments"] == 8 for t in run["tries"])
    # the same controller driven by the bench, in the simulator
    assert (
        main(
            [
                "eval",
                "--controller",
                "pd" if source == "pd" else source,
                "--track",
                "paper-train",
                "--json",
                "--no-log",
                "--robot",
                "paper",
            ]
        )
        == 0
    )
    bench = json.loads(capsys.readouterr().out)
    for on_board, on_bench in zip(run["tries"], bench["tries"]):
        assert on_board["direction"] == on_bench["direction"]
        if source == "pd":  # float32 on board: a duty may land one 1e-4 step away
            assert abs(on_board["score"] - on_bench["score"]) < 0.05
        else:  # a table and integer thresholds: exactly the bench's choices
            assert (on_board["score"], on_board["steps"]) == (on_bench["score"], on_bench["steps"])


@pytest.mark.firmware
def test_an_agent_with_the_previous_frame_in_its_state_drives_on_board_as_on_the_bench(
    tmp_path, capsys
):
    agent, header = tmp_path / "prev.npz", tmp_path / "prev.h"
    assert (
        main(
            [
                "train",
                "--controller",
                "sa-miso",
                "--previous",
                "--episodes",
                "300",
                "--out",
                str(agent),
                "--no-log",
                "--json",
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert main(["export-policy", str(agent), "--out", str(header), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["states"] == 13 * 13
    assert (
        main(
            [
                "fil",
                "--standalone",
                str(header),
                "--track",
                "paper-train",
                "--tries",
                "3",
                "--json",
                "--no-log",
            ]
        )
        == 0
    )
    on_board = json.loads(capsys.readouterr().out)["tries"]
    assert (
        main(
            [
                "eval",
                "--controller",
                str(agent),
                "--track",
                "paper-train",
                "--tries",
                "3",
                "--json",
                "--no-log",
            ]
        )
        == 0
    )
    on_bench = json.loads(capsys.readouterr().out)["tries"]
    keys = ("direction", "segments", "score", "steps", "end")
    assert [{k: t[k] for k in keys} for t in on_board] == [
        {k: t[k] for k in keys} for t in on_bench
    ]


def test_an_even_bucket_count_is_refused(tmp_path, capsys):
    agent = tmp_path / "even.npz"
    assert (
        main(
            [
                "train",
                "--controller",
                "sa-miso",
                "--buckets",
                "10",
                "--episodes",
                "20",
                "--out",
                str(agent),
                "--no-log",
                "--json",
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert main(["export-policy", str(agent), "--out", str(tmp_path / "p.h")]) == 2
    err = capsys.readouterr().err
    assert "10 error buckets" in err and "odd --buckets" in err
    assert not (tmp_path / "p.h").exists()


@pytest.mark.firmware
def test_a_standalone_run_is_recorded_and_replays(tmp_path, capsys):
    header, log = tmp_path / "pd.h", tmp_path / "sa.mcap"
    assert main(["export-policy", "pd", "--out", str(header), "--json"]) == 0
    capsys.readouterr()
    assert (
        main(
            [
                "fil",
                "--standalone",
                str(header),
                "--track",
                "paper-train",
                "--tries",
                "2",
                "--json",
                "--log",
                str(log),
            ]
        )
        == 0
    )
    run = json.loads(capsys.readouterr().out)
    assert main(["replay", str(log), "--json"]) == 0
    replay = json.loads(capsys.readouterr().out)
    assert [e["score"] for e in replay["episodes"]] == [t["score"] for t in run["tries"]]
    assert replay["all_match"] and replay["attachments"] == ["pd.h"]


def test_export_policy_from_a_log_says_it_is_not_an_agent_file(tmp_path, capsys):
    log = tmp_path / "run.mcap"
    log.write_bytes(b"\x89MCAP0\r\n" + b"\0" * 64)
    assert main(["export-policy", str(log), "--out", str(tmp_path / "p.h")]) == 2
    err = capsys.readouterr().err
    assert f"{log}: not an agent file (.npz): it is not a zip archive" in err
    assert "pickle" not in err and not (tmp_path / "p.h").exists()


@pytest.mark.parametrize(
    "content", [b"int main(void) { return 0; }\n", b"\x89MCAP0\r\n" + b"\0" * 64, b""]
)
def test_standalone_refuses_a_file_not_written_by_export_policy(tmp_path, capsys, content):
    path = tmp_path / "policy.h"
    path.write_bytes(content)
    assert main(["fil", "--standalone", str(path), "--tries", "1", "--no-log"]) == 2
    err = capsys.readouterr().err
    assert f"{path}: not a policy header written by hil export-policy (" in err
    assert "building the firmware" not in err and len(error_lines(err)) == 1


def test_standalone_names_a_missing_file_and_a_folder(tmp_path, capsys):
    assert main(["fil", "--standalone", str(tmp_path / "absent.h"), "--no-log"]) == 2
    err = capsys.readouterr().err
    assert "absent.h: no such policy header" in err and len(error_lines(err)) == 1
    assert main(["fil", "--standalone", str(tmp_path), "--no-log"]) == 2
    err = capsys.readouterr().err
    assert f"{tmp_path}: is a folder, not a policy header" in err and len(error_lines(err)) == 1


@pytest.mark.firmware
def test_a_header_that_does_not_compile_does_not_blame_the_toolchain(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("HIL_CACHE", str(tmp_path / "cache"))
    header = tmp_path / "pd.h"
    assert main(["export-policy", "pd", "--out", str(header)]) == 0
    header.write_text(header.read_text().replace("POLICY_KP", "POLICY_KQ"))
    capsys.readouterr()
    assert main(["fil", "--standalone", str(header), "--tries", "1", "--no-log"]) == 2
    err = capsys.readouterr().err
    assert "building the firmware failed:" in err and "POLICY_KP" in err
    assert "gcc-avr" not in err
