"""The judge (hil.judge, hil.rules): segments credited from the true progress,
markers as an observation, the off-course and stall ends, the operator's
verdict. Frames are made by hand, so every number here is worked out in the
comments."""

import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
from gates import gates_crossed

from devices.device import MARKER_LEFT, GroundTruth, SensorFrame
from devices.world.profiles import default_profile
from devices.world.sim_device import SimDevice
from devices.world.tracks import Pose, Segment, Track
from hil.controllers.pd import make_pd
from hil.eval.episode import run_episode
from hil.eval.referee import ask_segments
from hil.eval.tries import JudgeError, choose_judge
from hil.judge import Judge, operator_verdict
from hil.offline.replay import rules_of
from hil.rules import STALL_AFTER_S, ArrayGeometry, EpisodeRules
from logs.reader import LogContents

# an array of 3 sensors 10 mm apart, 0.10 m ahead of M: reach = hypot(0.10, 0.01)
GEOMETRY = ArrayGeometry(np.array([0.01, 0.0, -0.01]), 0.10)
CENTRE = 0b010  # the middle sensor on the line: e = 0
TS = 0.01


def rules(judge="truth", **kw) -> EpisodeRules:
    values = dict(
        segments=3,
        time_limit_s=60.0,
        max_speed_m_s=1.0,
        judge=judge,
        boundaries_m=((1.0, 2.0, 3.0), (0.5, 2.5, 3.0)),
        off_course_m=0.2,
        stall_after_s=STALL_AFTER_S,
    )
    values.update(kw)
    return EpisodeRules.make(**values)


def frame(
    k: int, progress: float, off: float = 0.0, markers: int = 0, truth: bool = True
) -> SensorFrame:
    gt = GroundTruth(0.0, 0.0, 0.0, progress, off) if truth else None
    return SensorFrame(k, k * TS, CENTRE, markers, gt)


def drive(judge: Judge, progress, off=None, markers=None, reverse=False, truth=True) -> Judge:
    """Frame 0 at progress[0], then one frame per command at full duty."""
    off = off if off is not None else [0.0] * len(progress)
    markers = markers if markers is not None else [0] * len(progress)
    judge.begin(frame(0, progress[0], off[0], markers[0], truth), reverse)
    for k in range(1, len(progress)):
        if not judge.running:
            break
        judge.update(frame(k, progress[k], off[k], markers[k], truth), 1.0, 1.0)
    return judge


def test_truth_credits_a_segment_when_the_array_passes_its_end():
    # progress is the array's: segment 1 (ending at 1.0) is done at 1.0, not 0.95
    j = drive(Judge(rules(), GEOMETRY), [0.0, 0.5, 0.95])
    assert int(j.state.segments[0]) == 0
    j = drive(Judge(rules(), GEOMETRY), [0.0, 0.5, 0.95, 1.0])
    assert int(j.state.segments[0]) == 1 and j.running


def test_a_lap_is_complete_when_the_array_passes_the_goal_and_the_markers_are_only_observed():
    progress = [0.1 * k for k in range(40)]  # 0.1 m per 10 ms
    j = drive(Judge(rules(), GEOMETRY), progress)
    r = j.result("ccw")
    # the array reaches 3.0 at frame 30, t = 0.30 s
    assert (r.end, r.segments, r.steps) == ("complete", 3, 30)
    assert r.time_s == pytest.approx(0.30)
    assert r.score == pytest.approx(10 * 3 - 0.30 / 3)
    assert (r.judge, r.truth_segments, r.marker_segments) == ("truth", 3, 0)
    assert r.disagreement == "markers 0, truth 3"


def test_reversed_the_reversed_ends_count():
    # reversed, the first segment ends at 0.5
    j = drive(Judge(rules(), GEOMETRY), [0.0, 0.25, 0.5], reverse=True)
    assert int(j.state.segments[0]) == 1
    j = drive(Judge(rules(), GEOMETRY), [0.0, 0.25, 0.5], reverse=False)
    assert int(j.state.segments[0]) == 0


def test_going_back_and_forth_over_an_end_counts_it_once():
    # best progress only grows: 1.04 -> 0.96 -> 1.04 is still one segment
    j = drive(Judge(rules(), GEOMETRY), [0.0, 0.5, 1.04, 0.96, 1.04])
    assert int(j.state.segments[0]) == 1 and j.running


