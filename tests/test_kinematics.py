"""Hand-worked cases for both kinematic models (devices/world/sim/kinematics.py).

Every expected number is derived here, by hand in the comments and by
independent geometry in the code (rotating points about a wheel or the ICC);
nothing is taken from the code under test. docs/model.md explains the models
and tabulates how far `paper` departs from `exact`.

Conventions: heading delta from +y, counter-clockwise positive; forward unit
vector h(delta) = (-sin delta, cos delta); right unit vector (cos delta,
sin delta), left = -right. M is d ahead of the axle midpoint P: P = M - d h.

Default geometry (devices/world/profiles/builtin/paper.toml), used throughout:
    a = 0.25 m (track), d = 0.10 m, r = 0.025 m, Ts = 0.01 s,
    w_max = 600 RPM = 10 rev/s = 20 pi rad/s = 62.8319 rad/s,
    v_max = r w_max = 0.5 pi m/s = 1.5708 m/s, v_max Ts = 5 pi mm = 15.708 mm.
"""

import math

import numpy as np
import pytest

from devices.world.profiles import default_profile
from devices.world.sim.kinematics import Geometry, exact_step, paper_step

A, D, R, TS = 0.25, 0.10, 0.025, 0.01
W = 20 * math.pi  # 600 RPM in rad/s
G = Geometry(track_m=A, com_ahead_m=D, wheel_radius_m=R)
MODELS = [exact_step, paper_step]


def step(model, x, y, delta, wl, wr, ts=TS):
    """One step of one robot, as floats."""
    out = model(
        np.array([x], float),
        np.array([y], float),
        np.array([delta], float),
        np.array([wl], float),
        np.array([wr], float),
        G,
        ts,
    )
    return tuple(float(v[0]) for v in out)


def run(model, x, y, delta, wl, wr, steps, ts=TS):
    """Poses (steps + 1, 3) of M from the given start with constant wheel speeds."""
    poses = [(x, y, delta)]
    for _ in range(steps):
        poses.append(step(model, *poses[-1], wl, wr, ts))
    return np.array(poses)


def fwd(delta):
    return np.array([-math.sin(delta), math.cos(delta)])


def right(delta):
    return np.array([math.cos(delta), math.sin(delta)])


def axle(x, y, delta):
    """The axle midpoint P of a robot whose M is at (x, y)."""
    return np.array([x, y]) - D * fwd(delta)


def rotate_about(p, centre, angle):
    """Rotate point p counter-clockwise by angle about centre."""
    c, s = math.cos(angle), math.sin(angle)
    q = np.asarray(p, float) - centre
    return centre + np.array([c * q[0] - s * q[1], s * q[0] + c * q[1]])


def test_hand_numbers_are_the_default_profile():
    p = default_profile()
    assert (p.width_m, p.com_ahead_of_axle_m, p.wheel_radius_m, p.ts_s) == pytest.approx(
        (A, D, R, TS), abs=1e-12
    )
    assert p.max_wheel_speed_rad_s == pytest.approx(W, abs=1e-12)


# -- straight line ---------------------------------------------------------


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("delta", [0.0, math.pi / 6, math.pi / 2, -2.0, math.pi])
@pytest.mark.parametrize("w", [W, 0.3 * W, -W])
def test_straight_moves_v_ts_along_the_heading(model, delta, w):
    # Equal wheels: v = r w, no turn. At w = W, v Ts = 0.025 * 20 pi * 0.01
    # = 5 pi mm = 15.708 mm; at 0.3 W, 4.712 mm; at -W, 15.708 mm backwards.
    v_ts = R * w * TS
    if w == W:
        assert v_ts == pytest.approx(0.015707963267948967, abs=1e-15)
    x0, y0 = 0.3, -1.2
    x, y, h = step(model, x0, y0, delta, w, w)
    assert x == pytest.approx(x0 - math.sin(delta) * v_ts, abs=1e-15)
    assert y == pytest.approx(y0 + math.cos(delta) * v_ts, abs=1e-15)
    assert h == delta


def test_both_models_agree_exactly_on_a_straight():
    x, y, h = np.linspace(-1, 1, 7), np.linspace(2, -2, 7), np.linspace(-3, 3, 7)
    w = np.linspace(-W, W, 7)
    for a_, b_ in zip(exact_step(x, y, h, w, w, G, TS), paper_step(x, y, h, w, w, G, TS)):
        np.testing.assert_allclose(a_, b_, rtol=0, atol=1e-15)


