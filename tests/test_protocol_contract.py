"""What the bench accepts from a robot and what it says when a robot breaks
the protocol (docs/protocol.md): the hello's ranges, the sample numbers, the
robot's own errors as end reasons, impossible ground truth, the link's
counters after a run."""

import json
import math
from dataclasses import replace

import pytest

from devices.device import DeviceInfo, ProtocolViolation
from devices.protocol import messages as m
from devices.transports.mock import mock_device
from devices.transports.protocol_device import info_problem
from devices.world.sim_device import SimDevice
from devices.world.tracks import resolve_track
from hil.cli import main
from hil.controllers.pd import make_pd
from hil.eval.episode import run_episode
from hil.eval.tries import check_fits_profile, evaluate, on_device
from hil.judge import EpisodeResult
from hil.rules import ArrayGeometry, EpisodeRules

TRACK = resolve_track("paper-train")


def info(**change) -> m.Info:
    fields = dict(
        seq=1,
        version=1,
        sensor_count=32,
        ts_us=10_000,
        capabilities=m.CAP_LOCKSTEP,
        identity="line follower 7",
    )
    return m.Info(**{**fields, **change})


@pytest.mark.parametrize(
    "change, problem",
    [
        ({}, ""),
        ({"sensor_count": 5}, ""),
        ({"sensor_count": 4}, "reports 4 sensors; the bench takes 5 to 32"),
        ({"sensor_count": 33}, "reports 33 sensors; the bench takes 5 to 32"),
        ({"ts_us": 999}, "sampling period of 999 us; the bench takes 1000 to 100000 us"),
        ({"ts_us": 100_001}, "sampling period of 100001 us"),
        ({"capabilities": 0x0A}, "capability bits 0x08, which version 1 does not define"),
        ({"identity": "x" * 65}, "identity is not UTF-8 text of at most 64 bytes"),
        ({"identity": "bad\ufffdtext"}, "identity is not UTF-8 text"),
        ({"identity": "two\nlines"}, "identity 'two\\nlines' has control characters"),
        ({"version": 2}, "says protocol version 2; this bench speaks 1"),
    ],
)
def test_every_info_field_is_range_checked(change, problem):
    found = info_problem(info(**change))
    assert (found == "") if not problem else (problem in found)


def test_a_robot_of_another_shape_than_its_profile_is_refused(profile):
    sixteen = DeviceInfo("serial", "robot", 16, profile.ts_s, False)
    with pytest.raises(
        ProtocolViolation,
        match="reports 16 sensors, and the robot profile"
        f" {profile.name} has 32: give --robot a profile of this robot",
    ):
        check_fits_profile(sixteen, profile)
    slower = DeviceInfo("serial", "robot", 32, 0.02, False)
    with pytest.raises(ProtocolViolation, match="samples every 20 ms, and the robot profile"):
        check_fits_profile(slower, profile)
    check_fits_profile(DeviceInfo("serial", "robot", 32, profile.ts_s, False), profile)


@pytest.mark.parametrize("field, value", [(0, math.nan), (2, math.inf), (3, -math.inf)])
def test_ground_truth_that_is_not_a_number_makes_the_frame_malformed(field, value):
    truth = [0.1, 0.2, 0.3, 0.4, 0.5]
    truth[field] = value
    raw = m.encode(m.Sensor(7, 1000, 0xF0, 0, 3, 4, tuple(truth)))
    with pytest.raises(m.ProtocolError, match=f"SENSOR ground truth {m.TRUTH_FIELDS[field]} is"):
        m.decode(raw)


def evaluate_mock(scenario: str, profile, tries: int = 2):
    dev = mock_device(scenario, profile, TRACK)
    dev.open()
    rules = EpisodeRules.for_run(TRACK, profile)
    results = evaluate(
        on_device(dev, make_pd(profile.ts_s), rules, ArrayGeometry.of(profile)),
        TRACK,
        rules,
        tries,
        0,
        device=dev,
    )
    return dev, results


def test_a_nan_in_the_truth_is_counted_and_the_frame_sent_again(profile):
    dev, res = evaluate_mock("nan-truth:30", profile)
    assert dev.link.stats.malformed == 1 and dev.loop.resends == 1
    assert [r.end for r in res] == ["complete", "complete"]


