"""Names from input data in file names (issue 28): a track named with a NUL
or 5,000 characters long gives a default log name that the OS takes, and
the log's metadata keeps the name whole."""

import json
from pathlib import Path

import pytest
from cli_output import error_lines
from mcap.reader import make_reader

from hil.cli import main
from hil.run_log import NAME_PART_CHARS, name_part

TRACKS = Path(__file__).parent / "tracks"


def test_name_part_keeps_safe_characters_and_cuts_the_rest():
    assert name_part("paper-train_2.v+1") == "paper-train_2.v+1"
    assert name_part("a\0b/c:d e\nf") == "a_b_c_d_e_f"
    assert name_part("kurs-größe") == "kurs-gr__e"  # one '_' a character
    assert name_part("x" * 5000) == "x" * NAME_PART_CHARS
    assert name_part("") == "_"


def _track_named(tmp_path, name: str):
    """tests/tracks/rectangle-10cm.toml under another name (a TOML string
    escape, so any character can be given)."""
    text = (TRACKS / "rectangle-10cm.toml").read_text()
    text = text.replace('name = "rectangle-10cm"', f"name = {json.dumps(name)}", 1)
    path = tmp_path / "named.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "name",
    ["rect\u0000angle", "r" * 5000, "../../etc/passwd", "a\nb"],
    ids=["nul", "5000-chars", "slashes", "newline"],
)
def test_a_hostile_track_name_gives_a_safe_log_name_and_stays_in_the_metadata(
    tmp_path, capsys, name
):
    track = _track_named(tmp_path, name)
    logs = tmp_path / "logs"
    code = main(["eval", "--track", str(track), "--tries", "1", "--log-dir", str(logs)])
    err = capsys.readouterr().err
    assert code == 0, err
    [log] = list(logs.iterdir())
    assert log.name.endswith(f"-eval-{name_part('pd-' + name)}.mcap")
    assert len(log.name.encode()) < 255
    with log.open("rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert meta["track"]["name"] == name
    assert "Traceback" not in err and f"log: {log}" in err


@pytest.mark.parametrize(
    "spec, cause",
    [
        ("a\0b.toml", "not a file name (it holds a NUL character)"),
        ("t" * 5000 + ".toml", "cannot read the track file: File name too long"),
        ("a\nb", "unknown track 'a\\nb': expected a built-in name"),
    ],
    ids=["nul", "5000-chars", "newline"],
)
def test_a_hostile_track_argument_is_one_line(capsys, spec, cause):
    assert main(["eval", "--track", spec, "--no-log"]) == 2
    [line] = error_lines(capsys.readouterr().err)
    assert line.startswith("hil eval: error: ") and cause in line and len(line) < 600