# -- spin in place -----------------------------------------------------------
# w_l = -w_r = -W: v = 0, theta = r (w_r - w_l) / a Ts = 2 r W Ts / a
#   = 2 * 0.025 * 20 pi * 0.01 / 0.25 = 0.04 pi = 0.125664 rad = 7.2 deg per step,
#   so 50 steps make exactly one turn.
SPIN = 0.04 * math.pi


@pytest.mark.parametrize("model", MODELS)
def test_spin_turns_2_r_w_over_a_per_step(model):
    assert step(model, 0.0, 0.0, 0.3, -W, W)[2] == pytest.approx(0.3 + SPIN, abs=1e-15)
    assert step(model, 0.0, 0.0, 0.3, W, -W)[2] == pytest.approx(0.3 - SPIN, abs=1e-15)
    assert math.degrees(SPIN) == pytest.approx(7.2, abs=1e-12)


def test_exact_spin_turns_about_the_axle_midpoint():
    # The axle midpoint P stays put and M = P + d h(delta) swings on a circle of
    # radius d: the chord per step is 2 d sin(theta/2) = 0.2 sin(0.02 pi)
    # = 0.2 * 0.0627905 = 12.558 mm.
    x0, y0, d0 = 0.5, 0.25, -0.7
    p0 = axle(x0, y0, d0)
    poses = run(exact_step, x0, y0, d0, -W, W, 50)
    for k, (x, y, h) in enumerate(poses):
        assert h == pytest.approx(d0 + k * SPIN, abs=1e-13)
        np.testing.assert_allclose(axle(x, y, h), p0, rtol=0, atol=1e-14)
        np.testing.assert_allclose([x, y], p0 + D * fwd(d0 + k * SPIN), rtol=0, atol=1e-14)
    chord = math.hypot(poses[1, 0] - x0, poses[1, 1] - y0)
    assert chord == pytest.approx(0.012558103905862676, abs=1e-15)
    # half a turn: M is on the far side of P, 2 d = 0.2 m from the start; a full turn: back.
    assert math.hypot(poses[25, 0] - x0, poses[25, 1] - y0) == pytest.approx(0.2, abs=1e-13)
    assert math.hypot(poses[50, 0] - x0, poses[50, 1] - y0) == pytest.approx(0.0, abs=1e-13)


def test_paper_spin_turns_about_m_itself():
    # Eqs (16)-(21): w_rt = 0, so G = d and x_Rot = y_Rot = 0: M does not move.
    for k, (x, y, h) in enumerate(run(paper_step, 0.5, 0.25, -0.7, -W, W, 50)):
        assert (x, y) == pytest.approx((0.5, 0.25), abs=1e-15)
        assert h == pytest.approx(-0.7 + k * SPIN, abs=1e-13)


def test_paper_unequal_opposite_wheels_spin_plus_pivot():
    # w_l = -W/2, w_r = W: w_trn = W/2 spins M in place by 2 r (W/2) Ts / a
    # = 0.02 pi, and the residual W - W/2 pivots about the (slower) left wheel by
    # r (W/2) Ts / a = 0.01 pi. The spin moves nothing, so M lands exactly where
    # a pivot (w_l = 0, w_r = W/2) puts it; the heading changes by
    # r (w_r - w_l) Ts / a = 1.5 * 0.02 pi = 0.03 pi, as in the exact model.
    x, y, h = step(paper_step, 0.1, 0.2, 0.4, -0.5 * W, W)
    xp, yp, hp = step(paper_step, 0.1, 0.2, 0.4, 0.0, 0.5 * W)
    assert (x, y) == pytest.approx((xp, yp), abs=1e-15)
    assert h == pytest.approx(0.4 + 0.03 * math.pi, abs=1e-15)
    assert hp == pytest.approx(0.4 + 0.01 * math.pi, abs=1e-15)


# -- pivot about a stopped wheel ---------------------------------------------
# w_l = 0, w_r = W: the right wheel runs r W Ts = 15.708 mm on a circle of
# radius a about the left wheel: theta = r W Ts / a = 0.02 pi = 0.0628319 rad
# = 3.6 deg per step (100 steps = one turn). M is c = sqrt((a/2)^2 + d^2)
# = sqrt(0.015625 + 0.01) = 0.1600781 m from the left wheel, so its chord per
# step is 2 c sin(theta/2) = 0.3201562 * 0.0314108 = 10.0563 mm.
PIVOT = 0.02 * math.pi
C = math.hypot(A / 2, D)