def test_a_mislabelled_sample_ends_the_try_saying_what_happened(profile):
    _, res = evaluate_mock("mislabel:30", profile)
    assert res[0].end == "protocol-error"
    assert (
        "sample numbers jumped from 28 to 39: in lockstep the answer to the command for"
        " sample 28 is sample 29" in res[0].detail
    )
    assert res[1].end == "complete"  # the next try is a fresh episode


def test_a_realtime_robot_may_drop_samples_but_not_go_back(profile):
    dev = mock_device("realtime", profile, TRACK)
    dev.open()
    dev.start_episode(False, 0)
    dev._seen_sample = 5  # as if frames 1-5 had come
    with pytest.raises(ProtocolViolation, match="sample numbers went from 5 back to 3"):
        dev._check_sample(m.Sensor(1, 0, 0, 0, 0, 3))
    dev._check_sample(m.Sensor(1, 0, 0, 0, 0, 9))
    assert dev.loop.sample_gaps == 3 and dev._seen_sample == 9
    dev._seen_sample = 0xFFFE  # the numbers wrap at 65536
    dev._check_sample(m.Sensor(1, 0, 0, 0, 0, 1))
    assert dev.loop.sample_gaps == 5


def test_a_fault_the_robot_reports_is_its_own_end_reason(capsys):
    code = main(["eval", "--tries", "2", "--no-log", "--device", f"mock:error:{m.ERR_FAULT}"])
    out, err = capsys.readouterr()
    assert code == 1
    assert "device-fault" in out
    assert (
        "hil eval: try 1 ended device-fault: mock:error:6: the robot reported device fault" in err
    )
    assert "best score" in out and "(try 2 of 2)" in out  # try 1 has no valid score


def test_error_5_ends_the_session(capsys):
    code = main(
        ["eval", "--tries", "3", "--no-log", "--json", "--device", f"mock:error:{m.ERR_VERSION}"]
    )
    out, err = capsys.readouterr()
    doc = json.loads(out)
    assert code == 1
    assert [t["end"] for t in doc["tries"]] == ["protocol-error"]
    assert doc["best_score"] is None and doc["best_try"] is None
    assert "the robot refused the session in try 1; tries 2-3 were not run" in err


def test_no_valid_score_is_said_plainly(capsys):
    assert main(["eval", "--tries", "2", "--no-log", "--device", "mock:vanish:30"]) == 1
    out, err = capsys.readouterr()
    assert "no valid score: the device ended every try (link-lost)" in out
    assert "best score" not in out
    assert "try 1 ended link-lost" in err and "try 2 ended link-lost" in err


def test_the_link_counters_follow_every_run(capsys):
    assert main(["eval", "--tries", "1", "--no-log", "--device", "mock:noisy"]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("link: "))
    assert "damaged" in line and "commands resent" in line and "watchdog trips" in line
    assert main(["eval", "--tries", "1", "--no-log", "--json", "--device", "mock:noisy"]) == 0
    link = json.loads(capsys.readouterr().out)["link"]
    assert link["crc_errors"] + link["cobs_errors"] > 0 and link["resends"] > 0
    assert {"watchdog_trips", "missed_deadlines", "sample_gaps", "gaps", "duplicates"} <= set(link)


def test_markers_the_marker_sensors_have_not_reached_are_no_disagreement(profile):
    """Marker sensors 5 cm behind the array: a lap the truth completes ends
    before they reach the goal marker. That is not a missed marker."""
    behind = replace(profile, marker_sensors_ahead_of_axle_m=profile.sensors_ahead_of_axle_m - 0.05)
    rules = EpisodeRules.for_run(TRACK, behind)
    assert rules.marker_lag_m == pytest.approx(0.05 - 0.5 * TRACK.markers.length_m)
    dev = SimDevice(behind, TRACK)
    dev.open()
    res = run_episode(dev, make_pd(behind.ts_s), rules, ArrayGeometry.of(behind), False, 0, "")
    assert res.end == "complete" and res.truth_segments == len(TRACK.segments)
    assert res.marker_segments == res.markers_passed == len(TRACK.segments) - 1
    assert res.disagreement == ""


def test_a_marker_really_missed_is_reported():
    r = EpisodeResult(
        "cw",
        8,
        5.0,
        79.4,
        "complete",
        500,
        1.0,
        judge="truth",
        marker_segments=6,
        truth_segments=8,
        markers_passed=7,
    )
    assert r.disagreement == "markers 6, truth 8; the marker sensors had passed 7"
    assert (
        EpisodeResult(
            "cw",
            8,
            5.0,
            79.4,
            "complete",
            500,
            1.0,
            judge="truth",
            marker_segments=7,
            truth_segments=8,
            markers_passed=7,
        ).disagreement
        == ""
    )


