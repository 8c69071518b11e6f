"""hil sweep: the spec's validation and expansion, the independence of a
trainer's agents from their batch, the table's sameness for any workers and
batch sizes, --resume, the report's figures and --json."""

from __future__ import annotations

import csv
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from devices.world.config import ConfigError
from devices.world.profiles import default_profile
from devices.world.tracks import resolve_track
from hil.cli import main
from hil.errors import UsageError
from hil.learning.encoding import StateEncoder
from hil.learning.learners import LEARNERS, learner
from hil.learning.trainer import BatchTrainer
from hil.sweep import engines as sweep_engines
from hil.sweep.engines import run_sweep
from hil.sweep.report import bootstrap_ci, write_report
from hil.sweep.spec import load_spec, points

# 2 learners x 2 values x 2 seeds, few episodes: the tiny sweep of the tests
TINY = """
seeds = [0, 1]
episodes = 15
tries = 2
train_tracks = ["paper-train"]
eval_tracks = ["paper-train"]

[[learner]]
name = "eps-miso"
epsilon = [0.05, 0.3]

[[learner]]
name = "sa-mimo"
beta = [0.02, 0.2]
"""


@pytest.fixture
def tiny(write):
    return load_spec(write("tiny.toml", TINY))


def _error(write, text: str) -> str:
    with pytest.raises(ConfigError) as info:
        load_spec(write("bad.toml", text))
    message = str(info.value)
    assert "\n" not in message and message.startswith(str(Path("bad.toml").resolve().parent))
    return message


# ---- the spec ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, expected",
    [
        (
            "seeds = 2\n[[learner]]\nname = 'q-miso'\n",
            "field 'learner[0].name': expected one of 'eps-miso', 'sa-miso', 'sa-mimo', 'p', 'pd', got 'q-miso'",
        ),
        (
            "seeds = 2\n[[learner]]\nname = 'eps-miso'\nepsilon = [0.1, 1.5]\n",
            "field 'learner[0].epsilon': expected a number >= 0 and <= 1, got 1.5",
        ),
        (
            "seeds = 2\n[[learner]]\nname = 'eps-miso'\nbeta = [0.1]\n",
            "unknown field 'learner[0].beta'",
        ),
        (
            "[[learner]]\nname = 'p'\n",
            "field 'seeds': expected a count (seeds 0..N-1) or a list of seeds (field is missing)",
        ),
        ("seeds = [1, 1]\n[[learner]]\nname = 'p'\n", "field 'seeds': expected distinct seeds"),
        (
            "seeds = 2\n[[learner]]\nname = 'sa-miso'\nbeta = {low = 0.01, high = 0.1}\n",
            "field 'learner[0].beta.count': expected an integer (field is missing)",
        ),
        (
            "seeds = 2\n[[learner]]\nname = 'sa-miso'\nsearch = 'random'\nbeta = {low = 0.2, high = 0.1}\n",
            "field 'learner[0].beta.high': expected at least low (0.2), got 0.1",
        ),
        (
            "seeds = 2\n[[learner]]\nname = 'sa-miso'\nsearch = 'random'\nbeta = [0.1]\n",
            "field 'learner[0].samples': expected an integer (field is missing)",
        ),
        (
            "seeds = 2\n[[learner]]\nname = 'sa-mimo'\nbuckets = [11.5]\n",
            "field 'learner[0].buckets': expected an integer, a list of them, or a range table, got 11.5",
        ),
        (
            "seeds = 2\nepisodes = 0\n[[learner]]\nname = 'p'\n",
            "field 'episodes': expected an integer >= 1 and <= 1e+06, got 0",
        ),
        ("seeds = 2\nlearner = []\n", "field 'learner': expected one or more [[learner]] tables"),
        ("seeds = 2\n[[learner]]\nname = 'p'\ntrack = 'x'\n", "unknown field 'learner[0].track'"),
        ("seeds = 2\n[[learner]\n", "not valid TOML"),
    ],
)
def test_a_bad_spec_is_one_line_naming_file_field_and_expectation(write, text, expected):
    assert expected in _error(write, text)


