import json

import numpy as np
import pytest

from devices.world.tracks import resolve_track
from hil.cli import main
from hil.reproduce.report import chart, fig6_csv, markdown, ranking, summarise
from hil.reproduce.run import LEARNER_ORDER, PAPER_TABLE_II, reproduce


@pytest.fixture(scope="module")
def small(profile_module):
    return reproduce(
        profile_module,
        resolve_track("paper-train"),
        resolve_track("paper-train"),
        seeds=[0, 1],
        episodes=120,
        tries=2,
    )


@pytest.fixture(scope="module")
def profile_module():
    from devices.world.profiles import default_profile

    return default_profile()


def test_every_controller_trained_or_driven_and_evaluated(small):
    names = [r.name for r in small.runs]
    for label in LEARNER_ORDER:
        assert names.count(label) == 2
    assert names.count("p") == 1 and names.count("pd") == 1
    for run in small.runs:
        assert len(run.curve) == 120 and len(run.tries) == 2
        assert run.best_of_five == max(t.score for t in run.tries)


def test_summary_numbers_follow_from_the_runs(small):
    s = summarise(small)
    eps = [r for r in small.runs if r.name == "eps-miso"]
    assert s["fig6"]["eps-miso"]["last100_mean"] == pytest.approx(
        np.mean([r.curve[-100:].mean() for r in eps])
    )
    t = s["table2"]["sa-mimo"]
    assert t["paper"] == 318.26 and t["tries"] == 4
    best = [r.best_of_five for r in small.runs if r.name == "sa-mimo"]
    assert t["best_of_five_mean"] == pytest.approx(np.mean(best))
    assert set(s["ranking"]["ours"]) == set(PAPER_TABLE_II)
    assert s["table2"]["eps-miso-5"]["paper"] == PAPER_TABLE_II["eps-miso"]


def test_report_holds_fig6_and_table2(small):
    s = summarise(small)
    text = markdown(small, s)
    assert "## Fig. 6" in text and "## Table II" in text
    for paper_score in ("317.72", "314.36", "314.53", "318.26"):
        assert paper_score in text
    lines = fig6_csv(small).splitlines()
    assert lines[0] == "episode,controller,runs,mean,std,min,max"
    assert len(lines) == 1 + 120 * 7


def test_chart_places_series_by_value(small):
    art = chart(small, width=10, height=5, names=("p",))
    rows = art.splitlines()
    assert len(rows) == 5 + 3
    assert all(len(r.split("|", 1)[1]) == 10 for r in rows[:5])


def test_ranking_marks_ties():
    assert ranking({"a": 1.0, "b": 3.0, "c": 2.999}) == "b = c > a"


def test_reproduce_command_writes_report_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "rep"
    argv = [
        "reproduce",
        "--seeds",
        "1",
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
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert (out / "report.md").exists() and (out / "fig6.csv").exists()
    assert json.loads((out / "results.json").read_text())["table2"] == doc["table2"]
    assert len(list((out / "agents").glob("*.npz"))) == len(LEARNER_ORDER)
    assert main(argv) == 2
    assert "exists; pass --force" in capsys.readouterr().err
