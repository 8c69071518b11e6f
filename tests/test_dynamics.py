"""Hand-worked cases of the rigid-body dynamics (devices/world/sim/dynamics.py).

Every expected number is derived in the comments from the profile's values
and elementary mechanics; tolerances state what the integration (one step
of h = 10 ms per sample for paper-real) is allowed to add.
"""

import math
from dataclasses import replace

import numpy as np
import pytest
from conftest import straight_track

from devices.world.profiles import GRAVITY_M_S2 as G, resolve_profile
from devices.world.sim.batch import BatchSim


def quiet(profile, **changes):
    """The profile with its noise off (the cases are deterministic by hand)."""
    return replace(profile, wheel_slip=0.0, sensor_flip=0.0, **changes)


def unsupported(profile, **changes):
    """The profile without its front support and load transfer: the wheels
    carry the whole weight (a profile without [support]), for the cases
    that isolate the motors."""
    return replace(
        profile,
        support="none",
        support_ahead_of_axle_m=0.0,
        skid_mu=0.0,
        com_height_m=0.0,
        **changes,
    )


@pytest.fixture(scope="module")
def real():
    return quiet(resolve_profile("paper-real"))


def circumradius(p1, p2, p3) -> float:
    a, b, c = (math.dist(p1, p2), math.dist(p2, p3), math.dist(p3, p1))
    area2 = abs((p2[0] - p1[0]) * (p3[1] - p1[1]) - (p3[0] - p1[0]) * (p2[1] - p1[1]))
    return a * b * c / (2 * area2)


def drive_circle(profile, radius: float, speed: float, seconds: float = 2.0):
    """Start M on a left circle of `radius` at `speed` (its steady motion), hold
    the wheel speeds of that circle, and return M's positions every sample.

    With M on the axle (d = 0), M is P: the wheels a/2 either side run at
    omega (R -+ a/2) / r with omega = v / R."""
    assert profile.com_ahead_of_axle_m == 0
    a, r, w_max = profile.width_m, profile.wheel_radius_m, profile.max_wheel_speed_rad_s
    omega = speed / radius
    duty_l = omega * (radius - a / 2) / r / w_max
    duty_r = omega * (radius + a / 2) / r / w_max
    assert max(duty_l, duty_r) <= 1.0
    sim = BatchSim(profile, straight_track(20.0), n=1)
    s = sim.state
    s.x[:], s.y[:], s.heading[:] = 0.0, 0.0, 0.0  # facing +y; centre at (-R, 0)
    s.vx[:], s.vy[:], s.omega[:] = 0.0, speed, omega
    s.w_left[:], s.w_right[:] = duty_l * w_max, duty_r * w_max
    path = []
    for _ in range(int(round(seconds / profile.ts_s))):
        sim.step(np.full(1, duty_l), np.full(1, duty_r))
        path.append((float(s.x[0]), float(s.y[0])))
    return path


# Ideal motors (the wheel speeds are exactly the commanded ones), tyres of
# mu = 0.8, M on the axle so that the only force the wheels carry is the
# centripetal one, m v^2 / R, and the skid none (its load is m g d / d_s = 0).
# The curve moves load to the outer wheel (m h v^2 / (R a)), but the sideways
# impulse is shared in proportion to the loads, so both wheels reach their
# friction circles together: the robot holds while v^2 / R < mu g. On R =
# 0.25 m that is v < sqrt(0.8 g 0.25) = 1.4007 m/s; max_rpm is doubled so the
# outer wheel's duty stays below 1.
@pytest.fixture(scope="module")
def gripping():
    return quiet(
        resolve_profile("paper-real"),
        motor_model="ideal",
        max_rpm=1200.0,
        com_ahead_of_axle_m=0.0,
        dead_band=0.0,
        gain_mismatch=0.0,
    )


