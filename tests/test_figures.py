"""The figures of `hil reproduce` and `hil train` (hil/plots.py, hil/reproduce/figures.py): the data
each Figure plots, checked on hand-made curves before saving, and the files
read back as PNG (matplotlib's reader) and SVG (an XML parser)."""

import json
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from matplotlib.image import imread

from hil import plots
from hil.cli import main
from hil.reproduce import figures
from hil.reproduce.run import ControllerRun, Reproduction

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _line(fig, gid: str, ax: int = 0):
    [line] = [ln for ln in fig.axes[ax].get_lines() if ln.get_gid() == gid]
    return line


def _band(fig, gid: str, ax: int = 0) -> np.ndarray:
    [band] = [c for c in fig.axes[ax].collections if c.get_gid() == gid]
    return band.get_paths()[0].vertices


def assert_png_and_svg(stem, width_px: int, height_px: int) -> None:
    png, svg = stem.with_suffix(".png"), stem.with_suffix(".svg")
    assert png.read_bytes()[:8] == PNG_SIGNATURE
    image = imread(png)
    assert image.shape[:2] == (height_px, width_px)
    root = ET.parse(svg).getroot()
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    assert "Date" not in svg.read_text()  # no timestamp: same data, same bytes


def test_moving_average_by_hand():
    # windows of 2: [0], [0, 10], [10, 20], [20, 30]
    assert plots.moving_average([0, 10, 20, 30], 2).tolist() == [0, 5, 15, 25]
    assert plots.moving_average([4, 8], 100).tolist() == [4, 6]
    with pytest.raises(ValueError):
        plots.moving_average([1.0], 0)


def test_learning_curve_plots_every_score_and_its_trailing_mean(tmp_path):
    scores = [1.0, 3.0, 5.0, 7.0, 9.0]
    fig = plots.learning_curve(scores, "hand-made", window=3)
    score = _line(fig, "score")
    assert score.get_xdata().tolist() == [1, 2, 3, 4, 5]
    assert score.get_ydata().tolist() == scores
    # (1), (1+3)/2, (1+3+5)/3, (3+5+7)/3, (5+7+9)/3
    assert _line(fig, "mean").get_ydata().tolist() == [1, 2, 3, 5, 7]
    assert fig.axes[0].get_title() == "hand-made"
    written = plots.save(fig, tmp_path / "curve.npz")
    assert written == [tmp_path / "curve.png", tmp_path / "curve.svg"]
    assert_png_and_svg(tmp_path / "curve", 800, 400)
    # the same figure saved twice gives the same SVG bytes
    first = (tmp_path / "curve.svg").read_bytes()
    plots.save(fig, tmp_path / "curve")
    assert (tmp_path / "curve.svg").read_bytes() == first


def _reproduction() -> Reproduction:
    """Three seeds of each learner over 4 episodes, and one run of P and PD."""
    runs = []
    for name in ("eps-miso", "sa-miso", "sa-mimo"):
        for seed, offset in enumerate((0.0, 1.0, 5.0)):
            curve = np.array([10.0, 20.0, 30.0, 40.0]) + offset
            runs.append(ControllerRun(name, seed, curve, np.ones(4, bool), np.zeros(4)))
    for name, value in (("p", 50.0), ("pd", 60.0)):
        runs.append(ControllerRun(name, None, np.full(4, value), np.ones(4, bool), np.zeros(4)))
    return Reproduction([0, 1, 2], 4, runs, {}, {"train_track": "paper-train", "robot": "paper"})


def test_fig6_plots_the_median_and_the_interquartile_band_and_the_last_episodes():
    fig = figures.fig6(_reproduction(), last=2)
    whole, tail = fig.axes
    # offsets 0, 1, 5: the median adds 1; numpy's percentiles 25 and 75 add 0.5 and 3
    median = _line(fig, "median-sa-mimo")
    assert median.get_xdata().tolist() == [1, 2, 3, 4]
    assert median.get_ydata().tolist() == [11, 21, 31, 41]
    band = _band(fig, "band-sa-mimo")
    assert {10.5, 20.5, 30.5, 40.5, 13, 23, 33, 43} <= set(band[:, 1].round(6).tolist())
    # panel (b): the last 2 episodes only
    tail_median = _line(fig, "median-eps-miso", ax=1)
    assert tail_median.get_xdata().tolist() == [3, 4]
    assert tail_median.get_ydata().tolist() == [31, 41]
    assert set(_band(fig, "band-eps-miso", ax=1)[:, 0].tolist()) == {3, 4}
    # P and PD: one run each, a line and no band
    assert _line(fig, "median-pd").get_ydata().tolist() == [60] * 4
    assert not [c for c in whole.collections if c.get_gid() == "band-p"]
    assert "(b) the last 2" in tail.get_title() and tail.get_ylabel()


def _summary() -> dict:
    def row(mean, paper, low, high, label):
        return {
            "best_of_five_mean": mean,
            "best_of_five_min": low,
            "best_of_five_max": high,
            "paper": paper,
            "label": label,
            "tries_complete": 5,
            "tries": 5,
        }

    return {
        "settings": {"tries": 5, "eval_track": "paper-complex", "robot": "paper"},
        "table2": {
            "p": row(319.6, 317.72, 319.6, 319.6, "P controlled"),
            "sa-mimo": row(290.0, 318.26, 90.0, 319.7, "SA double"),
            "pd": row(12.0, None, 10.0, 14.0, "PD (not in the paper)"),
        },
    }