def test_the_markers_judge_credits_the_markers_and_still_records_the_truth():
    # a left marker rises at frame 6, after 0.06 m of commanded travel (1 m/s x
    # 0.06 s), past the 0.05 m a marker needs since the start
    marks = [0, 0, 0, 0, 0, 0, MARKER_LEFT, 0]
    j = drive(Judge(rules("markers"), GEOMETRY), [0.2 * k for k in range(8)], markers=marks)
    r = j.result("cw")
    assert (r.judge, r.segments, r.marker_segments, r.truth_segments) == ("markers", 1, 1, 1)
    assert r.disagreement == ""


def test_without_ground_truth_the_truth_judge_falls_back_to_the_markers():
    marks = [0, 0, 0, 0, 0, 0, MARKER_LEFT, 0]
    j = drive(Judge(rules(), GEOMETRY), [0.0] * 8, markers=marks, truth=False)
    r = j.result("cw")
    assert (r.judge, r.segments, r.truth_segments) == ("markers", 1, None)


def test_leaving_the_course_ends_the_try():
    j = drive(Judge(rules(), GEOMETRY), [0.0, 0.1, 0.2, 0.3], off=[0.0, 0.1, 0.2, 0.21])
    assert j.end == "off-course" and j.steps == 3  # 0.20 is on, 0.21 is off


def test_the_off_course_distance_is_beyond_the_farthest_an_array_seeing_its_line_can_be():
    track = Track("t", "", (Segment("straight", 1.0),), Pose(0, 0, 0), closed=False)
    r = EpisodeRules.for_run(track, default_profile())
    # paper: 32 sensors at 5 mm, the end sensor 77.5 mm out; a 19 mm line; 5 cm beyond
    assert r.off_course_m == pytest.approx(0.0775 + 0.019 / 2 + 0.05)


def test_no_forward_progress_for_the_stall_time_ends_the_try():
    still = [0.5] * 400
    j = drive(Judge(rules(), GEOMETRY), still)
    assert j.end == "stalled"
    assert float(j.state.t[0]) == pytest.approx(STALL_AFTER_S)
    # 0.10 m every 2 s is just enough: 0.05 m/s
    slow = [0.0005 * k for k in range(500)]
    assert drive(Judge(rules(), GEOMETRY), slow).running


def _logged(rules_values: dict, geometry: ArrayGeometry) -> LogContents:
    """A log holding these rules' metadata, as the recorder stores it: text as
    it is, everything else as JSON."""
    values = {**rules_values, "lateral_m": geometry.lateral_m.tolist(), "ahead_m": geometry.ahead_m}
    return LogContents(
        Path("run.mcap"),
        metadata={
            "rules": {k: v if isinstance(v, str) else json.dumps(v) for k, v in values.items()}
        },
    )


def test_rules_come_back_from_a_logs_metadata_as_they_were_recorded():
    track = Track(
        "two", "", (Segment("straight", 1.0), Segment("straight", 0.5)), Pose(0, 0, 0), closed=False
    )
    recorded = EpisodeRules.for_run(track, default_profile(), judge="truth")
    rules, geometry = rules_of(_logged(recorded.as_dict(), GEOMETRY))
    assert rules == recorded and rules.judge == "truth" and rules.credits_truth
    assert rules.boundaries_m.shape == (2, 2)
    assert rules.boundaries_m.tolist() == [
        list(track.boundaries_m(False)),
        list(track.boundaries_m(True)),
    ]
    assert geometry.lateral_m.tolist() == [0.01, 0.0, -0.01] and geometry.ahead_m == 0.10
    operator = rules_of(_logged(recorded.judged_by("operator").as_dict(), GEOMETRY))[0]
    assert operator.judge == "operator" and not operator.credits_truth and operator != recorded


def test_a_log_from_before_the_judge_and_the_newer_ends_restores_with_them_off():
    old = {
        "segments": 3,
        "time_limit_s": 60.0,
        "max_speed_m_s": 1.0,
        "line_lost_after_s": 0.05,
        "wrong_way_m": 0.1,
        "marker_spacing_m": 0.05,
    }
    rules, _ = rules_of(_logged(old, GEOMETRY))
    assert (rules.judge, rules.off_course_m, rules.stall_after_s) == ("markers", 0.0, 0.0)
    assert rules.boundaries_m.shape == (2, 0) and not rules.credits_truth
    j = drive(Judge(rules, GEOMETRY), [0.5] * 300, off=[1.0] * 300)
    assert j.running and j.result("forward").judge == "markers"


def test_an_unknown_judge_is_refused():
    with pytest.raises(ValueError, match="unknown judge 'referee'"):
        rules("referee")