def test_below_the_friction_limit_the_robot_holds_its_circle(gripping):
    radius = 0.25
    v = 0.9 * math.sqrt(gripping.mu * G * radius)  # lateral acceleration 0.81 mu g
    path = drive_circle(gripping, radius, v)
    # While the wheels grip, the body velocities and the yaw rate are those of
    # the circle at every kick (the grip's impulse turns the velocity by exactly
    # omega h), and each drift moves M along the arc of constant body velocities:
    # the circle itself, whatever h. Only rounding remains, about 1e-16 of R per
    # step over 200 steps: well inside 1e-9 of R (0.25 nm). The symplectic
    # Euler step it replaced, moving along the chord of the new heading, put M
    # v h / 2 off the circle (1.6 mm at h = 2.5 ms), which this would catch.
    assert circumradius(path[99], path[149], path[199]) == pytest.approx(radius, rel=1e-9)
    assert all(abs(math.dist(p, (-radius, 0.0)) - radius) < 1e-9 * radius for p in path)


def test_above_the_friction_limit_the_robot_slides_out(gripping):
    radius = 0.25
    v = 1.1 * math.sqrt(gripping.mu * G * radius)  # asks for 1.21 mu g
    path = drive_circle(gripping, radius, v)
    # The wheels can only supply mu g of the 1.21 mu g the circle needs, so the
    # path bends less than the circle: its curvature is at most mu g / v^2, a
    # radius of at least 1.21 R, and M drifts away from the circle's centre.
    r_path = circumradius(path[0], path[5], path[10])
    assert r_path >= 1.21 * radius * 0.99
    # the holding case stays within 1.6 mm of its circle; this one leaves it
    assert max(abs(math.dist(p, (-radius, 0.0)) - radius) for p in path) > 0.05


def test_at_the_limit_the_slide_is_sideways_with_the_heading_turning_inwards(gripping):
    """A slide is the velocity leaving the heading: the body yaws at the wheels'
    rate while its path bends less, so the velocity points outside the heading."""
    radius = 0.25
    v = 1.2 * math.sqrt(gripping.mu * G * radius)
    sim = BatchSim(gripping, straight_track(20.0), n=1)
    s = sim.state
    s.vx[:], s.vy[:], s.omega[:] = 0.0, v, v / radius
    a, r, w_max = gripping.width_m, gripping.wheel_radius_m, gripping.max_wheel_speed_rad_s
    dl, dr = (
        (v / radius) * (radius - a / 2) / r / w_max,
        (v / radius) * (radius + a / 2) / r / w_max,
    )
    s.w_left[:], s.w_right[:] = dl * w_max, dr * w_max
    for _ in range(20):
        sim.step(np.full(1, dl), np.full(1, dr))
    h = s.heading[0]
    sideways = s.vx[0] * math.cos(h) + s.vy[0] * math.sin(h)  # + to the robot's right
    assert sideways > 0.05  # drifting to the outside (right) of a left turn


