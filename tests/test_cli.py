import json
import subprocess
import sys

import pytest
from cli_output import error_lines

from hil.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_eval_prints_the_five_try_table(capsys):
    code, out, err = run(capsys, "eval", "--tries", "5", "--controller", "p")
    assert code == 0 and err.startswith("log: runs/") and err.count("\n") == 1
    lines = out.splitlines()
    assert lines[0].startswith("controller p (base 0.6, kp 4, kd 0) | track paper-complex")
    assert "| robot paper-real (" in lines[0] and lines[0].endswith("| judge truth")
    assert lines[1].split() == ["try", "direction", "segments", "time", "[s]", "score", "end"]
    rows = [l.split() for l in lines[2:7]]
    assert [r[0] for r in rows] == ["1", "2", "3", "4", "5"]
    assert all(r[2] == "32/32" and r[5] == "complete" for r in rows)
    assert {r[1] for r in rows} <= {"cw", "ccw"}
    best = max(float(r[4]) for r in rows)
    assert lines[7].startswith(f"best score {best:.2f} (try ")


def test_eval_json_has_the_documented_fields_and_is_reproducible(capsys):
    code, out, _ = run(
        capsys, "eval", "--tries", "3", "--track", "paper-train", "--json", "--seed", "11"
    )
    assert code == 0
    doc = json.loads(out)
    assert len(doc["tries"]) == 3
    for t in doc["tries"]:
        assert {"score", "segments", "time_s", "end", "direction"} <= set(t)
        # eq (28) from the reported numbers
        assert t["score"] == pytest.approx(10 * t["segments"] - t["time_s"] / max(t["segments"], 1))
    assert doc["best_score"] == max(t["score"] for t in doc["tries"])
    assert doc["tries"][doc["best_try"] - 1]["score"] == doc["best_score"]
    _, again, _ = run(
        capsys, "eval", "--tries", "3", "--track", "paper-train", "--json", "--seed", "11"
    )
    assert again == out


def test_directions_vary_with_the_seed(capsys):
    seen = set()
    for seed in range(4):
        _, out, _ = run(
            capsys, "eval", "--tries", "5", "--track", "paper-train", "--json", "--seed", str(seed)
        )
        seen |= {t["direction"] for t in json.loads(out)["tries"]}
    assert seen == {"cw", "ccw"}


def test_same_seed_same_bytes_in_a_fresh_process():
    cmd = [
        sys.executable,
        "-m",
        "hil",
        "eval",
        "--tries",
        "2",
        "--track",
        "paper-train",
        "--robot",
        "paper-real",
        "--seed",
        "5",
    ]
    first = subprocess.run(cmd, capture_output=True, check=True).stdout
    second = subprocess.run(cmd, capture_output=True, check=True).stdout
    assert first == second and b"best score" in first


@pytest.mark.parametrize(
    "argv, message",
    [
        (["eval", "--tries", "0"], "argument --tries: expected at least 1, got 0"),
        (["eval", "--tries", "many"], "argument --tries: expected a whole number, got 'many'"),
        (["eval", "--track", "nope"], "unknown track 'nope'"),
        (
            ["eval", "--controller", "fuzzy"],
            "unknown controller 'fuzzy' (expected p, pd or an agent file from hil train)",
        ),
        (["eval", "--device", "usb"], "unknown device 'usb' (expected sim, serial:PORT[@BAUD]"),
        (["eval", "--device", "mock:haunted"], "unknown mock scenario 'haunted'"),
        (["eval", "--robot", "nobody"], "unknown robot profile 'nobody'"),
        (["eval", "--seed", "-1"], "expected a seed >= 0"),
        (["fly"], "invalid choice: 'fly'"),
        (["eval", "--kp", "fast"], "argument --kp: expected a number, got 'fast'"),
        (["eval", "--base", "1.5"], "--base 1.5: expected a duty between -1 and 1"),
        (["eval", "--kd", "nan"], "--kd nan: expected a finite number"),
        (
            ["eval", "--controller", "p", "--kd", "0.01"],
            "--kd: only the pd controller has a derivative gain (the controller is p)",
        ),
        (
            ["eval", "--controller", "agent.npz", "--kp", "2"],
            "--kp: gains are for p and pd, not for an agent file (agent.npz)",
        ),
        (["tui", "--controller", "p", "--kd", "0.01"], "--kd: only the pd controller"),
        (
            ["train", "--controller", "eps-miso", "--epsilon", "1.5"],
            "--epsilon 1.5: expected between 0 and 1",
        ),
        (
            ["train", "--controller", "eps-miso", "--alpha", "0"],
            "--alpha 0: expected more than 0 and at most 1",
        ),
        (
            ["train", "--controller", "sa-miso", "--gamma", "1.01"],
            "--gamma 1.01: expected between 0 and 1",
        ),
        (["train", "--controller", "sa-mimo", "--beta", "-1"], "--beta -1: expected more than 0"),
        (
            ["train", "--controller", "sa-mimo", "--beta", "many"],
            "argument --beta: expected a number, got 'many'",
        ),
        (
            ["train", "--controller", "sa-mimo", "--epsilon", "0.2"],
            "--epsilon: only eps-miso explores with epsilon (sa-mimo anneals; its constant is --beta)",
        ),
        (
            ["train", "--controller", "eps-miso", "--beta", "0.1"],
            "--beta: eps-miso does not anneal (its rate is --epsilon)",
        ),
        (
            ["train", "--controller", "sa-miso", "--q-init", "nan"],
            "--q-init nan: expected a finite number",
        ),
    ],
)
def test_bad_input_exits_2_with_one_line(capsys, argv, message):
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own checks exit directly
        code = exc.code
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert message in err and len(error_lines(err)) == 1 and "Traceback" not in err