def left_wheel(x, y, delta):
    return axle(x, y, delta) - 0.5 * A * right(delta)


def right_wheel(x, y, delta):
    return axle(x, y, delta) + 0.5 * A * right(delta)


def test_exact_pivot_turns_about_the_stopped_wheel():
    x0, y0, d0 = -0.2, 0.4, 1.1
    lw = left_wheel(x0, y0, d0)
    poses = run(exact_step, x0, y0, d0, 0.0, W, 100)
    for k, (x, y, h) in enumerate(poses):
        assert h == pytest.approx(d0 + k * PIVOT, abs=1e-13)
        np.testing.assert_allclose(
            [x, y], rotate_about([x0, y0], lw, k * PIVOT), rtol=0, atol=1e-14
        )
        np.testing.assert_allclose(left_wheel(x, y, h), lw, rtol=0, atol=1e-14)
    assert C == pytest.approx(0.16007810593582122, abs=1e-15)
    assert math.hypot(poses[1, 0] - x0, poses[1, 1] - y0) == pytest.approx(
        0.010056349638466357, abs=1e-15
    )
    assert np.allclose(poses[100, :2], [x0, y0], rtol=0, atol=1e-13)  # one full turn


def test_exact_pivot_about_the_right_wheel_turns_clockwise():
    x0, y0, d0 = 0.0, 0.0, -0.4
    rw = right_wheel(x0, y0, d0)
    x, y, h = step(exact_step, x0, y0, d0, W, 0.0)
    assert h == pytest.approx(d0 - PIVOT, abs=1e-15)
    np.testing.assert_allclose([x, y], rotate_about([x0, y0], rw, -PIVOT), rtol=0, atol=1e-15)


def exact_pivot_error(w_fast, ts):
    """|paper - exact| after one pivot about the stopped left wheel, from geometry.

    Both put M' at the same distance G from the old axle midpoint P (eq 9 is
    the law of cosines in the triangle left wheel - P - M'), so the error is
    the chord 2 G sin(|beta - alpha| / 2) between the true bearing beta of M'
    from P and the bearing alpha that eqs (10)-(11) give it.
    """
    alpha = R * w_fast * ts / A
    gamma = math.atan2(2 * D, A)
    tx, ty = -A / 2 + C * math.cos(gamma + alpha), C * math.sin(gamma + alpha)  # M' - P
    beta = math.atan2(-tx, ty)
    return 2 * math.hypot(tx, ty) * math.sin(abs(beta - alpha) / 2)


@pytest.mark.parametrize("w", [W, -W])
def test_paper_pivot_heading_is_exact_and_g_is_the_true_distance(w):
    x0, y0, d0 = 0.3, -0.1, 0.8
    xe, ye, he = step(exact_step, x0, y0, d0, 0.0, w)
    xp, yp, hp = step(paper_step, x0, y0, d0, 0.0, w)
    assert hp == he == pytest.approx(d0 + math.copysign(PIVOT, w), abs=1e-15)
    p0 = axle(x0, y0, d0)
    assert math.dist((xp, yp), p0) == pytest.approx(math.dist((xe, ye), p0), abs=1e-15)
    assert math.dist((xp, yp), (xe, ye)) == pytest.approx(exact_pivot_error(w, TS), rel=1e-9)


def test_paper_pivot_error_is_second_order_in_ts():
    # Per step the paper's M' is rotated about P by alpha where the truth is
    # beta = alpha - a alpha^2 / (4 d) + O(alpha^3) (expand tan beta = (d sin a
    # + (a/2)(1 - cos a)) / (d cos a + (a/2) sin a)); at radius G ~ d that is
    # e = a alpha^2 / 4 = (r W Ts)^2 / (4 a) = (0.015708 m)^2 / 1 m = 0.24674 mm
    # at Ts = 10 ms, and it quarters each time Ts halves.
    errors = []
    for ts in [0.01, 0.005, 0.0025, 0.00125]:
        xe, ye, _ = step(exact_step, 0.0, 0.0, 0.0, 0.0, W, ts)
        xp, yp, _ = step(paper_step, 0.0, 0.0, 0.0, 0.0, W, ts)
        errors.append(math.hypot(xp - xe, yp - ye))
        assert errors[-1] == pytest.approx((R * W * ts) ** 2 / (4 * A), rel=1e-3)
    assert errors[0] == pytest.approx(0.2467e-3, abs=0.001e-3)
    for coarse, fine in zip(errors, errors[1:]):
        assert coarse / fine == pytest.approx(4.0, abs=0.01)


