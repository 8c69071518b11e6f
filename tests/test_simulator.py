import math
from dataclasses import replace

import numpy as np
import pytest
from conftest import straight_track

from devices.device import MotorCommand
from devices.world.profiles import resolve_profile
from devices.world.sim.batch import BatchSim
from devices.world.sim_device import SimDevice
from devices.world.tracks import resolve_track
from devices.world.tracks.raster import LINE, MARKER, raster_for
from hil.controllers.pd import make_p, make_pd
from hil.eval.batch_episode import run_batch
from hil.eval.episode import run_episode
from hil.rules import COMPLETE, ArrayGeometry, EpisodeRules


def test_array_reads_the_line_where_it_is(profile):
    sim = BatchSim(profile, straight_track(), n=3)
    sim.reset(np.ones(3, bool), np.zeros(3, bool))
    # robots facing +y, M on the line, then 20 mm and 60 mm to its right
    sim.x[:] = [0.0, 0.020, 0.060]
    sim.y[:] = 0.5
    sim.heading[:] = 0.0
    r = sim.read()
    # on the line: sensors 14..17 (+7.5 .. -7.5 mm) lie within the 9.5 mm half width
    assert np.nonzero(r.sensors[0])[0].tolist() == [14, 15, 16, 17]
    # 20 mm right of the line, the line appears 20 mm to the left: +10.5 .. +29.5 mm
    assert np.nonzero(r.sensors[1])[0].tolist() == [10, 11, 12, 13]
    assert np.nonzero(r.sensors[2])[0].tolist() == [2, 3, 4, 5]
    assert not r.markers.any()


def test_every_sensor_reads_the_rasters_own_bit(profile):
    """The simulator reads the raster's bits packed eight to a byte: at poses
    all over a course with markers (and off its grid), every line sensor and
    marker sensor reads what the byte raster holds at its point."""
    track = resolve_track("paper-train")
    raster = raster_for(track)
    rng = np.random.default_rng(3)
    centre = track.centreline(False).xy
    pick = centre[rng.integers(len(centre), size=600)]
    n = len(pick) + 2
    sim = BatchSim(profile, track, n=n)
    sim.x[:-2] = pick[:, 0] + rng.uniform(-0.12, 0.12, len(pick))
    sim.y[:-2] = pick[:, 1] + rng.uniform(-0.12, 0.12, len(pick))
    sim.x[-2:], sim.y[-2:] = (raster.x0 - 0.01, 50.0), (raster.y0 + 0.5, -50.0)  # off the grid
    sim.heading[:] = rng.uniform(-math.pi, math.pi, n)
    r = sim.read()
    hx, hy = -np.sin(sim.heading), np.cos(sim.heading)  # ahead; the left is (-hy, hx)

    def bits_at(ahead, lateral):
        x = sim.x[:, None] + ahead * hx[:, None] - hy[:, None] * lateral
        y = sim.y[:, None] + ahead * hy[:, None] + hx[:, None] * lateral
        return raster.read(x.ravel(), y.ravel()).reshape(x.shape)

    lateral = np.array(profile.sensor_lateral_m())
    line = bits_at(profile.array_ahead_of_com_m, lateral) & LINE != 0
    offset = profile.marker_sensor_offset_m
    marker = bits_at(profile.marker_ahead_of_com_m, np.array([offset, -offset])) & MARKER != 0
    assert line.any() and (~line).any() and marker.any()  # the test sees both values
    assert (r.sensors == line).all()
    assert (r.markers == marker).all()
    assert not r.sensors[-2:].any() and not r.markers[-2:].any()


def test_heading_turns_the_line_across_the_array(profile):
    sim = BatchSim(profile, straight_track(), n=1)
    sim.x[:], sim.y[:] = 0.0, 0.5
    sim.heading[:] = math.radians(10)  # turned left: the line runs to the right of the array
    r = sim.read()
    on = np.nonzero(r.sensors[0])[0]
    # the array centre is 0.1 m ahead of M: 17.4 mm left of the line
    assert on.min() > 16 and on.mean() == pytest.approx(15.5 + 17.6 / 5, abs=0.6)


def test_start_places_the_array_just_past_the_start_marker(profile):
    track = resolve_track("paper-train")
    sim = BatchSim(profile, track, n=2)
    r = sim.reset(np.ones(2, bool), np.array([False, True]))
    assert not r.markers.any()
    assert r.sensors[:, 14:18].all()
    # progress is the array's, 30 mm past the line; M is 0.1 m behind it
    assert r.progress_m == pytest.approx(0.03, abs=1e-3)
    assert (r.y[0], r.y[1]) == pytest.approx((-0.07, 0.07), abs=1e-9)


# paper-real slides out of paper-complex's 0.25-0.3 m curves at full base duty
# (docs/model.md), so there it drives at the default 0.6; its kinematics
# field is unused (the dynamics move it), so it runs once per direction.
@pytest.mark.parametrize(
    "robot, model, base",
    [("paper", "exact", 1.0), ("paper", "paper", 1.0), ("paper-real", "exact", 0.6)],
)
@pytest.mark.parametrize("reverse", [False, True])
def test_run_counts_every_marker_and_agrees_with_ground_truth(robot, model, base, reverse):
    profile = replace(resolve_profile(robot), kinematics=model)
    track = resolve_track("paper-complex")
    device = SimDevice(profile, track)
    device.open()
    rules = EpisodeRules.for_run(track, profile, judge="markers")
    trail = []
    result = run_episode(
        device,
        make_pd(profile.ts_s, base=base),
        rules,
        ArrayGeometry.of(profile),
        reverse,
        3,
        "",
        on_frame=lambda f, c, s, r: c is not None and trail.append(f.truth.progress_m),
    )
    assert result.end == "complete" and result.segments == 32
    # completion is declared from markers alone; the true progress agrees:
    # the array has just reached the start line again (the marker's rising
    # edge comes half a marker, 20 mm, before the line itself)
    assert trail[-1] == pytest.approx(track.length_m, abs=0.03)
    assert np.all(np.diff(trail) > -1e-9)  # never drove backwards
    assert result.time_s == pytest.approx(result.steps * profile.ts_s)