def test_malformed_track_file_exits_2_naming_file_and_field(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[[segment]]\ntype = "arc"\nradius_m = 0.02\nangle_deg = 90\n')
    proc = subprocess.run(
        [sys.executable, "-m", "hil", "eval", "--track", str(bad)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1
    assert (
        str(bad) in proc.stderr and "segment[0].radius_m" in proc.stderr and ">= 0.1" in proc.stderr
    )


def test_tracks_lists_the_builtins(capsys):
    code, out, _ = run(capsys, "tracks")
    assert code == 0
    assert "paper-train" in out and "paper-complex" in out
    _, out, _ = run(capsys, "tracks", "--json")
    rows = {r["name"]: r for r in json.loads(out)}
    assert rows["paper-train"]["segments"] == 8 and rows["paper-complex"]["segments"] == 32


def test_tune_ranks_gains_by_the_worse_direction(capsys):
    code, out, _ = run(capsys, "tune", "--controller", "p", "--json", "--top", "3")
    assert code == 0
    doc = json.loads(out)
    assert doc["grid_points"] == 56 and len(doc["top"]) == 3
    worst = [c["worst_score"] for c in doc["top"]]
    assert worst == sorted(worst, reverse=True)
    assert all(c["worst_score"] == min(c["scores"]) for c in doc["top"])
    assert doc["best"]["ends"] == ["complete", "complete"]


def test_help_explains_each_command(capsys):
    for command in ("eval", "tracks", "tune"):
        with pytest.raises(SystemExit) as exit_info:
            main([command, "--help"])
        assert exit_info.value.code == 0
        assert "usage: hil " + command in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["tui", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "emulator[:realtime]" in text and "--kp KP" in text
    assert (
        "Keys: c connect, d disconnect, 1-5 show the Run, Train, Device, Controller and Calibrate tabs,"
        " t train (on a robot: p pauses and resumes), e evaluate, s stop, space emergency stop,"
        " escape leave a text field, q quit" in text
    )


def test_train_then_eval_the_agent(tmp_path, capsys):
    out = tmp_path / "agent.npz"
    code, stdout, _ = run(
        capsys, "train", "--controller", "sa-miso", "--episodes", "100", "--out", str(out), "--json"
    )
    assert code == 0
    doc = json.loads(stdout)
    assert doc["agents"][0]["episodes"] == 100 and out.exists()
    curve = (tmp_path / "agent.csv").read_text().splitlines()
    assert curve[0].startswith("episode,score,segments,time_s,end") and len(curve) == 101
    code, stdout, _ = run(
        capsys, "eval", "--controller", str(out), "--track", "paper-train", "--json"
    )
    assert code == 0 and json.loads(stdout)["controller"]["controller"] == "agent.npz"
    # a second run does not overwrite silently
    code, _, err = run(
        capsys, "train", "--controller", "sa-miso", "--episodes", "5", "--out", str(out)
    )
    assert code == 2 and "exists; pass --force" in err


def test_eval_rejects_a_bad_agent_file(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"\x00" * 64)
    code, _, err = run(capsys, "eval", "--controller", str(bad))
    assert code == 2 and "not an agent file" in err and len(error_lines(err)) == 1


def test_a_missing_serial_port_is_a_device_error(capsys):
    code, out, err = run(capsys, "eval", "--device", "serial:/dev/ttyNOPE9")
    assert code == 1 and out == ""
    assert err.startswith("hil eval: device error: serial:/dev/ttyNOPE9: cannot open the port")
    assert len(error_lines(err)) == 1


def test_gains_set_on_the_command_line_drive_the_run_and_are_reported(capsys):
    base = ["eval", "--track", "paper-train", "--tries", "2", "--json", "--no-log"]
    _, default, _ = run(capsys, *base)
    _, explicit, _ = run(capsys, *base, "--base", "0.6", "--kp", "4", "--kd", "0.01")
    assert explicit == default  # the defaults, spelled out
    code, out, _ = run(capsys, *base, "--controller", "p", "--kp", "0")
    doc = json.loads(out)
    assert code == 0 and doc["controller"] == {"controller": "p", "base": 0.6, "kp": 0.0, "kd": 0.0}
    assert doc["best_score"] < json.loads(default)["best_score"]
    assert all(t["end"] != "complete" for t in doc["tries"])  # no steering: it leaves the line
    code, out, _ = run(
        capsys,
        "eval",
        "--track",
        "paper-train",
        "--tries",
        "1",
        "--no-log",
        "--base",
        "0.3",
        "--kd",
        "0.02",
    )
    assert code == 0 and out.startswith(
        "controller pd (base 0.3, kp 4, kd 0.02) | track paper-train"
    )
    slow = float(out.splitlines()[2].split()[3])  # the try's time [s]
    assert slow > json.loads(default)["tries"][0]["time_s"]  # half the base duty: a slower lap


def test_learning_parameters_at_their_bounds_are_accepted(tmp_path, capsys):
    code, out, _ = run(
        capsys,
        "train",
        "--controller",
        "eps-miso",
        "--episodes",
        "3",
        "--epsilon",
        "1",
        "--alpha",
        "1",
        "--gamma",
        "0",
        "--no-log",
        "--out",
        str(tmp_path / "edge.npz"),
        "--json",
    )
    assert code == 0 and json.loads(out)["exploration"] == "epsilon 1"
    from hil.learning.agent_file import load_agent

    agent = load_agent(tmp_path / "edge.npz")
    assert (agent.config.alpha, agent.config.gamma, agent.config.epsilon) == (1.0, 0.0, 1.0)
    assert agent.meta["from"] == "hil train" and agent.meta["episodes_requested"] == 3


def test_each_command_registers_its_own_parser_from_the_tables(monkeypatch):
    """Learner names, baselines and device kinds are read from their tables,
    not typed again as choices: a new entry is accepted by every command."""
    from hil import cli
    from hil.learning import learners
    from hil.options import setup

    monkeypatch.setitem(learners.LEARNERS, "sa-new", learners.LEARNERS["sa-miso"])
    monkeypatch.setitem(setup.BASELINES, "p2", setup.BASELINES["p"])
    parser = cli.build_parser()
    assert parser.parse_args(["train", "--controller", "sa-new"]).controller == "sa-new"
    assert parser.parse_args(["retrain", "x.mcap", "--controller", "sa-new", "--out", "a.npz"]).run
    assert parser.parse_args(["tui", "--learner", "sa-new"]).learner == "sa-new"
    assert parser.parse_args(["tune", "--controller", "p2"]).controller == "p2"
    names = {action.dest: action for action in parser._subparsers._group_actions}["command"].choices
    assert list(names) == [
        "eval",
        "train",
        "reproduce",
        "sweep",
        "emulate",
        "fil",
        "export-policy",
        "flash",
        "ports",
        "replay",
        "retrain",
        "export",
        "tui",
        "tracks",
        "tune",
        "calibrate",
        "check-robot",
    ]
    assert all(
        names[name].get_default("run").__module__.startswith("hil.commands.") for name in names
    )


def test_main_gives_back_the_sigterm_handler_it_found(capsys):
    import signal

    def ours(signum, frame):
        raise AssertionError("not called")

    before = signal.signal(signal.SIGTERM, ours)
    try:
        assert main(["tracks"]) == 0
        assert signal.getsignal(signal.SIGTERM) is ours
        assert main(["eval", "--device", "mock:haunted"]) == 2  # and on the error path
        assert signal.getsignal(signal.SIGTERM) is ours
        with pytest.raises(SystemExit):  # argparse exits before any handler
            main(["eval", "--tries", "0"])
        assert signal.getsignal(signal.SIGTERM) is ours
    finally:
        signal.signal(signal.SIGTERM, before)
    capsys.readouterr()


def test_every_option_has_help_and_every_command_an_example_that_parses():
    import shlex

    from hil import cli

    parser = cli.build_parser()
    commands = {a.dest: a for a in parser._subparsers._group_actions}["command"].choices
    for name, sub in commands.items():
        bare = [a.option_strings or [a.dest] for a in sub._actions if a.help is None]
        assert bare == [["-h", "--help"]] or bare == [], f"hil {name}: no help for {bare}"
        text = sub.format_help()
        assert sub.epilog and sub.epilog.startswith("example"), f"hil {name} has no example"
        assert text.rstrip().endswith(sub.epilog.splitlines()[-1].strip())
        for line in sub.epilog.splitlines()[1:]:
            words = shlex.split(line)
            assert words[:2] == ["hil", name]
            assert parser.parse_args(words[1:]).command == name  # the example is valid


def test_the_tui_refuses_json(capsys):
    from hil.cli import main

    assert main(["tui", "--json"]) == 2
    assert "--json: the terminal UI is interactive and prints no JSON" in capsys.readouterr().err


def test_an_unexpected_error_is_called_a_bug_with_its_traceback(capsys, monkeypatch):
    """Every expected failure is mapped to one line; anything else is ours: the
    traceback, then a line saying so, and exit status 1."""
    from hil.commands import ports

    def broken(args):
        raise ZeroDivisionError("a bug planted by the test")

    monkeypatch.setattr(ports, "ports_command", broken)
    assert main(["ports"]) == 1
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "ZeroDivisionError" in err
    assert err.rstrip().splitlines()[-1].startswith("hil ports: this is a bug in hil ")