def test_a_bad_spec_exits_2_with_one_line(write, capsys):
    path = write("bad.toml", "seeds = 2\n[[learner]]\nname = 'eps-miso'\nepsilon = -1\n")
    assert main(["sweep", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith(
        f"hil sweep: error: {path}: field 'learner[0].epsilon': expected a number >= 0"
    )


def test_a_grid_is_the_product_of_lists_and_counted_ranges(write):
    spec = load_spec(
        write(
            "g.toml",
            "seeds = [3, 5]\n[[learner]]\nname = 'eps-miso'\n"
            "epsilon = [0.1, 0.2]\nq_init = {low = 0, high = 100, count = 3}\n"
            "buckets = {low = 5, high = 9, count = 3}\n",
        )
    )
    (ls,) = spec.learners
    assert len(ls.settings) == 2 * 3 * 3
    assert ls.settings[:4] == (
        {"epsilon": 0.1, "q_init": 0.0, "buckets": 5},
        {"epsilon": 0.1, "q_init": 0.0, "buckets": 7},
        {"epsilon": 0.1, "q_init": 0.0, "buckets": 9},
        {"epsilon": 0.1, "q_init": 50.0, "buckets": 5},
    )
    pts = points(spec)
    assert len(pts) == 36 and [p.index for p in pts] == list(range(36))
    assert [p.seed for p in pts[:4]] == [3, 5, 3, 5]  # seeds vary fastest
    assert pts[0].settings == pts[1].settings != pts[2].settings


def test_random_search_draws_reproducibly_inside_the_ranges(write):
    text = (
        "seeds = 1\n[[learner]]\nname = 'sa-miso'\nsearch = 'random'\nsamples = 50\nseed = 7\n"
        "beta = {low = 0.001, high = 1.0, log = true}\nbuckets = [7, 11]\n"
        "gamma = {low = 0.9, high = 0.99}\n"
    )
    a, b = load_spec(write("r.toml", text)), load_spec(write("r2.toml", text))
    assert a.learners == b.learners
    s = a.learners[0].settings
    assert len(s) == 50 and all(0.001 <= x["beta"] <= 1.0 and 0.9 <= x["gamma"] <= 0.99 for x in s)
    assert {x["buckets"] for x in s} == {7, 11}
    # log-uniform: about half the draws below the geometric middle, 0.0316
    assert 15 <= sum(x["beta"] < 10**-1.5 for x in s) <= 35
    other = load_spec(write("r3.toml", text.replace("seed = 7", "seed = 8"))).learners[0].settings
    assert other != s


def test_a_point_names_its_file_by_its_settings_alone(write):
    one = load_spec(write("a.toml", "seeds = 2\n[[learner]]\nname = 'eps-miso'\nepsilon = [0.1]\n"))
    more = load_spec(
        write(
            "b.toml",
            "seeds = 3\n[[learner]]\nname = 'p'\n"
            "[[learner]]\nname = 'eps-miso'\nepsilon = [0.2, 0.1]\n",
        )
    )
    ids = {p.ident(one) for p in points(one)}
    assert len(ids) == 2 and ids < {p.ident(more) for p in points(more)}


def test_the_example_spec_is_valid():
    spec = load_spec(Path(__file__).parent.parent / "docs" / "examples" / "sweep-small.toml")
    assert [ls.name for ls in spec.learners] == ["eps-miso", "sa-mimo", "p"]
    assert len(points(spec)) == 10


# ---- the trainer: an agent's results do not depend on its batch-mates --------------------------


def test_an_agents_training_does_not_depend_on_the_batch_it_shares():
    profile, track = default_profile(), resolve_track("paper-train")
    enc = StateEncoder.for_profile(profile)
    a, b, c = (
        learner("eps-miso", epsilon=0.3),
        learner("sa-mimo"),
        learner("sa-miso", actions="miso5"),
    )

    def train(configs, seeds):
        t = BatchTrainer(profile, track, configs, seeds, 12, enc)
        t.run()
        return [(t.curve(i), t.agent(i, {}).q) for i in range(len(configs))]

    together = train([a, b, c], [0, 1, 2])
    alone = [train([a], [0])[0], train([b], [1])[0], train([c], [2])[0]]
    swapped = train([c, a], [2, 0])
    for (curve, q), (curve2, q2) in [
        *zip(together, alone),
        (together[0], swapped[1]),
        (together[2], swapped[0]),
    ]:
        assert np.array_equal(curve.score, curve2.score) and np.array_equal(
            curve.steps, curve2.steps
        )
        assert np.array_equal(q, q2)
    assert not np.array_equal(together[0][0].score, together[1][0].score)  # not all alike


# ---- the sweep -------------------------------------------------------------------------------


def _table(out: Path) -> tuple[bytes, bytes]:
    return (out / "table.csv").read_bytes(), (out / "table.json").read_bytes()


def test_the_table_is_the_same_for_any_workers_and_batch_size(tiny, tmp_path):
    one = run_sweep(tiny, tmp_path / "w1", workers=1)
    assert one.batches == 1 and one.computed == 8  # both learners share robot, track, buckets
    run_sweep(tiny, tmp_path / "w1b3", workers=1, batch_size=3)
    two = run_sweep(tiny, tmp_path / "w2b1", workers=2, batch_size=1)
    assert two.batches == 8
    assert _table(tmp_path / "w1") == _table(tmp_path / "w1b3") == _table(tmp_path / "w2b1")
    with open(tmp_path / "w1" / "table.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["index"]) for r in rows] == list(range(8))
    assert [(r["learner"], r["epsilon"], r["beta"], r["seed"]) for r in rows[:5]] == [
        ("eps-miso", "0.05", "", "0"),
        ("eps-miso", "0.05", "", "1"),
        ("eps-miso", "0.3", "", "0"),
        ("eps-miso", "0.3", "", "1"),
        ("sa-mimo", "", "0.02", "0"),
    ]
    # the JSON table is the CSV's rows; a point's row is its tries' summary
    table = json.loads((tmp_path / "w1" / "table.json").read_text())
    record = json.loads((tmp_path / "w1" / "points" / f"{table[0]['point']}.json").read_text())
    tries = record["eval"]["paper-train"]
    assert table[0]["best_score"] == max(tries["scores"]) == float(rows[0]["best_score"])
    complete = [e == "complete" for e in tries["ends"]]
    assert table[0]["completion_rate"] == sum(complete) / 2
    assert table[0]["episodes"] == 15 and table[0]["eval_seed"] == 0
    assert table[0]["q_init"] == LEARNERS["eps-miso"].q_init  # not swept: the learner's default


def test_resume_runs_only_the_missing_points_and_gives_the_same_table(tiny, tmp_path, monkeypatch):
    out = tmp_path / "run"
    run_sweep(tiny, out, workers=1)
    before = _table(out)
    files = sorted((out / "points").glob("*.json"))
    lost = {files[1].stem, files[6].stem, files[3].stem}  # as a sweep killed with these in progress
    for f in (files[1], files[6]):
        f.unlink()
    files[3].write_text('{"point": "cut off by a full disk')  # not a point: computed again
    ran = []
    real = sweep_engines.run_batch

    def spy(spec, worlds, batch, *args):
        ran.extend(p.ident(spec) for p in batch)
        return real(spec, worlds, batch, *args)

    monkeypatch.setattr(sweep_engines, "run_batch", spy)
    again = run_sweep(tiny, out, workers=1, resume=True)
    assert set(ran) == lost and (again.computed, again.reused) == (3, 5)
    assert _table(out) == before
    with pytest.raises(UsageError, match="already holds a sweep's points; pass --resume"):
        run_sweep(tiny, out, workers=1)


def test_the_command_writes_table_report_figures_and_json(write, tmp_path, capsys):
    spec = write("tiny.toml", TINY)
    out = tmp_path / "cli"
    assert (
        main(["sweep", str(spec), "--out", str(out), "--workers", "1", "--json", "--save-agents"])
        == 0
    )
    result = json.loads(capsys.readouterr().out)
    assert (result["points"], result["computed"], result["reused"], result["rows"]) == (8, 8, 0, 8)
    (ctx,) = result["results"]
    ranking = result["results"][ctx]["ranking"]
    assert {r["learner"] for r in ranking} == {"eps-miso", "sa-mimo"}
    assert all(r["ci_low"] <= r["mean"] <= r["ci_high"] and r["seeds"] == 2 for r in ranking)
    assert ranking[0]["mean"] >= ranking[1]["mean"]
    stems = ["score-vs-epsilon", "score-vs-beta", "ranking"]
    for stem in stems:
        png, svg = out / f"{stem}.png", out / f"{stem}.svg"
        assert str(png) in result["files"] and str(svg) in result["files"]
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        from matplotlib.image import imread

        assert imread(png).ndim == 3
        assert ET.parse(svg).getroot().tag == "{http://www.w3.org/2000/svg}svg"
    report = (out / "report.md").read_text()
    assert "95% percentile bootstrap" in report and "](ranking.png)" in report
    assert len(list((out / "agents").glob("*.npz"))) == 8
    from hil.learning.agent_file import load_agent

    agent = load_agent(next((out / "agents").glob("sa-mimo-*.npz")))
    assert agent.config.name == "sa-mimo" and agent.config.beta in (0.02, 0.2)
    # --resume with everything there: nothing to run, the same table
    before = _table(out)
    assert main(["sweep", str(spec), "--out", str(out), "--resume", "--json", "--no-figure"]) == 0
    assert json.loads(capsys.readouterr().out)["computed"] == 0
    assert _table(out) == before


def test_address_needs_the_ray_engine(write, capsys):
    assert main(["sweep", str(write("t.toml", TINY)), "--address", "auto"]) == 2
    assert "--address: only the ray engine joins a cluster" in capsys.readouterr().err


def test_a_bad_track_in_the_spec_fails_before_any_work(write, tmp_path):
    spec = load_spec(
        write("t.toml", TINY.replace('eval_tracks = ["paper-train"]', 'eval_tracks = ["nowhere"]'))
    )
    with pytest.raises(ConfigError, match="unknown track 'nowhere'"):
        run_sweep(spec, tmp_path / "x", workers=1)
    assert not (tmp_path / "x").exists()


# ---- the report's numbers ----------------------------------------------------------------------


def test_the_bootstrap_interval_by_hand():
    assert bootstrap_ci(np.array([4.0, 4.0, 4.0])) == (4.0, 4.0)
    assert bootstrap_ci(np.array([7.0])) == (7.0, 7.0)
    # two seeds, 0 and 10: a resample's mean is 0, 5 or 10 (1/4, 1/2, 1/4)
    assert bootstrap_ci(np.array([0.0, 10.0])) == (0.0, 10.0)
    lo, hi = bootstrap_ci(np.arange(20.0))
    assert 6.0 < lo < 9.5 and 9.5 < hi < 13.0  # about mean 9.5 -/+ 1.96 x 1.29


def test_the_best_setting_and_ranking(tmp_path):
    def row(i, learner, eps, seed, score, complete=1.0):
        return {
            "index": i,
            "point": f"p{i}",
            "learner": learner,
            "actions": "miso9",
            "epsilon": eps,
            "beta": None,
            "alpha": 0.01,
            "gamma": 0.99,
            "q_init": 50.0,
            "buckets": 11,
            "base": None,
            "kp": None,
            "kd": None,
            "seed": seed,
            "robot": "paper",
            "train_track": "t",
            "eval_track": "e",
            "tries": 5,
            "best_score": score,
            "completion_rate": complete,
        }

    rows = [
        row(0, "eps-miso", 0.1, 0, 100.0),
        row(1, "eps-miso", 0.1, 1, 200.0),
        row(2, "eps-miso", 0.2, 0, 160.0),
        row(3, "eps-miso", 0.2, 1, 160.0),
        row(4, "sa-miso", 0.1, 0, 300.0),
        row(5, "sa-miso", 0.1, 1, 100.0),
    ]
    rows[4]["epsilon"] = rows[5]["epsilon"] = None
    rows[4]["beta"] = rows[5]["beta"] = 0.05
    from hil.sweep.report import summary

    (ctx,) = summary(rows).values()
    first, second = ctx["ranking"]
    assert (first["learner"], first["mean"], first["settings"]["beta"]) == ("sa-miso", 200.0, 0.05)
    assert (second["learner"], second["mean"], second["settings"]["epsilon"]) == (
        "eps-miso",
        160.0,
        0.2,
    )
    assert (second["ci_low"], second["ci_high"]) == (160.0, 160.0)
    assert (first["ci_low"], first["ci_high"]) == (100.0, 300.0)
    report, drawn = write_report(tmp_path, rows, "hand.toml")
    assert "| 1 | sa-miso | 200.00 | 100.00 – 300.00 | 2 | 100% |" in report.read_text()
    assert [p.name for p in drawn] == [
        "score-vs-epsilon.png",
        "score-vs-epsilon.svg",
        "ranking.png",
        "ranking.svg",
    ]


def test_track_and_robot_files_are_found_beside_the_spec(tmp_path, monkeypatch):
    from devices.world.config import builtin_file
    from hil.sweep.run import Worlds

    folder = tmp_path / "lab"
    folder.mkdir()
    (folder / "mine.toml").write_text(
        builtin_file("world/tracks/builtin", "paper-train", "track")
        .read_text()
        .replace('name = "paper-train"', 'name = "mine"')
    )
    (folder / "s.toml").write_text(
        "seeds = 1\ntrain_tracks = ['mine.toml']\n"
        "eval_tracks = ['paper-complex', 'mine.toml']\n"
        "[[learner]]\nname = 'p'\n"
    )
    monkeypatch.chdir(tmp_path)  # not the spec's folder
    spec = load_spec("lab/s.toml")
    worlds = Worlds.of(spec)
    assert spec.train_tracks == (str(Path("lab") / "mine.toml"),)
    assert worlds.tracks[spec.train_tracks[0]].segments == resolve_track("paper-train").segments


def test_eval_seed_gives_every_point_the_same_tries(write):
    own = load_spec(write("a.toml", "seeds = 2\n[[learner]]\nname = 'p'\n"))
    fixed = load_spec(write("b.toml", "seeds = 2\neval_seed = 9\n[[learner]]\nname = 'p'\n"))
    assert [p.key(own)["eval_seed"] for p in points(own)] == [0, 1]
    assert [p.key(fixed)["eval_seed"] for p in points(fixed)] == [9, 9]
    assert "field 'eval_seed': expected an integer >= 0, got -1" in _error(
        write, "seeds = 2\neval_seed = -1\n[[learner]]\nname = 'p'\n"
    )


def _bimodal_settings() -> dict:
    """Two settings of one learner whose seeds either lap (about 319) or fail
    (about 20): a standard deviation's bar would pass the largest score."""
    from hil.sweep.report import TUNABLE, Setting

    params = [{k: None for k in TUNABLE} | {"beta": b} for b in (0.01, 0.05)]
    scores = [np.array([319.6, 319.5, 20.0, 319.7]), np.array([319.6, 319.6, 319.7, 319.65])]
    return {
        "paper-real: paper-train -> paper-complex": [
            Setting("sa-mimo", p, s, 0.75, i) for i, (p, s) in enumerate(zip(params, scores))
        ]
    }


def test_score_figures_bars_are_intervals_of_the_mean_inside_the_scores_range():
    from hil.sweep.report import score_vs

    by_context = _bimodal_settings()
    ax = score_vs("beta", by_context).axes[0]
    caps = [line for line in ax.lines if line.get_marker() == "_"]
    tops = max(float(np.max(c.get_ydata())) for c in caps)
    bottoms = min(float(np.min(c.get_ydata())) for c in caps)
    scores = np.concatenate([s.scores for s in by_context[next(iter(by_context))]])
    assert scores.min() <= bottoms and tops <= scores.max()  # mean +- sd would reach 468
    assert "CI" in ax.get_ylabel()


def test_the_ranking_figure_says_how_many_points_its_axis_spans():
    from hil.sweep.report import ranking_figure

    ax = ranking_figure(_bimodal_settings()).axes[0]
    low, high = ax.get_xlim()
    assert f"the axis spans {high - low:.3g} points" in ax.get_xlabel()
