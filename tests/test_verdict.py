"""The verdict on courses the bench was not built on (tests/tracks/): the
segments credited equal the gates a referee would see crossed, in every try,
for controllers that complete and for ones that fail; a wrong turn at a
crossing and a short cut across a hairpin end the try as off-course, with
nothing credited for the part of the course skipped."""

import math
from pathlib import Path

import numpy as np
import pytest
from gates import gates_crossed
from sensor_masks import pack_sensors

from devices.device import GroundTruth, SensorFrame
from devices.world.profiles import resolve_profile
from devices.world.sim import physics
from devices.world.sim.batch import BatchSim
from devices.world.sim_device import SimDevice
from devices.world.tracks import Pose, Segment, Track, load_track
from hil.controllers.pd import make_pd
from hil.eval.episode import run_episode
from hil.judge import Judge
from hil.rules import ArrayGeometry, EpisodeRules

TRACKS = Path(__file__).parent / "tracks"
HELD_OUT = ["robotrace-43m", "rectangle-10cm", "figure-eight", "open-course", "open-crossing"]


@pytest.mark.parametrize("reverse", [False, True])
@pytest.mark.parametrize("name", HELD_OUT)
def test_every_try_is_credited_the_gates_it_crossed(name, reverse):
    track = load_track(TRACKS / f"{name}.toml")
    profile = resolve_profile("paper-real")
    for base in (0.4, 0.8):  # slow enough to finish the tight courses; fast enough to slide
        dev = SimDevice(profile, track)
        dev.open()
        poses = []
        r = run_episode(
            dev,
            make_pd(profile.ts_s, base=base),
            EpisodeRules.for_run(track, profile),
            ArrayGeometry.of(profile),
            reverse,
            7,
            "",
            lambda f, c, s, rew, poses=poses: poses.append((f.truth.x, f.truth.y, f.truth.heading)),
        )
        assert r.judge == "truth"
        assert r.segments == gates_crossed(track, reverse, poses, profile.array_ahead_of_com_m)


def scripted(track, profile, path, reverse=False):
    """Judge a run whose sensor array is placed, frame by frame, at the points
    of `path` (x, y, heading of the array), through the simulator's own
    progress tracking and sensors: what a robot driving that path would send."""
    sim = BatchSim(profile, track, n=1)
    reading = sim.reset(np.ones(1, bool), np.array([reverse]))
    ahead = profile.array_ahead_of_com_m
    judge = Judge(EpisodeRules.for_run(track, profile), ArrayGeometry.of(profile))

    def frame(k, reading):
        truth = GroundTruth(
            float(reading.x[0]),
            float(reading.y[0]),
            float(reading.heading[0]),
            float(reading.progress_m[0]),
            float(reading.off_track_m[0]),
        )
        return SensorFrame(
            k,
            k * profile.ts_s,
            pack_sensors(reading.sensors[0]),
            int(reading.markers[0, 0]) | 2 * int(reading.markers[0, 1]),
            truth,
        )

    judge.begin(frame(0, reading), reverse)
    s = sim.state
    for k, (ax, ay, h) in enumerate(path, start=1):
        if not judge.running:
            break
        s.x[0], s.y[0], s.heading[0] = ax + ahead * math.sin(h), ay - ahead * math.cos(h), h
        s.t[0] += profile.ts_s
        physics.track_progress(sim.params, s, 0)
        judge.update(frame(k, sim.read()), 0.5, 0.5)
    return judge


def straight(x0, y0, heading, length, step=0.005):
    hx, hy = -math.sin(heading), math.cos(heading)
    return [(x0 + hx * d, y0 + hy * d, heading) for d in np.arange(step, length + 1e-9, step)]


def test_a_wrong_turn_at_the_crossing_ends_the_try_off_the_course():
    track = load_track(TRACKS / "figure-eight.toml")
    profile = resolve_profile("paper")
    crossing = track.crossings[0]
    start = track.centreline(False).pose_at(0.03)
    # along the first leg to the crossing point, then along the other leg
    to_crossing = straight(start.x, start.y, start.heading, crossing.s_m[0] - 0.03)
    turned = start.heading + math.radians(crossing.angle_deg)
    cx, cy = to_crossing[-1][:2]
    onto_other_leg = straight(cx, cy, turned, 1.0)
    judge = scripted(track, profile, to_crossing + onto_other_leg)
    r = judge.result("ccw")
    assert r.end == "off-course"
    assert r.segments == 0  # the first straight was never finished
    # it went no further down the wrong leg than the off-course distance, and a sample
    driven = (r.steps - len(to_crossing)) * 0.005
    assert judge.rules.off_course_m <= driven <= judge.rules.off_course_m + 0.01
    # on the wrong leg the array saw the line all the way: line-lost would never have ended it
    assert bool(judge.state.seen[0])


def test_a_short_cut_across_a_hairpin_is_off_the_course_and_credits_nothing_skipped():
    # an open hairpin: up 0.5 m, a half circle of 0.10 m to the left, down 0.5 m;
    # the two legs are 0.20 m apart, centre to centre
    track = Track(
        "hairpin",
        "",
        (
            Segment("straight", 0.5),
            Segment("arc", 0.1 * math.pi, 0.1, math.pi),
            Segment("straight", 0.5),
        ),
        Pose(0, 0, 0),
        closed=False,
    )
    profile = resolve_profile("paper")
    up = straight(0.0, 0.03, 0.0, 0.27)  # the array to y = 0.30
    # sideways to the other leg at 1 cm a frame (1 m/s), then down it
    across = [(-d, 0.30, 0.0) for d in np.arange(0.01, 0.2001, 0.01)]
    down = straight(-0.2, 0.30, math.pi, 0.3)
    judge = scripted(track, profile, up + across + down)
    r = judge.result("forward")
    assert r.end == "off-course"
    assert r.segments == 0 and r.truth_segments == 0  # the hairpin is not credited
    # it left the course crossing the gap, before reaching the far leg's centre
    assert len(up) < r.steps <= len(up) + len(across)


def test_on_the_physical_robot_a_slower_controller_beats_one_that_slides_out():
    """On 0.10 m corners paper-real's tyres, carrying 44% of its weight beside
    the skid, hold a steady circle only to 0.31 m/s (docs/model.md's cornering
    table). PD at base 0.4 (0.54 m/s on the straights) slows enough in the
    corners, its inner wheel held back by the error, and completes; at base
    0.8 (1.17 m/s) it slides out, so the slower one wins. On the ideal paper
    robot, which has no tyres, the faster one does."""
    track = load_track(TRACKS / "rectangle-10cm.toml")

    def best(robot, base):
        profile = resolve_profile(robot)
        dev = SimDevice(profile, track)
        dev.open()
        rules = EpisodeRules.for_run(track, profile)
        return max(
            (
                run_episode(
                    dev,
                    make_pd(profile.ts_s, base=base),
                    rules,
                    ArrayGeometry.of(profile),
                    rev,
                    3,
                    "",
                )
                for rev in (False, True)
            ),
            key=lambda r: r.score,
        )

    slow, fast = best("paper-real", 0.4), best("paper-real", 0.8)
    assert slow.end == "complete" and fast.end != "complete" and slow.score > fast.score
    slow, fast = best("paper", 0.4), best("paper", 0.8)
    assert slow.end == fast.end == "complete" and fast.score > slow.score
