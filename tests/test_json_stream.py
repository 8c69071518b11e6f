"""hil.offline.json_stream: a document written field by field, its long lists item by
item; and `hil replay --json` on a training log, which lists every episode
logged without frames through it."""

import io
import json
import math

import numpy as np
from test_log_streaming import train_log

from hil.cli import main
from hil.offline.json_stream import Streamed, write_document


def written(fields) -> str:
    out = io.StringIO()
    write_document(fields, out)
    return out.getvalue()


def test_the_document_is_the_fields_in_order_with_the_streamed_lists_as_lists():
    items = ({"episode": k, "score": k / 3} for k in range(5))
    text = written(
        [
            ("log", "a.mcap"),
            ("metadata", {"run": {"seed": 1}, "tags": [1, 2]}),
            ("episodes", Streamed(items)),
            ("empty", Streamed(iter(()))),
            ("all_match", True),
        ]
    )
    doc = json.loads(text)
    assert list(doc) == ["log", "metadata", "episodes", "empty", "all_match"]
    assert doc["episodes"] == [{"episode": k, "score": k / 3} for k in range(5)]
    assert doc["empty"] == [] and doc["metadata"] == {"run": {"seed": 1}, "tags": [1, 2]}
    # each streamed item is one line; the other fields keep their indented layout
    lines = text.splitlines()
    assert sum(line.startswith('    {"episode"') for line in lines) == 5
    assert '  "metadata": {' in lines


def test_it_writes_what_json_dumps_writes_for_the_same_values():
    values = {
        "nan": math.nan,
        "text": "vitesse \u00e9lev\u00e9e",
        "nested": [[1.5, None]],
        "big": 1e16,
    }
    fields = [(k, v) for k, v in values.items()] + [("list", Streamed([values]))]
    doc = json.loads(written(fields))
    reference = json.loads(json.dumps({**values, "list": [values]}, indent=2))
    assert math.isnan(doc.pop("nan")) and math.isnan(reference.pop("nan"))
    assert math.isnan(doc["list"][0].pop("nan")) and math.isnan(reference["list"][0].pop("nan"))
    assert doc == reference


def test_an_empty_document():
    assert json.loads(written([])) == {}


def test_replay_json_lists_every_episode_logged_without_frames(tmp_path, capsys):
    log = train_log(tmp_path, 60, frames="every:20")
    capsys.readouterr()
    assert main(["replay", str(log), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    with_frames = {d["episode"] for d in doc["episodes"]}
    without = [e["episode"] for e in doc["episodes_without_frames"]]
    # every training episode once: the sampled ones (and the best, run again)
    # with their frames, all the others as end events
    assert not with_frames & set(without)
    assert sorted(with_frames | set(without)) == list(range(1, 61))
    assert len(without) == len(set(without))
    assert (
        doc["all_match"] is True
        and np.isfinite([e["score"] for e in doc["episodes_without_frames"]]).all()
    )