def test_a_standing_start_reaches_the_speed_the_current_limit_allows(real):
    """Full duty from rest with wheels that never slip (no tyre model), and
    no skid (its drag is the case after the next).

    Per wheel, the robot's half mass acts at the rim: J_tot = m r^2 / 2 + J
    = 0.4 * 0.025^2 / 2 + 2.5e-5 = 1.5e-4 kg m^2. In stall-current units the
    current is i / i_s = 1 - c w / w0 with c = 1 - i_0 / i_s = 0.93056; the
    1 A limit is q = 1 / 1.44 = 0.69444 of it.
    Phase 1, at the limit: J_tot dw/dt = tau_s q - b w, b = tau_s (i_0 / i_s) / w0,
    until w1 = w0 (1 - q) / c = 20.631 rad/s (0.516 m/s), reached at
    t1 = -(J_tot / b) ln(1 - b w1 / (tau_s q)) = 0.04623 s; the acceleration is
    r tau_s q / J_tot = 11.34 m/s^2 (1.16 g).
    Phase 2, the back-EMF: J_tot dw/dt = tau_s (1 - w / w0), time constant
    T = J_tot w0 / tau_s = 0.09617 s; 90% of w0 at t1 + T ln((w0 - w1) / (0.1 w0))
    = 0.04623 + 0.18317 = 0.2294 s.
    """
    p = unsupported(real, mu=math.inf, dead_band=0.0, gain_mismatch=0.0)
    r, w0, m = p.wheel_radius_m, p.max_wheel_speed_rad_s, p.mass_kg
    tau_s, i_s, i_0 = p.stall_torque_nm, p.stall_current_a, p.no_load_current_a
    j_tot = m * r * r / 2 + p.wheel_inertia_kg_m2
    assert j_tot == pytest.approx(1.5e-4)
    c, q, b = 1 - i_0 / i_s, p.current_limit_a / i_s, tau_s * (i_0 / i_s) / w0
    w1 = w0 * (1 - q) / c
    t1 = -(j_tot / b) * math.log(1 - b * w1 / (tau_s * q))
    t90 = t1 + j_tot * w0 / tau_s * math.log((w0 - w1) / (0.1 * w0))
    assert (w1, t1, t90) == pytest.approx((20.631, 0.04623, 0.2294), abs=5e-4)

    sim = BatchSim(p, straight_track(5.0), n=1)
    speeds = []
    for _ in range(60):
        sim.step(np.ones(1), np.ones(1))
        speeds.append(float(sim.state.vy[0]))  # heading 0: forward is +y
    ts = p.ts_s
    # the acceleration over the first 40 ms, inside phase 1
    assert speeds[3] / (4 * ts) == pytest.approx(r * tau_s * q / j_tot, rel=0.02)
    # the crossing of 90%, interpolated between samples (sample k is at (k + 1) Ts),
    # with steps of h = Ts = 10 ms. (a) The current limit is chosen by the current
    # at each step's start, so it switches off up to one step late; the torque is
    # continuous there and the capped one exceeds the true one by
    # tau_s (c / w0) w' t after the switch (w' = 11.34 / r = 453.6 rad/s^2), which
    # over h adds tau_s c w' h^2 / (2 w0 J_tot) = 0.22 rad/s (5.5 mm/s); that
    # decays by exp(-(t90 - t1) / T) = 0.149 to 0.8 mm/s at t90, where the speed
    # rises at r (w0 - w) / T = 1.63 m/s^2: 0.5 ms. (b) The exact exponential
    # per wheel with the ground's impulse shared after it is the back-EMF's
    # exponential to second order: (h / T)^2 / 12 = 0.09% of the 183 ms of
    # phase 2, 0.2 ms. (c) Linear interpolation between samples on the
    # exponential: (h^2 / 8) / T = 0.13 ms. Under 0.9 ms in all; 2 ms allows
    # for these estimates being first-order ones.
    k = next(k for k, v in enumerate(speeds) if v >= 0.9 * w0 * r)
    frac = (0.9 * w0 * r - speeds[k - 1]) / (speeds[k] - speeds[k - 1])
    assert ts * (k + frac) == pytest.approx(t90, abs=0.002)
    # and the wheels roll: rim speed = body speed
    assert sim.w_left[0] * r == pytest.approx(speeds[-1], rel=1e-9)
    assert speeds[-1] == pytest.approx(w0 * r, rel=0.01)