def test_batch_runner_matches_the_device_loop(profile):
    """One rule set, two loops: the batched fast path gives the device loop's numbers."""
    track = resolve_track("paper-train")
    rules = EpisodeRules.for_run(track, profile)
    sim = BatchSim(profile, track, n=2)
    batch = run_batch(sim, make_p(profile.ts_s, n=2), rules, np.array([False, True]))
    device = SimDevice(profile, track)
    device.open()
    for i, reverse in enumerate([False, True]):
        one = run_episode(
            device, make_p(profile.ts_s), rules, ArrayGeometry.of(profile), reverse, 0, ""
        )
        assert one.segments == batch.segments[i] == 8
        assert one.time_s == pytest.approx(batch.time_s[i], abs=1e-12)
        assert one.total_reward == pytest.approx(batch.total_reward[i], rel=1e-9)
        assert batch.end[i] == COMPLETE


def test_noise_is_seeded(profile):
    noisy = replace(profile, wheel_slip=0.05, sensor_flip=0.01, motor_lag_s=0.03)
    track = straight_track()

    def drive(seed):
        dev = SimDevice(noisy, track)
        dev.open()
        dev.start_episode(False, seed)
        frames = [dev.exchange(MotorCommand(k, 0.5, 0.5)) for k in range(50)]
        return [(f.sensors, f.truth.x, f.truth.y) for f in frames]

    assert drive(7) == drive(7)
    assert drive(7) != drive(8)


def test_motor_lag_is_first_order(profile):
    lagged = replace(profile, motor_lag_s=0.05)
    sim = BatchSim(lagged, straight_track(), n=1)
    for _ in range(5):  # 5 Ts = 0.05 s = one time constant
        sim.step(np.ones(1), np.ones(1))
    assert sim.w_left[0] / profile.max_wheel_speed_rad_s == pytest.approx(1 - math.exp(-1))


def _wheel_speeds(profile, duties: list[float]) -> list[float]:
    """The left wheel's speed after each step, in fractions of the top speed."""
    sim = BatchSim(profile, straight_track(), n=1)
    out = []
    for d in duties:
        sim.step(np.array([d]), np.array([d]))
        out.append(sim.w_left[0] / profile.max_wheel_speed_rad_s)
    return out


def test_latency_delays_every_command_by_whole_periods_and_blends_a_fraction(profile):
    # ideal motors, no lag: a wheel's speed is the duty acting in that period
    steps = [1.0, 1.0, 1.0, 0.5, 0.5, 0.5]
    assert _wheel_speeds(profile, steps) == pytest.approx(steps)
    # 20 ms at Ts = 10 ms: each duty acts two periods later; before it, nothing
    late = replace(profile, latency_s=0.020)
    assert _wheel_speeds(late, steps) == pytest.approx([0, 0, 1, 1, 1, 0.5])
    # 15 ms: one period late, and half of the period after the one before it
    # (0.5 x 0 + 0.5 x 1, then 1, then 0.5 x 1 + 0.5 x 0.5 ...)
    half = replace(profile, latency_s=0.015)
    assert _wheel_speeds(half, steps) == pytest.approx([0, 0.5, 1, 1, 0.75, 0.5])


def test_latency_starts_afresh_at_every_start(profile):
    sim = BatchSim(replace(profile, latency_s=0.020), straight_track(), n=1)
    for _ in range(4):
        sim.step(np.ones(1), np.ones(1))
    sim.reset(np.ones(1, bool), np.zeros(1, bool))
    sim.step(np.ones(1), np.ones(1))  # the duties sent before the reset are gone
    assert sim.w_left[0] == 0.0


def test_latency_applies_the_dead_band_and_the_gains_to_each_command(profile):
    # a dead band of 0.3 and a mismatch of 0.2 (left x 1.1): the blend of 0.2
    # (below the band: 0) and 1.0 (x 1.1) over half a period each is 0.55
    robot = replace(profile, latency_s=0.005, dead_band=0.3, gain_mismatch=0.2)
    assert _wheel_speeds(robot, [0.2, 1.0])[1] == pytest.approx(0.55)


@pytest.mark.parametrize("robot", ["paper", "paper-real"])
def test_stop_zeroes_the_wheels(robot):
    profile = resolve_profile(robot)
    if not profile.dynamic:
        profile = replace(profile, motor_lag_s=0.05)
    dev = SimDevice(profile, straight_track())
    dev.open()
    dev.start_episode(False, 0)
    dev.exchange(MotorCommand(1, 1.0, 1.0))
    dev.stop()
    s = dev.sim.state
    assert s.w_left[0] == 0 and s.w_right[0] == 0
    assert s.vx[0] == 0 and s.vy[0] == 0 and s.omega[0] == 0


def test_an_open_track_is_driven_end_to_end(profile):
    from devices.world.tracks.geometry import Pose, Segment, Track

    track = Track(
        "open",
        "",
        (Segment("straight", 2.0), Segment("straight", 1.0)),
        Pose(0.0, 0.0, 0.0),
        closed=False,
        time_limit_s=10.0,
    )
    rules = EpisodeRules.for_run(track, profile)
    res = run_batch(
        BatchSim(profile, track, n=2), make_pd(profile.ts_s, n=2), rules, np.array([False, True])
    )
    assert res.end.tolist() == [COMPLETE, COMPLETE] and res.segments.tolist() == [2, 2]
