"""Nesting and size in input files (issue 28): a TOML array or table nested
5,000 deep in a track, a robot profile, a sweep spec or the config file is
one line naming the file, not a RecursionError; a sweep grid too big is
refused from its axes' lengths before a setting is made."""

import tracemalloc
from pathlib import Path

import pytest
from cli_output import error_lines

from devices.world.config import MAX_TOML_BYTES, ConfigError, read_toml
from hil.cli import main
from hil.sweep.spec import MAX_POINTS, load_spec

TRACKS = Path(__file__).parent / "tracks"
DEEP_ARRAY = "[" * 5000 + "]" * 5000
DEEP_TABLE = "{a = " * 5000 + "1" + "}" * 5000


def _file(tmp_path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _deep_line(path: Path) -> str:
    return f"{path}: arrays or tables nested too deeply to read"


@pytest.mark.parametrize("deep", [DEEP_ARRAY, DEEP_TABLE], ids=["array", "inline-table"])
@pytest.mark.parametrize(
    "what, argv",
    [
        ("track", lambda p: ["eval", "--track", str(p), "--no-log"]),
        ("robot profile", lambda p: ["eval", "--robot", str(p), "--no-log"]),
        ("sweep spec", lambda p: ["sweep", str(p)]),
    ],
    ids=["track", "profile", "sweep"],
)
def test_a_deeply_nested_input_file_is_one_line_naming_it(tmp_path, capsys, deep, what, argv):
    path = _file(tmp_path, "deep.toml", f'name = "x"\nwhat = {deep}\n')
    assert main(argv(path)) == 2
    [line] = error_lines(capsys.readouterr().err)
    assert line.endswith(f"{_deep_line(path)} (no {what} needs more than a few levels)")


def test_a_deeply_nested_config_file_is_one_line_naming_it(tmp_path, capsys, monkeypatch):
    path = _file(tmp_path, "config.toml", f"device = {DEEP_ARRAY}\n")
    monkeypatch.setenv("HIL_CONFIG", str(path))
    assert main(["eval", "--no-log"]) == 2
    assert error_lines(capsys.readouterr().err) == [
        f"hil: error: {_deep_line(path)} (no hil config needs more than a few levels)"
    ]


def test_a_nesting_the_parser_takes_is_shown_short_where_it_is_wrong(tmp_path):
    # 200 deep parses; the field's message quotes the value cut to one short line
    path = _file(
        tmp_path, "t.toml", "seeds = " + "[" * 200 + "1" + "]" * 200 + "\n[[learner]]\nname = 'p'\n"
    )
    with pytest.raises(ConfigError) as caught:
        load_spec(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: field 'seeds': expected a count or a list")
    assert message.endswith("[[[[...") and len(message) < len(str(path)) + 250


def test_a_megabyte_string_in_a_number_field_is_quoted_short(tmp_path, capsys):
    text = (
        (TRACKS / "rectangle-10cm.toml")
        .read_text()
        .replace("length_m = 1.0", f'length_m = "{"9" * 1_000_000}"', 1)
    )
    path = _file(tmp_path, "long.toml", text)
    assert main(["eval", "--track", str(path), "--no-log"]) == 2
    [line] = error_lines(capsys.readouterr().err)
    assert "expected" in line and line.endswith("...") and len(line) < 400


def test_an_endless_file_is_read_only_up_to_the_limit():
    with pytest.raises(
        ConfigError, match=f"/dev/zero: larger than {MAX_TOML_BYTES >> 20} MiB; no track is"
    ):
        read_toml(Path("/dev/zero"), "track")


def test_a_grid_too_big_is_refused_from_its_axes_before_anything_is_built(tmp_path):
    # three axes of 10,000 values each (each within its limit): 10^12 settings,
    # which built whole took 4.5 GB in 60 s; refused with the axes' values only
    axes = "\n".join(
        f"{p} = {{low = 0.01, high = 0.99, count = 10000}}" for p in ("alpha", "gamma", "epsilon")
    )
    path = _file(tmp_path, "grid.toml", f"seeds = 1\n[[learner]]\nname = 'eps-miso'\n{axes}\n")
    tracemalloc.start()
    try:
        with pytest.raises(ConfigError) as caught:
            load_spec(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert str(caught.value) == (
        f"{path}: field 'learner[0].search': expected a grid of at most 100,000 settings (this"
        f' one has 10000 x 10000 x 10000 = 1,000,000,000,000); use search = "random"'
    )
    assert peak < 20 * 2**20


def test_points_past_the_limit_are_refused_as_the_learners_are_read(tmp_path):
    # 1,000 seeds x 2,000 settings = 2,000,000 points
    path = _file(
        tmp_path,
        "many.toml",
        "seeds = 1000\n[[learner]]\nname = 'eps-miso'\n"
        "alpha = {low = 0.01, high = 0.99, count = 2000}\n",
    )
    with pytest.raises(ConfigError) as caught:
        load_spec(path)
    assert str(caught.value) == (
        f"{path}: field 'learner': expected a sweep of at most {MAX_POINTS:,} points (settings x"
        f" robots x train_tracks x seeds); this one has 2,000,000 by learner[0]"
    )
