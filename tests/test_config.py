"""The user's config file (hil/user_config.py): where it is found, what it sets,
that the command line wins, and the one-line refusals of a bad file. Each
test writes its own file under a temporary XDG_CONFIG_HOME or HOME (conftest
points XDG_CONFIG_HOME at an empty folder for every other test)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from devices.world.profiles import builtin_profile_path
from hil import user_config
from hil.cli import build_parser, main


@pytest.fixture
def lab(tmp_path, monkeypatch):
    """Write $XDG_CONFIG_HOME/hil/config.toml; returns its path."""
    folder = tmp_path / "xdg" / "hil"
    folder.mkdir(parents=True)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg"))
    path = folder / "config.toml"

    def write(text: str) -> Path:
        path.write_text(text)
        return path

    return write


def parse(*argv):
    return build_parser().parse_args(list(argv))


def refused(capsys, *argv) -> str:
    assert main(list(argv)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err  # one line, no traceback
    return err


def test_where_the_file_is_looked_for(tmp_path):
    home = Path.home()
    assert user_config.config_path({}, "linux") == home / ".config/hil/config.toml"
    assert user_config.config_path({"XDG_CONFIG_HOME": "/etc/xdg-user"}, "linux") == Path(
        "/etc/xdg-user/hil/config.toml"
    )
    # a relative XDG_CONFIG_HOME is invalid by the XDG spec and ignored
    assert (
        user_config.config_path({"XDG_CONFIG_HOME": "rel"}, "linux")
        == home / ".config/hil/config.toml"
    )
    assert (
        user_config.config_path({"APPDATA": r"C:\Users\lab\AppData\Roaming"}, "win32")
        == Path(r"C:\Users\lab\AppData\Roaming") / "hil" / "config.toml"
    )
    assert (
        user_config.config_path({}, "darwin")
        == home / "Library/Application Support/hil/config.toml"
    )
    assert (
        user_config.config_path(
            {"HIL_CONFIG": str(tmp_path / "x.toml"), "XDG_CONFIG_HOME": "/elsewhere"}, "linux"
        )
        == tmp_path / "x.toml"
    )


def test_no_file_leaves_the_built_in_defaults():
    args = parse("eval")
    assert (args.device, args.track, args.robot, args.judge, args.log_dir) == (
        "sim",
        "paper-complex",
        "paper-real",
        None,
        "runs",
    )


def test_values_from_the_file_are_used_and_the_command_line_wins(lab):
    lab(
        'device = "mock:noisy"\ntrack = "paper-train"\nrobot = "paper"\n'
        '[eval]\njudge = "markers"\ntrack = "paper-complex"\n'
    )
    args = parse("eval")
    assert (args.device, args.track, args.robot, args.judge) == (
        "mock:noisy",
        "paper-complex",
        "paper",
        "markers",
    )  # [eval] wins over the top level
    args = parse("eval", "--device", "sim", "--track", "paper-train", "--judge", "truth")
    assert (args.device, args.track, args.judge) == ("sim", "paper-train", "truth")
    tune = parse("tune")
    assert (tune.track, tune.robot) == ("paper-train", "paper")  # no [tune]: the top level
    assert parse("tui").device == "mock:noisy"


def test_a_run_takes_its_defaults_from_the_file(lab, capsys):
    lab('device = "mock:noisy"\ntrack = "paper-train"\n[eval]\njudge = "markers"\n')
    assert main(["eval", "--tries", "1", "--no-log", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert (doc["device"], doc["track"], doc["judge"]) == ("mock:noisy", "paper-train", "markers")
    assert doc["link"]["crc_errors"] > 0  # it did drive the noisy mock


def test_a_top_level_device_does_not_send_hil_train_to_a_robot(lab):
    lab('device = "emulator"\nrobot = "paper-real"\n')
    assert parse("train", "--controller", "sa-mimo").device is None  # the batched simulator
    assert parse("reproduce").robot == "paper"  # the paper's equations
    lab(
        'device = "emulator"\n[train]\ndevice = "emulator:realtime"\n[reproduce]\nrobot = "paper-real"\n'
    )
    assert parse("train", "--controller", "sa-mimo").device == "emulator:realtime"
    assert parse("reproduce").robot == "paper-real"


def test_help_shows_the_effective_default_and_its_file(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.delenv("XDG_CONFIG_HOME")
    path = tmp_path / ".config" / "hil" / "config.toml"
    path.parent.mkdir(parents=True)
    path.write_text(
        'robot = "paper"\ndevice = "mock:noisy"\n[eval]\njudge = "operator"\n'
        'track = "paper-train"\nlog-dir = "/data/runs"\n'
    )
    with pytest.raises(SystemExit):
        main(["eval", "--help"])
    text = " ".join(capsys.readouterr().out.split())  # argparse wraps the lines
    where = "from ~/.config/hil/config.toml"
    assert f"(default: paper, {where}; docs/model.md)" in text
    assert f"(default: mock:noisy, {where})" in text
    assert f"(default: paper-train, {where})" in text
    assert f"Default: operator, {where}; see docs/episode.md" in text
    assert f"(default: /data/runs, {where}; made if missing)" in text
    assert "(default: sim)" not in text and "(default: paper-complex)" not in text


def test_relative_paths_are_read_from_the_config_files_folder(lab, tmp_path, capsys):
    path = lab('robot = "lab-robot.toml"\nlog-dir = "lab-runs"\n')
    (path.parent / "lab-robot.toml").write_bytes(builtin_profile_path("paper").read_bytes())
    args = parse("eval")
    assert args.robot == str(path.parent / "lab-robot.toml")
    assert args.log_dir == str(path.parent / "lab-runs")
    assert main(["eval", "--tries", "1", "--track", "paper-train", "--json"]) == 0
    capsys.readouterr()
    [log] = (path.parent / "lab-runs").glob("*-eval-pd-paper-train.mcap")
    assert not Path("runs").exists()
    assert (
        main(["eval", "--tries", "1", "--track", "paper-train", "--log-dir", "mine", "--json"]) == 0
    )  # the command line wins
    assert len(list(Path("mine").glob("*.mcap"))) == 1


@pytest.mark.parametrize(
    "text, expected",
    [
        (
            '[eval]\njudge = "nobody"\n',
            "[eval] judge: expected one of truth, markers, operator, got 'nobody'",
        ),
        ('device = "usb:1"\n', "device: unknown device 'usb:1' (expected sim, serial:PORT[@BAUD],"),
        (
            'track = "our-lab.toml"\n',
            "track: expected a built-in track (paper-complex, paper-train)"
            " or a track file, got 'our-lab.toml' (no file ",
        ),
        ("judge = 3\n", "judge: expected a non-empty string, got 3"),
        (
            '[eval]\ntries = "5"\n',
            "[eval] tries: unknown key, expected one of device, robot, track, log-dir, judge",
        ),
        ('trakc = "paper-train"\n', "trakc: unknown key, expected one of"),
        (
            '[evaluate]\ntrack = "paper-train"\n',
            "[evaluate]: unknown table, expected a command (eval,",
        ),
        ('[tune]\ndevice = "sim"\n', "[tune] device: hil tune has no --device"),
        (
            '[check-robot]\ndevice = "emulator"\n',
            "[check-robot] device: hil check-robot's --device is required on the command line",
        ),
        ("device = sim\n", "not valid TOML"),
    ],
)
def test_a_bad_file_is_refused_in_one_line_naming_file_key_and_expected(
    lab, capsys, text, expected
):
    path = lab(text)
    err = refused(capsys, "eval")
    assert err.startswith(f"hil: error: {path}: ")
    assert expected in err, err
    refused(capsys, "tracks")  # whatever the command: the file is bad


def test_hil_config_points_elsewhere_and_must_exist(tmp_path, monkeypatch, capsys):
    elsewhere = tmp_path / "lab.toml"
    elsewhere.write_text('track = "paper-train"\n')
    monkeypatch.setenv("HIL_CONFIG", str(elsewhere))
    assert parse("eval").track == "paper-train"
    monkeypatch.setenv("HIL_CONFIG", str(tmp_path / "missing.toml"))
    err = refused(capsys, "eval")
    assert f"{tmp_path / 'missing.toml'}: no such hil config file" in err
    assert os.environ["HIL_CONFIG"]  # (the env var was honoured)


@pytest.mark.parametrize("text", ["device = sim\n", '[eval]\njudge = "nobody"\n'])
@pytest.mark.parametrize(
    "argv, shows",
    [
        (["--version"], "hil "),
        (["--help"], "usage: hil"),
        (["-h"], "usage: hil"),
        (["eval", "--help"], "usage: hil eval"),
        (["tracks", "-h"], "usage: hil tracks"),
    ],
)
def test_a_bad_file_does_not_stop_help_or_version_it_warns(lab, capsys, text, argv, shows):
    path = lab(text)
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    out, err = capsys.readouterr()
    assert exit_info.value.code == 0 and out.startswith(shows)
    assert err.count("\n") == 1 and err.startswith(f"hil: warning: {path}: "), err
    assert err.endswith(
        "; the file is ignored for --help and --version, and other commands refuse it\n"
    )
    assert "defaults from" not in out  # the help does not claim the file's defaults
    refused(capsys, "eval", "--tries", "1")  # a command that runs still refuses the file


def test_the_installed_command_prints_its_version_past_a_broken_hil_config(tmp_path):
    broken = tmp_path / "lab.toml"
    broken.write_text("device = [\n")
    env = {**os.environ, "HIL_CONFIG": str(broken)}
    done = subprocess.run(
        [sys.executable, "-m", "hil", "--version"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0 and done.stdout.startswith("hil "), done.stderr
    assert done.stderr.startswith(f"hil: warning: {broken}: ") and "not valid TOML" in done.stderr
    done = subprocess.run(
        [sys.executable, "-m", "hil", "tracks"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2 and done.stderr.startswith(f"hil: error: {broken}: ")


def test_only_exact_help_and_version_words_before_a_double_dash_count():
    from hil.cli import asks_about_hil

    assert asks_about_hil(["eval", "--device", "sim", "-h"])
    assert not asks_about_hil(["eval", "--", "--help"]) and not asks_about_hil(["eval", "--hel"])