def test_too_much_torque_spins_the_wheels_and_traction_sets_the_acceleration(real):
    """The same start with tyres, on the wheels' share of the weight.

    Without the skid the wheels carry m g: the 11.34 m/s^2 the current allows
    exceeds mu g = 0.8 * 9.81 = 7.85 m/s^2, so they spin and the body gains mu g.

    With paper-real's skid (d_s = 0.18 m, mu_s = 0.2) and M h = 0.025 m up,
    the skid carries N_s = m (g d - h a) / d_s, the wheels m g - N_s, and
    m a = mu (m g - N_s) - mu_s N_s, so
        a = g (mu - (mu + mu_s) d / d_s) / (1 - (mu + mu_s) h / d_s)
          = 9.80665 (0.8 - 1.0 * 0.55556) / (1 - 1.0 * 0.13889) = 2.7838 m/s^2:
    the wheels push with 0.8 of 44% of the weight, less the skid's drag. The
    loads follow the last kick's acceleration, so the first kicks approach it
    (3.487 at rest's loads, no drag: the skid has not moved yet; 2.881,
    2.797, ...), each 0.139 = (mu + mu_s) h / d_s of the way from the last.
    """
    p = unsupported(real, dead_band=0.0, gain_mismatch=0.0)
    sim = BatchSim(p, straight_track(5.0), n=1)
    for _ in range(4):
        sim.step(np.ones(1), np.ones(1))
    v = float(sim.state.vy[0])
    assert v / (4 * p.ts_s) == pytest.approx(p.mu * G, rel=1e-6)
    assert sim.w_left[0] * p.wheel_radius_m > v + 0.1  # the rims outrun the body

    p = replace(real, dead_band=0.0, gain_mismatch=0.0)
    mu, mu_s, d, d_s, h = (
        p.mu,
        p.skid_mu,
        p.com_ahead_of_axle_m,
        p.support_ahead_of_axle_m,
        p.com_height_m,
    )
    a = G * (mu - (mu + mu_s) * d / d_s) / (1 - (mu + mu_s) * h / d_s)
    assert a == pytest.approx(2.7838, abs=1e-4)
    sim = BatchSim(p, straight_track(5.0), n=1)
    speeds = []
    for _ in range(12):
        sim.step(np.ones(1), np.ones(1))
        speeds.append(float(sim.state.vy[0]))
    assert speeds[0] / p.ts_s == pytest.approx(mu * (1 - d / d_s) * G, rel=1e-9)  # 3.487
    # from the 6th kick on the lag's residue is below 0.139^5 = 5e-5 of the first one's
    assert (speeds[11] - speeds[5]) / (6 * p.ts_s) == pytest.approx(a, rel=1e-4)
    assert sim.w_left[0] * p.wheel_radius_m > speeds[-1] + 0.1


@pytest.mark.parametrize("model", ["dc", "ideal"])
def test_a_duty_inside_the_dead_band_does_not_move_the_robot(real, model):
    p = replace(real, motor_model=model, gain_mismatch=0.0)
    assert p.dead_band == pytest.approx(0.10)
    sim = BatchSim(p, straight_track(5.0), n=1)
    start = (sim.x[0], sim.y[0], sim.heading[0])
    for _ in range(100):
        sim.step(np.full(1, 0.099), np.full(1, -0.099))
    assert (sim.x[0], sim.y[0], sim.heading[0]) == start
    assert sim.w_left[0] == 0 and sim.w_right[0] == 0
    sim.step(np.full(1, 0.11), np.full(1, 0.11))  # just outside it moves
    assert sim.y[0] > start[1]


def test_a_gain_mismatch_curves_a_straight_commanded_robot(profile):
    """Ideal motors, exact kinematics: with mismatch m the wheels turn at
    w (1 + m/2) and w (1 - m/2), so v = r w and omega = r (w_r - w_l) / a
    = -m v / a: a right turn of radius a / m = 0.25 / 0.04 = 6.25 m."""
    m = 0.04
    p = replace(profile, gain_mismatch=m)
    sim = BatchSim(p, straight_track(5.0), n=1)
    for _ in range(100):
        sim.step(np.full(1, 0.5), np.full(1, 0.5))
    v = 0.5 * p.max_speed_m_s
    assert sim.heading[0] == pytest.approx(-m * v * 1.0 / p.width_m, rel=1e-12)


def test_a_gain_mismatch_curves_the_dc_robot_less_than_the_ideal_one(real):
    """DC motors at steady speed, wheels that never slip, no skid, duty 0.5 on both.

    Rim speeds are v -+ omega a / 2 and each rim's force is (tau_s / r)(d_i -
    w_i / w0), with d_l, d_r = 0.5 (1 +- m/2). Turning at a steady rate needs
    the centripetal force m_b v omega at the axle, d behind M, whose moment the
    two rims must balance: (F_r - F_l) a / 2 = d m_b v omega. So
        -(tau_s a / 2r) (m 0.5 + omega a / (r w0)) = d m_b v omega
        omega = -(tau_s a m 0.5 / 2r) / (tau_s a^2 / (2 r^2 w0) + d m_b v)
              = -0.0098 / (0.077986 + 0.1 * 0.4 * 0.7854) = -0.08958 rad/s
    with v = 0.5 r w0 = 0.7854 m/s (the sum of the rims' forces, -m_b omega^2 d,
    changes v by 4e-5 relative). The ideal motors' -m v / a = -0.1257 rad/s is
    reduced by the motors' give: the soft, back-EMF-limited torque lets the
    centripetal force's moment straighten the robot a little (understeer).
    """
    p = unsupported(real, mu=math.inf, dead_band=0.0)
    m, a, r, w0 = p.gain_mismatch, p.width_m, p.wheel_radius_m, p.max_wheel_speed_rad_s
    tau_s, d, mass = p.stall_torque_nm, p.com_ahead_of_axle_m, p.mass_kg
    v = 0.5 * r * w0
    omega = -(tau_s * a * m * 0.5 / (2 * r)) / (tau_s * a * a / (2 * r * r * w0) + d * mass * v)
    assert omega == pytest.approx(-0.08958, abs=1e-5)
    sim = BatchSim(p, straight_track(5.0), n=1)
    for k in range(300):
        sim.step(np.full(1, 0.5), np.full(1, 0.5))
        if k == 199:
            h0 = sim.heading[0]
    assert sim.state.omega[0] == pytest.approx(omega, rel=1e-3)
    assert sim.heading[0] - h0 == pytest.approx(omega * 1.0, rel=1e-3)  # over 2 s .. 3 s