# The same expansion for a general forward step, 0 <= w_l <= w_r: the paper's
# straight part s = r w_l Ts then an exact pivot by alpha = r (w_r - w_l) Ts / a
# about the left wheel would leave P (R - a/2)(1 - cos alpha) ~ s alpha / 2 to
# the right of the true arc (R alpha = s + a alpha / 2), while eqs (10)-(11)
# move M a alpha^2 / 4 to the left: net, to second order and purely sideways,
#     e = s alpha / 2 - a alpha^2 / 4 = r^2 Ts^2 (w_r - w_l)(3 w_l - w_r) / (4 a)
# to the right (negative: left). Pivot (w_l = 0): -0.24674 mm; arc w_l = W/2:
# +(r W Ts / 2)^2 / (4 a) = +0.061685 mm; w_l = 3 W / 4: +0.077106 mm; and
# w_l = W/3 cancels. Mirror for w_l > w_r; backward steps (both speeds
# negated) have the same lateral error, since s alpha and alpha^2 keep their sign.
def lateral_error(wl, wr, ts=TS):
    slow, fast = sorted((abs(wl), abs(wr)))
    e = R * R * ts * ts * (fast - slow) * (3 * slow - fast) / (4 * A)
    return e if abs(wr) >= abs(wl) else -e


@pytest.mark.parametrize(
    "wl, wr, mm",
    [
        (0.0, W, -0.24674),
        (0.5 * W, W, 0.061685),
        (0.75 * W, W, 0.077106),
        (W, 0.5 * W, -0.061685),
        (W, 0.0, 0.24674),
        (-0.5 * W, -W, 0.061685),
        (0.0, -W, -0.24674),
        (-W, 0.0, 0.24674),
    ],
)
def test_paper_forward_and_backward_error_is_the_hand_derived_sideways_drift(wl, wr, mm):
    assert lateral_error(wl, wr) * 1e3 == pytest.approx(mm, abs=1e-6)
    delta = 0.6
    xe, ye, he = step(exact_step, 0.0, 0.0, delta, wl, wr)
    xp, yp, hp = step(paper_step, 0.0, 0.0, delta, wl, wr)
    assert hp == pytest.approx(he, abs=1e-15)
    err = np.array([xp - xe, yp - ye])
    # sideways to 1 % (relative corrections are O(alpha) ~ 0.03 or smaller);
    # along the heading only third order, under 0.02 mm here
    assert err @ right(delta) == pytest.approx(lateral_error(wl, wr), rel=0.01)
    assert abs(err @ fwd(delta)) < 2e-5


def test_paper_error_cancels_at_second_order_when_w_r_is_three_w_l():
    errors = []
    for ts in [0.01, 0.005]:
        xe, ye, _ = step(exact_step, 0.0, 0.0, 0.0, W / 3, W, ts)
        xp, yp, _ = step(paper_step, 0.0, 0.0, 0.0, W / 3, W, ts)
        errors.append(math.hypot(xp - xe, yp - ye))
    assert errors[0] < 0.02 * 0.24674e-3  # far under the pivot's 0.247 mm
    assert errors[0] / errors[1] == pytest.approx(8.0, abs=0.3)  # third order


# -- constant-radius arc -----------------------------------------------------
# w_l = W/2, w_r = W: v = r (w_l + w_r) / 2 = 0.75 r W = 1.1781 m/s,
# theta = r (w_r - w_l) Ts / a = 0.01 pi = 0.0314159 rad = 1.8 deg per step,
# R = a/2 (w_r + w_l) / (w_r - w_l) = 0.125 * 1.5 / 0.5 = 0.375 m
# (check: R theta = 0.375 * 0.0314159 = 11.781 mm = v Ts). The ICC is R to the
# left of P; 100 steps make half a turn, which puts P 2R = 0.75 m to the left.
ARC_THETA = 0.01 * math.pi
ARC_R = 0.375


def test_exact_arc_keeps_the_axle_on_the_circle():
    x0, y0, d0 = 1.0, -0.5, 0.25
    p0 = axle(x0, y0, d0)
    icc = p0 - ARC_R * right(d0)
    assert ARC_R == pytest.approx(A / 2 * 1.5 / 0.5, abs=1e-15)
    poses = run(exact_step, x0, y0, d0, 0.5 * W, W, 200)
    for k, (x, y, h) in enumerate(poses):
        p = axle(x, y, h)
        assert math.dist(p, icc) == pytest.approx(ARC_R, abs=1e-12)
        np.testing.assert_allclose(p, rotate_about(p0, icc, k * ARC_THETA), rtol=0, atol=1e-12)
        assert h == pytest.approx(d0 + k * ARC_THETA, abs=1e-12)
    np.testing.assert_allclose(axle(*poses[100]), p0 - 2 * ARC_R * right(d0), rtol=0, atol=1e-12)