def test_the_operator_verdict_scores_the_segments_given():
    r = drive(Judge(rules(), GEOMETRY), [0.1 * k for k in range(12)]).result("cw")
    v = operator_verdict(r, 2, 3)
    assert (v.judge, v.segments, v.end) == ("operator", 2, r.end)
    assert v.score == pytest.approx(10 * 2 - r.time_s / 2)
    assert operator_verdict(r, 3, 3).end == "complete"


def test_the_terminal_referee_asks_until_it_gets_a_count():
    r = drive(Judge(rules(), GEOMETRY), [0.1 * k for k in range(12)]).result("cw")
    prompt = io.StringIO()
    assert ask_segments(1, r, 3, io.StringIO("9\nfour\n2\n"), prompt) == 2
    assert prompt.getvalue().count("Segments completed, 0-3") == 3
    assert "'9' is not a count of segments between 0 and 3" in prompt.getvalue()
    assert ask_segments(1, r, 3, io.StringIO("\n"), io.StringIO()) == r.marker_segments
    with pytest.raises(JudgeError, match="no answer for try 1"):
        ask_segments(1, r, 3, io.StringIO(""), io.StringIO())


def test_truth_needs_a_device_that_sends_it():
    from devices.device import DeviceInfo

    real = DeviceInfo("serial", "robot", 32, 0.01, ground_truth=False)
    assert choose_judge(None, real) == "markers"
    with pytest.raises(JudgeError, match="sends none"):
        choose_judge("truth", real)


def test_pd_on_a_square_with_tight_corners_is_credited_its_true_segments(profile):
    # a 1 m square with 0.10 m corners: 8 segments, each end where the
    # geometry says; the credited count is the count of ends the array passed
    seg = (Segment("straight", 0.8), Segment("arc", math.pi * 0.1 / 2, 0.1, math.pi / 2))
    track = Track("square", "", seg * 4, Pose(0, 0, 0), closed=True, time_limit_s=30)
    ends = track.boundaries_m(False)
    assert ends[-1] == pytest.approx(4 * (0.8 + math.pi * 0.05))
    dev = SimDevice(profile, track)
    dev.open()
    seen = []
    r = run_episode(
        dev,
        make_pd(profile.ts_s, base=0.3),
        EpisodeRules.for_run(track, profile),
        ArrayGeometry.of(profile),
        False,
        0,
        "ccw",
        lambda f, c, s, rew: seen.append(f.truth.progress_m),
    )
    front = np.maximum.accumulate(np.array(seen))
    assert (r.end, r.truth_segments, r.segments) == ("complete", 8, 8)
    # it ended on the first frame whose array passed the goal line, and each
    # segment was credited on the frame whose array passed its end
    assert front[-1] >= ends[-1] > front[-2]
    assert r.time_s == pytest.approx((len(seen) - 1) * profile.ts_s)


def run_with_poses(profile, track, controller, reverse: bool):
    dev = SimDevice(profile, track)
    dev.open()
    poses = []
    r = run_episode(
        dev,
        controller,
        EpisodeRules.for_run(track, profile),
        ArrayGeometry.of(profile),
        reverse,
        0,
        track.direction_label(reverse),
        lambda f, c, s, rew: poses.append((f.truth.x, f.truth.y, f.truth.heading)),
    )
    return r, poses


@pytest.mark.parametrize("reverse", [False, True])
@pytest.mark.parametrize("base", [0.3, 1.0])
def test_the_credited_segments_are_the_gates_a_referee_would_see_crossed(profile, reverse, base):
    # an open course: a 10 cm corner, an S of 15 cm, a 20 cm hairpin, a straight
    seg = (
        Segment("straight", 0.8),
        Segment("arc", math.pi * 0.1 / 2, 0.1, math.pi / 2),
        Segment("straight", 0.3),
        Segment("arc", math.pi * 0.15 / 2, 0.15, -math.pi / 2),
        Segment("straight", 0.3),
        Segment("arc", math.pi * 0.2, 0.2, math.pi),
        Segment("straight", 0.5),
    )
    track = Track("s-hairpin", "", seg, Pose(0, 0, 0), closed=False, time_limit_s=30)
    assert track.boundary_poses()[-1].heading == pytest.approx(math.pi)  # +90 - 90 + 180 degrees
    r, poses = run_with_poses(profile, track, make_pd(profile.ts_s, base=base), reverse)
    assert r.segments == gates_crossed(track, reverse, poses, profile.array_ahead_of_com_m)
    assert r.end == "complete"
    assert r.judge == "truth"