def test_the_dynamics_are_deterministic_and_batch_independent():
    """One kernel: robot 1 of a batch of three moves exactly as a robot alone."""
    p = resolve_profile("paper-real")
    track = straight_track(5.0)
    duties = np.linspace(-0.2, 1.0, 40)
    alone, batch = BatchSim(p, track, n=1, seed=3), BatchSim(p, track, n=3, seed=9)
    batch.reseed(1, 0)
    alone.reseed(0, 0)
    for d in duties:
        alone.step(np.full(1, d), np.full(1, 1.0 - d))
        batch.step(np.full(3, d), np.full(3, 1.0 - d))
    assert (alone.x[0], alone.y[0], alone.heading[0]) == (batch.x[1], batch.y[1], batch.heading[1])


# ---- the load split: the wheels, the skid and the load transfer ------------------------------


def test_the_normal_loads_split_the_weight_by_the_lever_rule_and_move_with_the_acceleration(real):
    """paper-real: m = 0.4 kg, M d = 0.10 m ahead of the axle and h = 0.025 m
    up, the skid d_s = 0.18 m ahead, track a = 0.25 m; m g = 3.92266 N.

    At rest, moments about the axle: N_s d_s = m g d, so the skid carries
    3.92266 * 0.10 / 0.18 = 2.17926 N (5/9 of the weight) and each wheel
    (3.92266 - 2.17926) / 2 = 0.87170 N.

    Accelerating at 2 m/s^2 while curving left at 3 m/s^2 (ax = -3, to the
    robot's left; ay = 2): the inertia m a acts at M, h up. Pitch, about the
    axle: N_s = m (g d - h ay) / d_s = 0.4 (0.980665 - 0.05) / 0.18 = 2.06814 N,
    the wheels 1.85452 N together. Roll, about the centreline (the skid is on
    it): (N_r - N_l) a / 2 = -m h ax, so N_r - N_l = 2 * 0.4 * 0.025 * 3 / 0.25
    = 0.24 N: N_l = 0.92726 - 0.12 = 0.80726 N, N_r = 1.04726 N (the outer
    wheel of the left curve gains).
    """
    from devices.world.sim.batch import support_params
    from devices.world.sim.dynamics import normal_loads

    c = support_params(real)
    args = (c["weight"], c["support_load"], c["pitch_transfer"], c["roll_transfer"])
    assert c["weight"] == pytest.approx(3.92266, abs=1e-5)
    assert normal_loads(0.0, 0.0, *args) == pytest.approx((0.87170, 0.87170, 2.17926), abs=1e-5)
    n_l, n_r, n_s = normal_loads(-3.0, 2.0, *args)
    assert (n_l, n_r, n_s) == pytest.approx((0.80726, 1.04726, 2.06814), abs=1e-5)
    # the invariants: the loads carry the weight, and their moments balance the inertia's
    m, d, d_s, h, a = (
        real.mass_kg,
        real.com_ahead_of_axle_m,
        real.support_ahead_of_axle_m,
        real.com_height_m,
        real.width_m,
    )
    assert n_l + n_r + n_s == pytest.approx(m * G, rel=1e-12)
    assert n_s * d_s == pytest.approx(m * G * d - m * 2.0 * h, rel=1e-12)
    assert (n_r - n_l) * a / 2 == pytest.approx(-m * -3.0 * h, rel=1e-12)
    # without a [support] the wheels carry it all, as before it existed
    c = support_params(unsupported(real))
    assert normal_loads(
        0.0, 0.0, c["weight"], c["support_load"], c["pitch_transfer"], c["roll_transfer"]
    ) == (m * G / 2, m * G / 2, 0.0)