def test_paper_arc_drift_from_the_circle():
    # Each paper step is the same rigid motion in the robot frame, so M goes
    # round a circle too, with the same turn per step but a centre displaced by
    # |e| / (2 sin(theta/2)) with e = +0.061685 mm (sideways, see above):
    # 6.1685e-5 / (2 sin(0.005 pi)) = 6.1685e-5 / 0.0314146 = 1.9636 mm, forward
    # of the ICC in the start frame. The axle therefore drifts outside the
    # exact circle by up to 1.964 mm (a quarter turn, 50 steps), is back on it
    # after half a turn (100 steps) but 2 * 1.9636 = 3.927 mm behind the exact
    # robot, and never departs by more than that: the drift does not grow.
    x0, y0, d0 = 1.0, -0.5, 0.25
    icc = axle(x0, y0, d0) - ARC_R * right(d0)
    shift = lateral_error(0.5 * W, W) / (2 * math.sin(ARC_THETA / 2))
    assert shift == pytest.approx(1.9636e-3, abs=0.0001e-3)
    paper = run(paper_step, x0, y0, d0, 0.5 * W, W, 200)
    exact = run(exact_step, x0, y0, d0, 0.5 * W, W, 200)
    drift = np.array([math.dist(axle(*pose), icc) - ARC_R for pose in paper])
    np.testing.assert_allclose(paper[:, 2], exact[:, 2], rtol=0, atol=1e-12)
    assert drift[0] == pytest.approx(0.0, abs=1e-15)
    # to leading order; the centre also sits |shift| sin(theta/2) = 0.03 mm
    # sideways (the inverse of I - rotation(theta) turns e by 90 deg - theta/2)
    # and e has a third-order part along the heading, which lower the peak ~2 %
    assert drift.max() == pytest.approx(shift, rel=0.03)
    assert 45 <= int(np.argmax(drift)) <= 55
    # half a turn: back on the circle but for twice that sideways part, ~0.1 mm
    assert abs(drift[100]) < 0.06 * shift
    gap = np.hypot(paper[:, 0] - exact[:, 0], paper[:, 1] - exact[:, 1])
    assert gap[100] == pytest.approx(2 * shift, rel=0.02)
    assert gap.max() == pytest.approx(2 * shift, rel=0.02)
    assert gap[200] < 0.02 * shift  # a full turn: back together


# -- arrays, symmetry, reversal ----------------------------------------------


def random_batch(n=64, seed=7):
    rng = np.random.default_rng(seed)
    wl = rng.uniform(-W, W, n)
    wr = rng.uniform(-W, W, n)
    # the special cases: stopped wheels, equal, opposite, ties of magnitude
    wl[:8] = [0.0, W, -W, 0.0, 0.5 * W, -0.3 * W, 0.0, W]
    wr[:8] = [W, W, W, 0.0, -0.5 * W, 0.3 * W, -W, 0.0]
    x, y = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n)
    delta = rng.uniform(-math.pi, math.pi, n)
    return x, y, delta, wl, wr


@pytest.mark.parametrize("model", MODELS)
def test_a_batch_equals_single_calls(model):
    x, y, delta, wl, wr = random_batch()
    bx, by, bh = model(x, y, delta, wl, wr, G, TS)
    assert bx.shape == by.shape == bh.shape == (64,)
    for i in range(64):
        sx, sy, sh = model(
            x[i : i + 1], y[i : i + 1], delta[i : i + 1], wl[i : i + 1], wr[i : i + 1], G, TS
        )
        assert (bx[i], by[i], bh[i]) == pytest.approx((sx[0], sy[0], sh[0]), rel=0, abs=1e-15)


def test_paper_heading_equals_the_exact_heading_for_every_input():
    # eqs (15)/(21) with our reading of (16)-(17) give r (w_r - w_l) Ts / a always
    x, y, delta, wl, wr = random_batch()
    he = exact_step(x, y, delta, wl, wr, G, TS)[2]
    hp = paper_step(x, y, delta, wl, wr, G, TS)[2]
    np.testing.assert_allclose(he, delta + R * (wr - wl) * TS / A, rtol=0, atol=1e-15)
    np.testing.assert_allclose(hp, he, rtol=0, atol=1e-15)


