"""`hil check-robot`: the reference robots keep every clause of
docs/protocol.md, and scripted mocks break the clauses they should."""

import json

import pytest

from hil.cli import main


def check(capsys, device: str, *extra: str):
    code = main(["check-robot", "--device", device, "--json", *extra])
    doc = json.loads(capsys.readouterr().out)
    return code, {c["clause"]: c for c in doc["clauses"]}, doc


@pytest.mark.parametrize(
    "device, applicable",
    [("mock:ok", 9), ("mock:realtime", 7), ("emulator", 9), ("emulator:realtime", 7)],
)
def test_the_reference_robots_keep_every_clause(capsys, device, applicable):
    code, clauses, doc = check(capsys, device)
    assert code == 0 and doc["broken"] == 0 and doc["kept"] == applicable
    assert len(clauses) == 9
    assert all(c["outcome"] in ("kept", "not applicable") for c in clauses.values())


def test_a_robot_that_refuses_the_version_breaks_the_hello(capsys):
    code, clauses, doc = check(capsys, "mock:wrong-version")
    assert code == 1 and doc["broken"] == 1 and doc["kept"] == 0
    hello = clauses["answers HELLO with a valid INFO"]
    assert hello["outcome"] == "broken" and "says protocol version 99" in hello["detail"]
    assert {c["outcome"] for name, c in clauses.items() if c is not hello} == {"not applicable"}


def test_a_robot_no_one_starts_breaks_the_episode_start(capsys):
    code, clauses, _ = check(capsys, "mock:unattended", "--start-wait", "1")
    assert code == 1
    start = clauses["starts an episode: EPISODE_READY, then SENSOR sample 0"]
    assert start["outcome"] == "broken" and "within 1 s of EPISODE_START" in start["detail"]


def test_a_mislabelled_answer_breaks_the_step(capsys):
    code, clauses, _ = check(capsys, "mock:mislabel:2")
    step = clauses["steps once for the COMMAND of its sample, answering with the next"]
    assert code == 1 and step["outcome"] == "broken"
    assert step["detail"] == "answered with sample 11"


def test_the_human_readable_report_names_the_section(capsys):
    assert main(["check-robot", "--device", "mock:wrong-version"]) == 1
    out = capsys.readouterr().out
    assert "broken         answers HELLO with a valid INFO" in out
    assert "[docs/protocol.md: The exchange 1; What the bench accepts in INFO]" in out
    assert out.rstrip().endswith("0 clauses kept, 1 broken, 8 not applicable")


def test_a_device_without_a_wire_is_refused(capsys):
    assert main(["check-robot", "--device", "sim"]) == 2
    assert "checks a robot that speaks the wire protocol" in capsys.readouterr().err