def steady_circle(p, radius: float, speed: float):
    """By hand: each wheel's (sideways, forward) ground force and normal load
    when the axle's midpoint P drives a left circle of `radius` at `speed`.

    omega = v / R; the centre is R to P's left, so M (d ahead of P) accelerates
    omega^2 (-R, -d) (robot axes: + right, + forward); the loads follow
    normal_loads. The skid, d_s ahead of P, moves at (-omega d_s, v): its
    friction mu_s N_s points along (d_s, -R) / sqrt(d_s^2 + R^2), outwards and
    back. The wheels carry the rest: sideways X = m a_x - F_x (shared in
    proportion to their loads), forward F_l + F_r = m a_y - F_y, and the yaw
    moment about M is zero (steady): d X + (a/2)(F_r - F_l) - e F_x = 0, the
    skid e = d_s - d ahead of M.
    """
    m, d, a, h = p.mass_kg, p.com_ahead_of_axle_m, p.width_m, p.com_height_m
    d_s = p.support_ahead_of_axle_m
    w = speed / radius
    ax, ay = -w * w * radius, -w * w * d
    n_s = m * (G * d - h * ay) / d_s
    n_w = m * G - n_s
    n_l, n_r = n_w / 2 + m * h * ax / a, n_w / 2 - m * h * ax / a
    slide = p.skid_mu * n_s / math.hypot(d_s, radius)
    f_x, f_y = slide * d_s, -slide * radius
    x_tot, y_tot = m * ax - f_x, m * ay - f_y
    diff = ((d_s - d) * f_x - d * x_tot) / (a / 2)
    return (
        (x_tot * n_l / n_w, (y_tot - diff) / 2, n_l),
        (x_tot * n_r / n_w, (y_tot + diff) / 2, n_r),
    )


def sliding_speed(p, radius: float) -> float:
    """The speed at which one wheel's force reaches mu N (bisection on steady_circle)."""
    lo, hi = 0.0, 3.0
    for _ in range(60):
        v = 0.5 * (lo + hi)
        holds = all(math.hypot(fx, fy) <= p.mu * n for fx, fy, n in steady_circle(p, radius, v))
        lo, hi = (v, hi) if holds else (lo, v)
    return lo


def drive_steady_circle(p, radius: float, speed: float, seconds: float = 2.0):
    """M starts on its steady motion for P's left circle of `radius` (centre
    at (-R, -d) with M at the origin facing +y), the wheel speeds of that
    circle held by ideal motors; M's distance from the centre every sample."""
    a, r, w_max, d = p.width_m, p.wheel_radius_m, p.max_wheel_speed_rad_s, p.com_ahead_of_axle_m
    w = speed / radius
    duty_l, duty_r = w * (radius - a / 2) / r / w_max, w * (radius + a / 2) / r / w_max
    assert max(duty_l, duty_r) <= 1.0
    sim = BatchSim(p, straight_track(20.0), n=1)
    s = sim.state
    s.x[:], s.y[:], s.heading[:] = 0.0, 0.0, 0.0
    s.vx[:], s.vy[:], s.omega[:] = -w * d, speed, w
    s.ax[:], s.ay[:] = -w * w * radius, -w * w * d  # the steady loads from the start
    s.w_left[:], s.w_right[:] = duty_l * w_max, duty_r * w_max
    centre, out = (-radius, -d), []
    for _ in range(int(round(seconds / p.ts_s))):
        sim.step(np.full(1, duty_l), np.full(1, duty_r))
        out.append(math.dist((s.x[0], s.y[0]), centre))
    return out


