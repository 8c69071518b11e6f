"""Every course that obeys the Robotrace rules loads (issue 28, item 6): a
place where the marker sensors cannot tell markers apart is a warning at
load, kept in the track and its logs; the markers judge refuses the track,
naming the place; the truth judge drives it as if there were no warning."""

import re
from dataclasses import replace
from pathlib import Path

import pytest
from cli_output import error_lines
from mcap.reader import make_reader

from devices.world.profiles import default_profile
from devices.world.sim_device import SimDevice
from devices.world.tracks import load_track
from hil.cli import main
from hil.controllers.pd import make_pd
from hil.eval.tries import JudgeError, choose_judge, evaluate_on_device

LEGAL = Path(__file__).parent / "tracks" / "robotrace-s-bends.toml"


def test_a_legal_course_with_10cm_s_bends_loads_with_its_places_named():
    t = load_track(LEGAL)
    arcs = [s for s in t.segments if s.kind == "arc"]
    # the rules' tightest: 10 cm arcs, each of them under 70 degrees, curvature
    # changes at least 10 cm apart
    assert {s.radius_m for s in arcs} == {0.1} and all(abs(s.angle_rad) < 1.22 for s in arcs)
    assert min(s.length_m for s in t.segments) >= 0.1
    assert [w.split(":")[0] for w in t.marker_warnings] == [
        "segment[1]",
        "segment[3]",
        "segment[6]",
    ]
    for w, (a, b) in zip(t.marker_warnings, [(0, 1), (2, 3), (5, 6)]):
        assert re.fullmatch(
            rf"segment\[{b}\]: the corner marker between segment\[{a}\] and"
            rf" segment\[{b}\] and the corner marker between segment\[{b}\] and"
            rf" segment\[{b + 1}\] would be seen as one marker by the left marker"
            rf" sensor \(\d+ mm from the line\) on segment\[{b}\]: \d mm apart along"
            rf" its path, less than 10 mm",
            w,
        )


def test_eval_warns_at_load_and_records_the_warnings_in_the_log(tmp_path, capsys):
    assert main(["eval", "--track", str(LEGAL), "--tries", "1", "--log-dir", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert (
        f"hil: warning: {LEGAL}: the marker sensors cannot tell markers apart at segment[1]:" in err
    )
    assert "(and 2 more); judged by truth its scores hold, the markers judge refuses it\n" in err
    [log] = tmp_path.glob("*.mcap")
    with log.open("rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert meta["track"]["marker_warnings"].startswith('["segment[1]: the corner marker')


def test_the_markers_judge_refuses_it_naming_the_segment(capsys):
    assert (
        main(["eval", "--track", str(LEGAL), "--tries", "1", "--no-log", "--judge", "markers"]) == 2
    )
    lines = error_lines(capsys.readouterr().err)
    assert lines[0].startswith("hil: warning: ")
    assert lines[1].startswith(
        "hil eval: error: --judge markers: the markers judge cannot be"
        " trusted on track robotrace-s-bends: at segment[1]: the corner marker"
    )
    assert lines[1].endswith("(and 2 more); judge with truth") and len(lines) == 2


def test_a_device_without_ground_truth_is_not_given_the_markers_judge_there():
    info = SimDevice(default_profile(), load_track(LEGAL)).info
    blind = replace(info, ground_truth=False)
    with pytest.raises(
        JudgeError,
        match=r"at segment\[1\]: .*; judge with truth \(on a device that"
        r" sends it\) or operator$",
    ):
        choose_judge(None, blind, load_track(LEGAL))
    assert choose_judge("operator", blind, load_track(LEGAL)) == "operator"


def test_the_truth_judge_is_unchanged_by_the_warnings():
    profile, warned = default_profile(), load_track(LEGAL)
    quiet = replace(warned, marker_warnings=())

    def run(track):
        with SimDevice(profile, track) as device:
            return evaluate_on_device(device, make_pd(profile.ts_s), profile, track, 3, 0, "truth")

    (rules_w, got), (rules_q, want) = run(warned), run(quiet)
    assert rules_w.judge == rules_q.judge == "truth"
    assert [(r.end, r.segments, r.time_s, r.score) for r in got] == [
        (r.end, r.segments, r.time_s, r.score) for r in want
    ]