@pytest.mark.parametrize("model", MODELS)
def test_swapping_the_wheels_mirrors_the_motion(model):
    # Mirror in the y axis: (x, y, delta) -> (-x, y, -delta), left <-> right.
    x, y, delta, wl, wr = random_batch()
    nx, ny, nh = model(x, y, delta, wl, wr, G, TS)
    mx, my, mh = model(-x, y, -delta, wr, wl, G, TS)
    np.testing.assert_allclose(mx, -nx, rtol=0, atol=1e-15)
    np.testing.assert_allclose(my, ny, rtol=0, atol=1e-15)
    np.testing.assert_allclose(mh, -nh, rtol=0, atol=1e-15)


def test_exact_is_time_reversible():
    x, y, delta, wl, wr = random_batch()
    x1, y1, h1 = exact_step(x, y, delta, wl, wr, G, TS)
    assert np.abs(np.hypot(x1 - x, y1 - y)).max() > 0.005  # it did move
    x2, y2, h2 = exact_step(x1, y1, h1, -wl, -wr, G, TS)
    np.testing.assert_allclose(x2, x, rtol=0, atol=1e-14)
    np.testing.assert_allclose(y2, y, rtol=0, atol=1e-14)
    np.testing.assert_allclose(h2, delta, rtol=0, atol=1e-14)


def test_paper_backward_pivot_about_the_stopped_wheel():
    # w_l = 0, w_r = -W: the right wheel runs 15.708 mm backwards and the robot
    # turns clockwise by 0.02 pi about the left wheel L = (-0.125, -0.1) (start
    # at the origin, heading 0). The truth rotates M - L = (0.125, 0.1) by
    # -0.0628319: (0.125 cos + 0.1 sin, 0.1 cos - 0.125 sin) = (0.131032,
    # 0.091954), so M' = (6.032, -8.046) mm: right and back. The paper mirrors
    # eq (6) with alpha = -0.02 pi: G = sqrt(a^2/4 + c^2 - a c cos(gamma + alpha))
    # = 0.092152 m (~ d + a alpha / 2 = 0.092146), the same distance from P as
    # the truth, and the same second-order error a alpha^2 / 4 = 0.2467 mm as forward.
    xp, yp, hp = step(paper_step, 0.0, 0.0, 0.0, 0.0, -W)
    truth = rotate_about([0.0, 0.0], left_wheel(0.0, 0.0, 0.0), -PIVOT)
    np.testing.assert_allclose(truth, [0.006032, -0.008046], rtol=0, atol=1e-6)
    assert hp == pytest.approx(-PIVOT, abs=1e-15)
    assert math.dist((xp, yp), (0.0, -D)) == pytest.approx(0.092152, abs=1e-6)
    assert math.dist((xp, yp), truth) == pytest.approx(exact_pivot_error(-W, TS), rel=1e-9)
    assert math.dist((xp, yp), truth) == pytest.approx(0.2467e-3, abs=0.001e-3)


@pytest.mark.parametrize("model", MODELS)
def test_backward_straight_then_forward_returns(model):
    x1, y1, h1 = step(model, 0.2, 0.3, 2.0, -W, -W)
    assert math.dist((x1, y1), (0.2, 0.3)) == pytest.approx(R * W * TS, abs=1e-15)
    assert (x1 - 0.2, y1 - 0.3) == pytest.approx(tuple(-R * W * TS * fwd(2.0)), abs=1e-15)
    assert step(model, x1, y1, h1, W, W) == pytest.approx((0.2, 0.3, 2.0), abs=1e-15)


@pytest.mark.parametrize("wl, wr", [(0.0, W), (0.5 * W, W), (W, 0.2 * W)])
def test_paper_is_not_time_reversible_but_nearly(wl, wr):
    # Forward then backward: the heading returns exactly, but both steps drift
    # sideways by the same e to the same side (see above), so M ends about 2 |e|
    # from where it started instead of cancelling.
    x1, y1, h1 = step(paper_step, 0.0, 0.0, 0.0, wl, wr)
    x2, y2, h2 = step(paper_step, x1, y1, h1, -wl, -wr)
    assert h2 == pytest.approx(0.0, abs=1e-15)
    assert math.hypot(x2, y2) == pytest.approx(2 * abs(lateral_error(wl, wr)), rel=0.08)