@pytest.fixture(scope="module")
def cornering(real):
    """paper-real's geometry and skid with ideal motors (the wheels turn at
    the circle's speeds whatever the ground does); max_rpm doubled for the
    outer wheel's duty."""
    return replace(real, motor_model="ideal", max_rpm=1200.0, dead_band=0.0, gain_mismatch=0.0)


@pytest.mark.parametrize(
    "support, radius, expected, binding",
    [
        # With the skid on R = 0.5 m: 0.9924 m/s (v^2 / R = 0.20 g). There omega =
        # 1.9848 rad/s and M accelerates (-1.9698, -0.3940) m/s^2, so N_s = 0.4
        # (0.980665 + 0.025 * 0.3940) / 0.18 = 2.2011 N, and the roll moves
        # 0.4 * 0.025 * 1.9698 / 0.25 = 0.0788 N outwards: N_l = 0.7820 N, N_r =
        # 0.9396 N. The skid's 0.2 * 2.2011 = 0.4402 N points along (0.18, -0.5) /
        # 0.5314: (0.1491, -0.4142) N. The wheels: X = -0.7879 - 0.1491 = -0.9370 N,
        # F_l + F_r = -0.1576 + 0.4142 = 0.2566 N, F_r - F_l = (0.08 * 0.1491 +
        # 0.1 * 0.9370) / 0.125 = 0.8451 N. The outer wheel pushes 0.5508 N forward
        # and takes 0.9370 * 0.9396 / 1.7216 = 0.5114 N sideways: 0.7516 N, which
        # is 0.8 * 0.9396 N, its friction circle (the inner one: 0.5174 of 0.6256).
        ("skid", 0.5, 0.9924, "outer"),
        # A ball caster (no force in the plane) on R = 0.25 m: 0.7147 m/s (0.21 g).
        # There omega = 2.8587 rad/s, a = (-2.0430, -0.8172) m/s^2; N_s = 0.4
        # (0.980665 + 0.0204) / 0.18 = 2.2247 N, N_l = 0.7673 N, N_r = 0.9307 N.
        # X = -0.8172 N, F_l + F_r = -0.3269 N, F_r - F_l = 0.1 * 0.8172 / 0.125 =
        # 0.6538 N: the inner wheel brakes with 0.4903 N and takes 0.3693 N
        # sideways: 0.6138 N = 0.8 * 0.7673 N (the outer one: 0.4768 of 0.7446).
        ("caster", 0.25, 0.7147, "inner"),
    ],
)
def test_a_steady_circle_starts_to_slide_where_the_hand_worked_forces_reach_the_friction_circle(
    cornering, support, radius, expected, binding
):
    p = replace(cornering, support=support, skid_mu=cornering.skid_mu if support == "skid" else 0.0)
    v = sliding_speed(p, radius)
    assert v == pytest.approx(expected, abs=1e-4)
    (lx, ly, ln), (rx, ry, rn) = steady_circle(p, radius, v)
    inner, outer = math.hypot(lx, ly) / ln, math.hypot(rx, ry) / rn
    assert (outer > inner) == (binding == "outer")
    # 1% below it the robot holds its circle: M at sqrt(R^2 + d^2) from the centre
    held = drive_steady_circle(p, radius, 0.99 * v)
    assert max(abs(r - math.hypot(radius, p.com_ahead_of_axle_m)) for r in held) < 1e-6
    # 1% above it the binding wheel slides and the robot leaves the circle,
    # outwards (its wheels, held at the circle's speeds, then settle it on
    # another one close by: measured 1.2 mm out for the skid, 2.4 mm for the
    # caster, against the holding case's rounding)
    lost = drive_steady_circle(p, radius, 1.01 * v)
    assert max(r - math.hypot(radius, p.com_ahead_of_axle_m) for r in lost) > 5e-4


def coasting_start(p, speed: float):
    """The robot on a straight at `speed` with its wheels rolling, motors
    disconnected (a stall torque of 1e-9 N m: no drive, no brake)."""
    p = replace(p, stall_torque_nm=1e-9, dead_band=0.0, gain_mismatch=0.0)
    sim = BatchSim(p, straight_track(5.0), n=1)
    sim.state.vy[:] = speed
    sim.w_left[:] = sim.w_right[:] = speed / p.wheel_radius_m
    return p, sim