def test_table2_puts_ours_beside_the_papers_numbers(tmp_path):
    fig = figures.table2(_summary())
    ax = fig.axes[0]
    ours = [c for c in ax.containers if c.get_label() == "ours: mean over seeds (min-max)"][0]
    paper = [c for c in ax.containers if c.get_label() == "paper, Table II"][0]
    assert [b.get_width() for b in ours] == [319.6, 290.0, 12.0]
    assert [b.get_width() for b in paper] == [317.72, 318.26]  # PD is not in the paper
    assert [t.get_text() for t in ax.get_yticklabels()] == [
        "P controlled",
        "SA double",
        "PD (not in the paper)",
    ]
    texts = [t.get_text() for t in ax.texts]
    assert "290.00  (5/5 complete)" in texts and "318.26" in texts
    plots.save(fig, tmp_path / "table2")
    assert_png_and_svg(tmp_path / "table2", 1200, int(100 * (0.55 * 3 + 1.8)))


def test_table2_near_the_top_shows_the_differences_and_names_what_is_below_its_axis():
    near = figures.table2(_summary()).axes[1]
    # the best number is 319.6; the axis runs from 10 below it to 1 above
    assert near.get_xlim() == pytest.approx((309.6, 320.6))
    assert "309.60 to 320.60" in near.get_xlabel()
    ours = [line for line in near.lines if line.get_gid() == "ours-near"][0]
    assert ours.get_xdata().tolist() == [319.6]  # 290 and 12 are below the axis...
    arrows = [line for line in near.lines if line.get_marker() == "<" and line.get_xdata().size]
    assert [a.get_xdata().tolist() for a in arrows] == [[309.6, 309.6]]
    assert {"290.00", "12.00"} <= {t.get_text() for t in near.texts}  # ...and said
    paper = [line for line in near.lines if line.get_gid() == "paper-near"][0]
    assert paper.get_xdata().tolist() == [317.72, 318.26]


def test_hil_train_draws_its_curve_beside_the_csv_and_no_figure_skips_it(tmp_path, capsys):
    out = tmp_path / "agent.npz"
    argv = ["train", "--controller", "sa-miso", "--episodes", "40", "--no-log", "--out", str(out)]
    assert main(argv + ["--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["agents"][0]["figures"] == [str(tmp_path / "agent.png"), str(tmp_path / "agent.svg")]
    assert_png_and_svg(tmp_path / "agent", 800, 400)
    # a second run refuses to overwrite the figures as it refuses the agent
    (tmp_path / "agent.npz").unlink()
    (tmp_path / "agent.csv").unlink()
    assert main(argv) == 2
    assert "agent.png exists; pass --force" in capsys.readouterr().err
    other = tmp_path / "other.npz"
    assert (
        main(
            [
                "train",
                "--controller",
                "sa-miso",
                "--episodes",
                "40",
                "--no-log",
                "--out",
                str(other),
                "--no-figure",
            ]
        )
        == 0
    )
    assert other.exists() and not other.with_suffix(".png").exists()


def test_hil_reproduce_writes_fig6_and_table2_beside_report_md(tmp_path, capsys):
    out = tmp_path / "rep"
    assert (
        main(
            [
                "reproduce",
                "--seeds",
                "2",
                "--episodes",
                "30",
                "--tries",
                "1",
                "--out",
                str(out),
                "--json",
                "--eval-track",
                "paper-train",
            ]
        )
        == 0
    )
    doc = json.loads(capsys.readouterr().out)
    assert doc["figures"] == [
        str(out / f) for f in ("fig6.png", "fig6.svg", "table2.png", "table2.svg")
    ]
    assert_png_and_svg(out / "fig6", 1000, 420)
    assert_png_and_svg(out / "table2", 1200, int(100 * (0.55 * 7 + 1.8)))
    report = (out / "report.md").read_text()
    assert "](fig6.png)" in report and "](table2.png)" in report


def test_hil_train_on_a_device_draws_its_curve_too(tmp_path, capsys):
    out = tmp_path / "robot.npz"
    assert (
        main(
            [
                "train",
                "--controller",
                "sa-miso",
                "--device",
                "sim",
                "--episodes",
                "3",
                "--no-log",
                "--out",
                str(out),
                "--json",
            ]
        )
        == 0
    )
    doc = json.loads(capsys.readouterr().out)
    assert doc["figures"] == [str(tmp_path / "robot.png"), str(tmp_path / "robot.svg")]
    assert_png_and_svg(tmp_path / "robot", 800, 400)


def test_a_command_that_draws_nothing_does_not_import_matplotlib():
    code = (
        "import sys; from hil.cli import main; main(['tracks', '--json']);"
        " print('matplotlib' in sys.modules, file=sys.stderr)"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300
    )
    assert done.stderr.strip().splitlines()[-1] == "False"
