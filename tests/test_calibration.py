"""hil calibrate: statistics by hand, and a robot hidden from the calibrator.

The hidden-robot test is the one that cannot be fooled: its profile is drawn
at random (fixed seed) within physical ranges, driven through the mock's
protocol stack blind (no ground truth reaches the log, as from a real
robot), and the calibrator sees only the logs and paper-real."""

import json
import random
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import tomlkit

from devices.world.profiles import builtin_profile_path, load_profile, resolve_profile
from devices.world.sim.batch import BatchSim
from devices.world.tracks import resolve_track
from hil.calibration.course_stats import course_stats
from hil.calibration.fields import FIELDS, parse_fields
from hil.calibration.holdout import prediction_errors
from hil.calibration.logged import Gains, LoggedTry
from hil.calibration.residuals import Scatter, try_residuals
from hil.calibration.simulate import simulate_tries
from hil.cli import main
from hil.controllers.pd import PDController
from hil.eval.batch_episode import run_batch
from hil.rules import COMPLETE, RUNNING, EpisodeRules


def test_course_stats_are_the_boundary_times_and_the_errors_of_each_segment():
    # five frames 10 ms apart; segment 1 credited at frame 2, segment 2 at frame 4
    segments = np.array([0, 0, 1, 1, 2])
    t = np.array([0.5, 0.51, 0.52, 0.53, 0.54])
    error = np.array([0.1, -0.3, 0.2, 0.4, 0.0])
    seen = np.array([True, True, True, False, True])
    s = course_stats(segments, t, error, seen, complete=True)
    assert s.segments == 2 and s.complete
    assert s.boundaries == pytest.approx([0.02, 0.04])
    assert s.mean_error == pytest.approx([-0.1, 0.2])  # frame 3 unseen: only 0.2 counts
    assert s.mean_abs_error == pytest.approx([0.2, 0.2])
    assert s.duration_s == pytest.approx(0.04)


def test_a_try_against_itself_leaves_no_residual_and_a_slower_one_its_delay():
    s = course_stats(
        np.array([0, 1, 2]), np.array([0.0, 1.0, 2.0]), np.zeros(3), np.ones(3, bool), True
    )
    slow = course_stats(
        np.array([0, 0, 1, 2]), np.array([0.0, 1.0, 1.5, 2.5]), np.zeros(4), np.ones(4, bool), True
    )
    scatter = Scatter([])  # no tries: the floors (20 ms, 5 mrad)
    assert not scatter.replicated and scatter.time_s == 0.02
    assert np.all(try_residuals(s, [s], scatter, 2) == 0)
    r = try_residuals(s, [slow], scatter, 2)
    # segment 1 took 0.5 s longer (25 scatter units), segment 2 as long
    assert r[:2] == pytest.approx([25.0, 0.0])


class _JudgesFrames:
    """The judge's arrays after every frame (the reference: run_batch's watch)."""

    def __init__(self) -> None:
        self.rows = []

    def __call__(self, state) -> None:
        j = state.judge
        self.rows.append(
            (j.segments.copy(), j.t.copy(), j.error.copy(), j.seen.copy(), j.end.copy())
        )