@pytest.mark.parametrize("height", [0.0, 0.025])
def test_the_skid_decelerates_a_coasting_robot_at_the_hand_worked_rate(real, height):
    """Coasting, the skid's friction mu_s N_s is the only force on the robot;
    it slows the body and, through the rolling tyres, the wheels (2 J / r^2 =
    0.08 kg of the 0.48 kg it decelerates).
    h = 0: N_s = m g d / d_s = 2.17926 N, a = 0.2 * 2.17926 / 0.48 = 0.90803 m/s^2.
    h = 0.025 m: braking loads the skid, N_s = m (g d + h a) / d_s, so
    a = mu_s m g d / (d_s (m + 2 J / r^2) - mu_s m h)
      = 0.2 * 0.4 * 0.980665 / (0.18 * 0.48 - 0.2 * 0.4 * 0.025) = 0.92954 m/s^2.
    """
    p, sim = coasting_start(quiet(replace(real, com_height_m=height)), 1.0)
    m, r, j = p.mass_kg, p.wheel_radius_m, p.wheel_inertia_kg_m2
    m_eff = m + 2 * j / r**2
    d, d_s, mu_s = p.com_ahead_of_axle_m, p.support_ahead_of_axle_m, p.skid_mu
    rate = mu_s * m * G * d / (d_s * m_eff - mu_s * m * height)
    assert rate == pytest.approx(0.90803 if height == 0 else 0.92954, abs=1e-5)
    speeds, ys = [], []
    for _ in range(80):
        sim.step(np.zeros(1), np.zeros(1))
        speeds.append(float(sim.state.vy[0]))
        ys.append(float(sim.y[0]))
    # over 0.1-0.7 s (the load transfer settles within two kicks)
    assert (speeds[9] - speeds[69]) / 0.6 == pytest.approx(rate, rel=1e-6)
    assert sim.w_left[0] * r == pytest.approx(speeds[-1], rel=1e-9)  # still rolling
    # work and energy: the kinetic energy lost equals the skid's force times the distance
    lost = 0.5 * m_eff * (speeds[9] ** 2 - speeds[69] ** 2)
    assert lost == pytest.approx(m_eff * rate * (ys[69] - ys[9]), rel=1e-6)
    # straight on: no sideways drift, no yaw
    assert sim.x[0] == 0 and sim.heading[0] == 0


def test_a_coasting_robot_comes_to_rest_and_the_skid_never_pushes_it_back(real):
    p, sim = coasting_start(quiet(real), 0.5)  # stops after 0.5 / 0.93 = 0.54 s
    speeds = []
    for _ in range(150):
        sim.step(np.zeros(1), np.zeros(1))
        speeds.append(float(sim.state.vy[0]))
    assert min(speeds) >= 0.0
    assert speeds[-1] < 1e-9  # at rest, not rocking about it
    assert np.all(np.diff(speeds) <= 0)


def test_the_skid_lowers_the_top_speed_to_where_the_motors_balance_its_drag(real):
    """Full duty, steady, on a straight: the two rims' forces
    (tau_s / r)(1 - w / w0) each (the current below the limit there) balance
    the skid's mu_s N_s = 0.2 * 2.17926 = 0.43585 N:
    w / w0 = 1 - mu_s N_s r / (2 tau_s) = 1 - 0.43585 * 0.025 / 0.196 = 0.94441,
    v = 0.94441 * 1.5708 = 1.48348 m/s (without the skid, 1.5708)."""
    p = quiet(real, dead_band=0.0, gain_mismatch=0.0)
    n_s = p.mass_kg * G * p.support_share
    v = p.max_speed_m_s * (1 - p.skid_mu * n_s * p.wheel_radius_m / (2 * p.stall_torque_nm))
    assert v == pytest.approx(1.48348, abs=1e-5)
    sim = BatchSim(p, straight_track(8.0), n=1)
    for _ in range(300):
        sim.step(np.ones(1), np.ones(1))
    assert sim.state.vy[0] == pytest.approx(v, rel=1e-6)