def test_hil_eval_judges_a_robot_without_ground_truth_by_its_markers(capsys):
    from hil.cli import main

    argv = ["eval", "--track", "paper-train", "--tries", "1", "--no-log"]
    assert main(argv + ["--device", "mock:blind", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["judge"] == "markers" and doc["tries"][0]["truth_segments"] is None
    assert main(argv + ["--device", "mock:blind", "--judge", "truth"]) == 2
    err = capsys.readouterr().err
    assert "--judge truth: the judge 'truth' needs ground truth" in err and err.count("\n") == 1


def test_hil_eval_asks_the_operator_on_its_terminal(capsys, monkeypatch):
    from hil.cli import main

    monkeypatch.setattr("sys.stdin", io.StringIO("3\n8\n"))
    argv = [
        "eval",
        "--track",
        "paper-train",
        "--tries",
        "2",
        "--no-log",
        "--judge",
        "operator",
        "--json",
    ]
    assert main(argv) == 0
    out = capsys.readouterr()
    tries = json.loads(out.out)["tries"]
    assert [(t["judge"], t["segments"]) for t in tries] == [("operator", 3), ("operator", 8)]
    assert tries[1]["end"] == "complete"
    assert out.err.count("Segments completed, 0-8") == 2
    monkeypatch.setattr("sys.stdin", io.StringIO(""))  # nobody there: no verdict
    assert main(argv) == 2
    assert "no answer for try 1" in capsys.readouterr().err


def test_a_log_judged_by_an_operator_replays_with_the_operators_counts(
    capsys, monkeypatch, tmp_path
):
    from hil.cli import main

    monkeypatch.setattr("sys.stdin", io.StringIO("5\n"))
    log = tmp_path / "op.mcap"
    assert (
        main(
            [
                "eval",
                "--track",
                "paper-train",
                "--tries",
                "1",
                "--judge",
                "operator",
                "--log",
                str(log),
                "--json",
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert main(["replay", str(log), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    episode = doc["episodes"][0]
    assert episode["segments"] == 5 and episode["matches"] is True


def test_a_log_recorded_before_the_judge_replays_as_it_was_judged(capsys):
    """tests/recorded/before-the-judge.mcap: `hil eval --controller p --tries 2
    --track paper-train` recorded by the bench as it was at commit 76c42c8,
    before the truth judge, the off-course and stall ends and the array's
    progress: its rules restore with the markers judge and without those
    ends, so every episode recomputes to what was recorded."""
    from hil.cli import main

    log = Path(__file__).parent / "recorded" / "before-the-judge.mcap"
    assert main(["replay", str(log), "--json"]) == 0
    episodes = json.loads(capsys.readouterr().out)["episodes"]
    assert [(e["segments"], e["end"], e["matches"]) for e in episodes] == [
        (8, "complete", True)
    ] * 2


# Run in a fresh interpreter: there nothing has loaded the compiled kernels yet.
FIRST_FRAME_CHECK = """
import numpy as np
from devices.world.profiles import default_profile
from devices.world.sim_device import SimDevice
from devices.world.tracks import resolve_track
from hil import rules as r
from hil.controllers.q_agent import QController
from hil.eval.episode import run_episode
from hil.learning import encoding, qlearning
from hil.learning.agent_file import Agent
from hil.learning.encoding import StateEncoder
from hil.learning.learners import learner

KERNELS = (r._begin_all, r.update_all, encoding.symbol, encoding.state, qlearning.greedy)

class Watched(SimDevice):
    def start_episode(self, reverse, seed):
        self.ready = [len(k.signatures) > 0 for k in KERNELS]
        return super().start_episode(reverse, seed)

profile, track = default_profile(), resolve_track("paper-train")
dev = Watched(profile, track)
dev.open()
agent = Agent(learner("eps-miso"), StateEncoder(11, False, 0.66), np.full((1, 13, 9), 50.0), 1, {})
rules = r.EpisodeRules.for_run(track, profile)
result = run_episode(dev, QController(agent), rules, r.ArrayGeometry.of(profile), False, 0, "cw")
print(dev.ready, result.steps > 0)
"""


def test_the_kernels_are_loaded_before_the_robot_sends_its_first_frame():
    # Loading them at the first frame took 170-430 ms, past a robot's 200 ms
    # watchdog: the first command must follow the first frame within a sample.
    import subprocess
    import sys

    # -P: from the checkout's folder, the installed packages all the same (the README's way)
    out = subprocess.run(
        [sys.executable, "-P", "-c", FIRST_FRAME_CHECK],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=Path(__file__).parent.parent,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["[True,", "True,", "True,", "True,", "True]", "True"]