def test_a_robot_waiting_for_its_operator_has_its_own_timeout_and_message(capsys):
    code = main(
        ["eval", "--tries", "1", "--no-log", "--device", "mock:unattended", "--operator-wait", "2"]
    )
    out, err = capsys.readouterr()
    assert code == 1
    assert "the robot waits for its operator before each try: place it on the start line" in err
    assert (
        "try 1 ended link-lost: mock:unattended: no one started the robot within 2 s: place"
        " it on the start line, driving forward (direction 0), and press its start button;"
        " --operator-wait gives a person longer"
    ) in err


def test_operator_wait_must_be_a_positive_time(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["eval", "--device", "mock:unattended", "--operator-wait", "0"])
    assert exit_.value.code == 2
    assert "--operator-wait: expected a finite number > 0, got 0" in capsys.readouterr().err


def test_the_documents_worked_example_is_one_consistent_exchange():
    """docs/protocol.md's worked example decodes frame by frame, and follows
    the document's rules: each side numbers its messages from 1, sample 0
    answers no command, every later SENSOR answers the COMMAND for the sample
    before it with that command's seq."""
    from pathlib import Path

    from devices.protocol.framing import Deframer

    text = (Path(__file__).resolve().parents[1] / "docs" / "protocol.md").read_text()
    section = text[text.index("## Worked example") : text.index("Sizes on the wire:")]
    rows = [
        line.split("|")
        for line in section.splitlines()
        if line.startswith("| host") or line.startswith("| robot")
    ]
    assert len(rows) >= 8
    deframer = Deframer()
    exchange = []
    for row in rows:
        frame_bytes = bytes.fromhex(row[4].strip().strip("`"))
        (msg,) = deframer.feed(frame_bytes)
        assert len(m.encode(msg)) == int(row[3])
        exchange.append((row[1].strip(), msg))
    assert deframer.stats.errors == 0
    for side in ("host", "robot"):
        assert [msg.seq for who, msg in exchange if who == side] == list(
            range(1, 1 + sum(who == side for who, _ in exchange))
        )
    last_command = None
    for _who, msg in exchange:
        if isinstance(msg, m.Command):
            last_command = msg
        if isinstance(msg, m.Sensor):
            if msg.sample == 0:
                assert msg.cmd_seq == 0
            else:
                assert msg.cmd_seq == last_command.seq and msg.sample == last_command.sample + 1
    assert info_problem(next(x for _, x in exchange if isinstance(x, m.Info))) == ""


def test_a_sixteen_sensor_robot_with_its_profile_is_judged_and_replayed_alike(tmp_path, capsys):
    """Any count from 5 to 32 works when the profile says it: the array, the
    error, the rules, the log and its replay all take the robot's count."""
    from pathlib import Path

    paper = Path(__file__).resolve().parents[1] / "devices/world/profiles/builtin/paper.toml"
    text = (
        paper.read_text()
        .replace("count = 32", "count = 16")
        .replace("pitch_mm = 5.0", "pitch_mm = 10.0")
    )
    profile = tmp_path / "sixteen.toml"
    profile.write_text(text)
    log = tmp_path / "sixteen.mcap"
    assert (
        main(
            [
                "eval",
                "--tries",
                "2",
                "--robot",
                str(profile),
                "--device",
                "mock:ok",
                "--track",
                "paper-train",
                "--log",
                str(log),
                "--json",
            ]
        )
        == 0
    )
    tries = json.loads(capsys.readouterr().out)["tries"]
    assert [t["end"] for t in tries] == ["complete", "complete"]
    assert main(["replay", str(log), "--json"]) == 0
    assert main(["eval", "--tries", "1", "--device", "mock:ok", "--no-log"]) == 0  # 32 again


def test_training_on_a_robot_reports_the_link_too(tmp_path, capsys):
    out = tmp_path / "agent.npz"
    assert (
        main(
            [
                "train",
                "--controller",
                "sa-mimo",
                "--device",
                "mock:noisy",
                "--episodes",
                "2",
                "--out",
                str(out),
                "--no-log",
                "--json",
            ]
        )
        == 0
    )
    link = json.loads(capsys.readouterr().out)["link"]
    assert link["frames"] > 0 and link["crc_errors"] + link["cobs_errors"] > 0