def test_the_compiled_tries_tally_what_the_judges_frames_give():
    """simulate_tries drives each try in one compiled function: its statistics
    are those course_stats gives from the judge's arrays after every frame of
    the same tries driven by run_batch and the PD controller, number for number."""
    profile = replace(resolve_profile("paper-real"), latency_s=0.013)
    track = resolve_track("paper-train")
    rules = EpisodeRules.for_run(track, profile, judge="markers")
    gains = [Gains("p", 0.5, 3.0, 0.0), Gains("pd", 0.7, 3.0, 0.01), Gains("p", 0.9, 1.0, 0.0)]
    tries = [LoggedTry(Path("x"), (1, k), g, bool(k % 2), None) for k, g in enumerate(gains)]
    compiled = simulate_tries(profile, track, rules, tries, 2, seed=5)
    who = np.repeat(np.arange(3), 2)
    pd = PDController(
        "ref",
        [gains[k].base for k in who],
        [gains[k].kp for k in who],
        [gains[k].kd for k in who],
        profile.ts_s,
        6,
    )
    frames = _JudgesFrames()
    run_batch(
        BatchSim(profile, track, n=6, seed=5),
        pd,
        rules,
        np.array([tries[k].reverse for k in who]),
        watch=frames,
        truth=False,
    )
    segments, t, error, seen, ends = (np.stack(a) for a in zip(*frames.rows))
    outcomes = set()
    for i in range(6):
        last = int(np.flatnonzero(ends[:, i] != RUNNING)[0]) + 1
        ref = course_stats(
            segments[:last, i],
            t[:last, i],
            error[:last, i],
            seen[:last, i],
            int(ends[-1, i]) == COMPLETE,
        )
        got = compiled[i // 2][i % 2]
        assert (got.segments, got.complete) == (ref.segments, ref.complete)
        assert got.duration_s == ref.duration_s
        assert np.array_equal(got.boundaries, ref.boundaries)
        assert got.mean_error == pytest.approx(ref.mean_error, abs=1e-12)
        assert got.mean_abs_error == pytest.approx(ref.mean_abs_error, abs=1e-12)
        outcomes.add(got.complete)
    assert outcomes == {True, False}  # laps and a try that left the line: both tallied


def test_fit_fields_are_checked_by_name():
    assert [f.name for f in parse_fields("tyres.mu, motors.max_rpm")] == [
        "tyres.mu",
        "motors.max_rpm",
    ]
    # a closed loop's log tells only the sum of the sensors' and the commands' latency
    assert [f.name for f in parse_fields("latency")] == ["timing.latency_ms"]
    with pytest.raises(ValueError, match="command_latency: named twice"):
        parse_fields("latency,command_latency")
    with pytest.raises(ValueError, match="not a field hil calibrate fits"):
        parse_fields("motors.rpm")
    with pytest.raises(ValueError, match="named twice"):
        parse_fields("tyres.mu,tyres.mu")


def test_the_mock_builds_its_robot_from_another_profile_when_told(tmp_path, capsys):
    slow = _profile(tmp_path / "slow.toml", {"motors.max_rpm": 450.0})
    times = []
    for device in ("mock:ok", f"mock:ok?robot={slow}"):
        assert (
            main(
                [
                    "eval",
                    "--device",
                    device,
                    "--robot",
                    "paper-real",
                    "--track",
                    "paper-train",
                    "--tries",
                    "1",
                    "--no-log",
                    "--json",
                ]
            )
            == 0
        )
        times.append(json.loads(capsys.readouterr().out)["tries"][0]["time_s"])
    assert times[1] > times[0] * 1.15  # 25% less top speed: a slower lap
    assert main(["eval", "--device", "mock:ok?speed=2", "--tries", "1", "--no-log"]) == 2
    assert (
        "mock:ok?speed=2: unknown option 'speed=2' (expected ?robot=PROFILE"
        in capsys.readouterr().err
    )


def test_calibrate_refuses_a_log_it_cannot_simulate(tmp_path, capsys):
    log = tmp_path / "run.mcap"
    assert (
        main(
            [
                "eval",
                "--device",
                "sim",
                "--controller",
                "pd",
                "--tries",
                "1",
                "--track",
                "paper-train",
                "--log",
                str(log),
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert main(["calibrate", str(log), "--out", str(tmp_path / "x.toml")]) == 2
    assert (
        "run.mcap: its tries were judged by the truth judge; hil calibrate compares tries"
        " judged by the markers"
    ) in capsys.readouterr().err
    assert main(["calibrate", str(log), "--robot", "paper", "--out", str(tmp_path / "x.toml")]) == 2
    assert (
        "the base profile paper has no motors.gain_mismatch to fit from (a field --fit names,"
        " or fits by default)"
    ) in capsys.readouterr().err
    assert main(["calibrate", str(tmp_path / "none.mcap"), "--out", str(tmp_path / "x.toml")]) == 2
    assert "none.mcap" in capsys.readouterr().err
    assert not (tmp_path / "x.toml").exists()


def _profile(path: Path, values: dict[str, float], name: str = "hidden") -> Path:
    doc = tomlkit.parse(builtin_profile_path("paper-real").read_text())
    doc["name"] = name
    for field, v in values.items():
        section, key = field.split(".")
        doc[section][key] = v
    path.write_text(tomlkit.dumps(doc))
    return path


def _drive(device: str, log: Path, controller: str, base: float, seed: int) -> None:
    assert (
        main(
            [
                "eval",
                "--device",
                device,
                "--robot",
                "paper-real",
                "--track",
                "paper-train",
                "--controller",
                controller,
                "--base",
                str(base),
                "--tries",
                "3",
                "--seed",
                str(seed),
                "--log",
                str(log),
            ]
        )
        == 0
    )


def test_calibrate_finds_a_hidden_robot_from_blind_logs(tmp_path, capsys):
    rng = random.Random(31)
    truth = {
        "motors.max_rpm": rng.uniform(450, 700),
        "tyres.mu": rng.uniform(0.6, 1.0),
        "motors.gain_mismatch": rng.uniform(-0.05, 0.05),
        "timing.latency_ms": rng.uniform(5, 35),
        # not fitted by default, and different from paper-real all the same
        "motors.dead_band": rng.uniform(0.05, 0.15),
        "motors.current_limit_a": rng.uniform(0.8, 1.2),
    }
    hidden = _profile(tmp_path / "hidden.toml", truth)
    device = f"mock:blind?robot={hidden}"
    fit_logs = [tmp_path / f"{name}.mcap" for name in ("p50", "p70", "pd")]
    for log, (controller, base) in zip(fit_logs, (("p", 0.5), ("p", 0.7), ("pd", 0.6))):
        _drive(device, log, controller, base, 0)
    held_out = tmp_path / "p60.mcap"
    _drive(device, held_out, "p", 0.6, 7)
    capsys.readouterr()
    out = tmp_path / "calibrated.toml"
    assert (
        main(
            [
                "calibrate",
                *map(str, fit_logs),
                "--robot",
                "paper-real",
                "--replicas",
                "4",
                "--out",
                str(out),
                "--json",
            ]
        )
        == 0
    )
    report = json.loads(capsys.readouterr().out)
    assert report["rms_fit"] < report["rms_base"] and report["replicated"]
    identified = {f["field"]: f for f in report["fields"] if f["identified"]}
    assert "motors.max_rpm" in identified  # P runs at two speeds time the top speed
    for name, f in identified.items():  # what the report calls identified is right
        assert abs(f["value"] - truth[name]) <= FIELDS[name].tolerance(truth[name]), (
            name,
            f,
            truth,
        )
    for f in report["fields"]:
        if not f["identified"]:  # and what it does not is left at the base
            assert f["value"] == f["base"]
    calibrated = load_profile(out)
    assert calibrated.name == "calibrated"
    assert out.read_text().startswith("# Calibrated by hil calibrate from paper-real")
    # the prediction of tries it did not see (another base duty, other seeds)
    error, agree = prediction_errors(calibrated, [held_out], 4)
    base_error, _ = prediction_errors(resolve_profile("paper-real"), [held_out], 4)
    assert error <= 0.05 and agree >= 0.9 and error < base_error
