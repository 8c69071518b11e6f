"""Rigid-body dynamics of the robot: DC motors, wheels, and tyres that grip by friction.

The robot is a rigid body (mass m, yaw inertia I about M) on two driven wheels
at the axle, a/2 either side of P = M - d h(delta). Each wheel is a rotor of
inertia J (wheel plus the motor's rotor through the gearbox). Every substep of
length h:

1. each motor's torque acts on its wheel alone, integrated exactly (the
   motor's torque is linear in the wheel's speed, so a free wheel's 16 ms
   time constant costs nothing at any h);
2. the normal loads on the wheels and the front support: the weight split by
   the lever rule, with the load moved by the acceleration of the last kick
   (M is above the ground: braking loads the front, a curve the outer
   wheel); a skid's sliding friction, mu_s N_s against its contact's
   velocity, acts first;
3. the ground's friction impulses at the two contact points are the ones
   that make both wheels roll without slipping (forward and sideways) at the
   end of the substep, found exactly from a 3x3 system; they act along the
   robot's axes halfway through the turn since the last substep, which is
   where a force perpendicular to the heading points on average. Where one
   exceeds its friction circle (|impulse| <= mu N h), it is scaled onto the
   circle and that wheel slides, and the other wheel's impulse is solved
   again given it;
3. the pose moves along the arc of the new body velocities and yaw rate
   (exact for a robot that grips: a circle stays a circle at any h).

docs/model.md derives it. All functions are scalar and compiled, called from
physics.step_robot for one robot, except motor_coefficients (set-up).
"""

from __future__ import annotations

import math

from numba import njit

SERIES_LIMIT = 0.1  # half-turns below this (rad) take the series in half_turn


def motor_coefficients(inertia: float, damping: float, h: float) -> tuple[float, float]:
    """(decay, mobility) of a wheel over h under a motor whose torque falls by
    `damping` N m per rad/s: J w' = T - damping w - r f with T and the ground's
    force f constant over h gives exactly w(h) = decay w + h mobility (T - r f),
    decay = exp(-h damping / J), mobility = (1 - decay) / (h damping) (1 / J
    without damping): 1 / the wheel's effective inertia for the step."""
    if damping <= 0:
        return 1.0, 1.0 / inertia
    x = h * damping / inertia
    return math.exp(-x), -math.expm1(-x) / (h * damping)


@njit(cache=True, inline="always")
def motor_free(
    dc: int,
    w: float,
    duty: float,
    stall_torque: float,
    emf_per_w: float,
    current_cap: float,
    free_decay: float,
    free_mobility: float,
    capped_decay: float,
    capped_mobility: float,
    h: float,
):
    """A wheel's speed after h under its motor alone, and 1 / its effective inertia.

    The DC motor, in fractions of its stall current: i / i_s = duty - emf_per_w w
    (emf_per_w = (1 - i_0 / i_s) / w0), capped at +-current_cap; torque =
    stall_torque i / i_s - loss w. Uncapped that is stall_torque (duty - w / w0)
    (damping tau_s / w0: free_*), capped +-stall_torque current_cap - loss w
    (damping loss: capped_*), both integrated exactly (motor_coefficients). The
    cap is chosen by the current at the start of the substep. An ideal motor
    (dc = 0) holds its speed whatever the ground does: inverse inertia 0.
    """
    if dc == 0:
        return w, 0.0
    current = duty - emf_per_w * w
    if current > current_cap:
        return capped_decay * w + h * capped_mobility * stall_torque * current_cap, capped_mobility
    if current < -current_cap:
        return capped_decay * w - h * capped_mobility * stall_torque * current_cap, capped_mobility
    return free_decay * w + h * free_mobility * stall_torque * duty, free_mobility


@njit(cache=True, inline="always")
def _solve3(a00, a01, a02, a10, a11, a12, a20, a21, a22, r0, r1, r2):
    """x with A x = r for a 3x3 A (Cramer's rule)."""
    c00 = a11 * a22 - a12 * a21
    c01 = a12 * a20 - a10 * a22
    c02 = a10 * a21 - a11 * a20
    inv = 1.0 / (a00 * c00 + a01 * c01 + a02 * c02)
    return (
        (c00 * r0 + (a02 * a21 - a01 * a22) * r1 + (a01 * a12 - a02 * a11) * r2) * inv,
        (c01 * r0 + (a00 * a22 - a02 * a20) * r1 + (a02 * a10 - a00 * a12) * r2) * inv,
        (c02 * r0 + (a01 * a20 - a00 * a21) * r1 + (a00 * a11 - a01 * a10) * r2) * inv,
    )


@njit(cache=True, inline="always")
def _solve2(a00, a01, a10, a11, r0, r1):
    inv = 1.0 / (a00 * a11 - a01 * a10)
    return (a11 * r0 - a01 * r1) * inv, (a00 * r1 - a10 * r0) * inv


@njit(cache=True, inline="always")
def _onto_circle(x, y, cap):
    n = math.hypot(x, y)
    if n <= cap:
        return x, y
    return x * cap / n, y * cap / n


@njit(cache=True, inline="always")
def normal_loads(ax, ay, weight, support_load, pitch_transfer, roll_transfer):
    """(left wheel, right wheel, front support) normal forces, N.

    At rest the lever rule about the axle puts support_load = m g d / d_s on
    the support and the rest on the wheels, half each. M's acceleration
    (ax to the robot's right, ay forward) acts at its height h above the
    ground: accelerating moves m h ay / d_s from the support to the wheels
    (pitch_transfer = m h / d_s), and a sideways acceleration moves
    m h ax / a from the right wheel to the left (roll_transfer = m h / a;
    the support, on the centreline, takes no part in the roll). Without a
    support (support_load = pitch_transfer = 0) the wheels carry it all.
    A contact lifted off (a negative load) carries nothing.
    """
    n_s = min(max(support_load - pitch_transfer * ay, 0.0), weight)
    half = 0.5 * (weight - n_s)
    shift = roll_transfer * ax
    return max(half + shift, 0.0), max(half - shift, 0.0), n_s


@njit(cache=True, inline="always")
def skid_impulse(vx, vy, om, ahead, cap, im, ii):
    """A sliding skid's friction impulse (sideways, forward), in the axes of
    the body velocity (vx, vy) given: cap = mu_s N_s h against its contact's
    velocity (vx - om ahead, vy), `ahead` of M. It never reverses that velocity: below the speed at which
    cap would, it takes the impulse that stops the contact of the free body
    (im + ii ahead^2 nx^2 per unit impulse along the unit slip n), which
    leaves it moving the same way, since the wheels add inertia."""
    ux, uy = vx - om * ahead, vy
    speed2 = ux * ux + uy * uy
    if cap <= 0.0 or speed2 == 0.0:
        return 0.0, 0.0
    speed = math.sqrt(speed2)
    inv = 1.0 / speed
    nx, ny = ux * inv, uy * inv
    j = min(cap, speed / (im + ii * ahead * ahead * nx * nx))
    return -j * nx, -j * ny


@njit(cache=True, inline="always")
def contact_impulses(c_lat, c_l, c_r, ch, sh, im, ii, d, ha, jl, jr, cap_l, cap_r, share_l):
    """Friction impulses (lateral, longitudinal) at the left and right wheel.

    c_*: slip velocities before the impulses (the axle's sideways velocity,
    and each contact's forward velocity less the wheel's rim speed), in the
    robot's axes now; the impulses act along the axes of half a turn back,
    (ch, sh) = cos and sin of that half turn. jl, jr: r^2 / each wheel's
    effective inertia. K[i][j] below is how a unit impulse j changes slip i.
    The two wheels share the axle's sideways constraint; while both grip, they
    carry its impulse in proportion to their normal loads (share_l: the
    left's fraction), as tyres whose cornering stiffness is proportional to
    the load do. Where on the axle a sideways force acts does not change the
    motion, only which wheel reaches its friction circle first.
    """
    lat_lat = im * ch + ii * d * d
    lat_l, lat_r = im * sh - ii * d * ha, im * sh + ii * d * ha
    l_lat, r_lat = -im * sh - ii * d * ha, -im * sh + ii * d * ha
    along = im * ch + ii * ha * ha
    across = im * ch - ii * ha * ha
    l_l, r_r = along + jl, along + jr
    p_lat, p_l, p_r = _solve3(
        lat_lat, lat_l, lat_r, l_lat, l_l, across, r_lat, across, r_r, -c_lat, -c_l, -c_r
    )
    xl, yl, xr, yr = share_l * p_lat, p_l, (1.0 - share_l) * p_lat, p_r
    slide_l = xl * xl + yl * yl > cap_l * cap_l  # squares: no root while both grip
    slide_r = xr * xr + yr * yr > cap_r * cap_r
    if slide_l and slide_r:
        xl, yl = _onto_circle(xl, yl, cap_l)
        xr, yr = _onto_circle(xr, yr, cap_r)
    elif slide_l:
        xl, yl = _onto_circle(xl, yl, cap_l)
        # the right wheel grips alone: both of its constraints, given the left's impulse
        xr, yr = _solve2(
            lat_lat,
            lat_r,
            r_lat,
            r_r,
            -(c_lat + lat_lat * xl + lat_l * yl),
            -(c_r + r_lat * xl + across * yl),
        )
        xr, yr = _onto_circle(xr, yr, cap_r)
    elif slide_r:
        xr, yr = _onto_circle(xr, yr, cap_r)
        xl, yl = _solve2(
            lat_lat,
            lat_l,
            l_lat,
            l_l,
            -(c_lat + lat_lat * xr + lat_r * yr),
            -(c_l + l_lat * xr + across * yr),
        )
        xl, yl = _onto_circle(xl, yl, cap_l)
    return xl, yl, xr, yr


@njit(cache=True, inline="always")
def half_turn(phi: float):
    """cos, sin and sin / (phi / 2) of the half turn phi / 2. body_step asks for
    the quarter of a substep's turn, far below 0.1 rad (a full-speed spin,
    12.6 rad/s, turns 0.126 rad in 10 ms), where the series to the 10th power
    are exact to 1e-20: no transcendental call per substep."""
    t = 0.5 * phi
    if abs(t) > SERIES_LIMIT:
        return math.cos(t), math.sin(t), math.sin(t) / t
    q = t * t
    cos_t = 1.0 - q * (1 / 2 - q * (1 / 24 - q * (1 / 720 - q * (1 / 40320 - q / 3628800))))
    sinc = 1.0 - q * (1 / 6 - q * (1 / 120 - q * (1 / 5040 - q * (1 / 362880 - q / 39916800))))
    return cos_t, t * sinc, sinc


@njit(cache=True, inline="always")
def body_step(
    x,
    y,
    delta,
    vx_w,
    vy_w,
    om,
    wl,
    wr,
    ax,
    ay,
    dl,
    dr,
    grip_l,
    grip_r,
    ts,
    substeps,
    r,
    d,
    track,
    im,
    ii,
    motor,
    ground,
):
    """One sampling period ts of the robot in `substeps` steps; returns the new
    (x, y, heading, world velocity of M, yaw rate, wheel speeds, M's
    acceleration at the last kick, in the body's axes halfway through its
    turn). (ax, ay), the last kick's acceleration, sets this period's load
    transfer; grip_l and grip_r
    scale each tyre's friction (the grip noise, 1 without).

    motor = (dc, stall_torque, emf_per_w, current_cap, free_decay,
    free_mobility, capped_decay, capped_mobility), the coefficients
    motor_coefficients' for h = ts / substeps; ground = (tyre_mu, weight,
    support_load, pitch_transfer, roll_transfer, skid_mu, skid_ahead), as in
    normal_loads and skid_impulse. (Two tuples: CPython passes a call of more
    than 30 arguments as *args, which numba cannot inline.)

    Each substep is drift h/2, kick, drift h/2 (Stormer-Verlet): the drifts
    move the pose along the arc of constant body velocities and yaw rate, the
    kick is the motors and the friction impulses at mid-substep, where the
    world velocity left by the last kick (the ground acts only at kicks) is
    seen turned back by the body's turn since, omega h. The loads come from
    the acceleration of the kick before (one substep late; the loads and the
    forces they allow converge to their joint value by a factor of about
    (mu + mu_s) h_cg / d_s = 0.14 per kick).
    """
    (
        dc,
        stall_torque,
        emf_per_w,
        current_cap,
        free_decay,
        free_mobility,
        capped_decay,
        capped_mobility,
    ) = motor
    tyre_mu, weight, support_load, pitch_transfer, roll_transfer, skid_mu, skid_ahead = ground
    h = ts / substeps
    half = 0.5 * h
    mu_h, skid_mu_h, im_h = tyre_mu * h, skid_mu * h, im / h
    ha = 0.5 * track
    rr = r * r
    c, sn = math.cos(delta), math.sin(delta)
    vx = vx_w * c + vy_w * sn  # robot frame: +x right, +y forward
    vy = vy_w * c - vx_w * sn
    qc, qs, qsinc = half_turn(om * half)  # of a quarter of this substep's turn
    for _ in range(substeps):
        # drift h/2: turn theta = om h / 2 along the arc
        mc, ms = c * qc - sn * qs, sn * qc + c * qs
        x += half * qsinc * (vx * mc - vy * ms)
        y += half * qsinc * (vx * ms + vy * mc)
        ct, st = 1.0 - 2.0 * qs * qs, 2.0 * qs * qc  # cos, sin of theta
        kc, ks = c * ct - sn * st, sn * ct + c * st  # the heading at the kick
        delta += om * half
        # the skid's friction, from the body velocity held through the drift
        # (constant in the body, as the wheels' forces are: along the same axes)
        n_l, n_r, n_s = normal_loads(ax, ay, weight, support_load, pitch_transfer, roll_transfer)
        bx, by = skid_impulse(vx, vy, om, skid_ahead, skid_mu_h * n_s, im, ii)
        # kick: the velocity in the robot's axes now, turned back by 2 theta
        c2, s2 = 1.0 - 2.0 * st * st, 2.0 * st * ct
        vx, vy = c2 * vx + s2 * vy, c2 * vy - s2 * vx
        wl, jl = motor_free(
            dc,
            wl,
            dl,
            stall_torque,
            emf_per_w,
            current_cap,
            free_decay,
            free_mobility,
            capped_decay,
            capped_mobility,
            h,
        )
        wr, jr = motor_free(
            dc,
            wr,
            dr,
            stall_torque,
            emf_per_w,
            current_cap,
            free_decay,
            free_mobility,
            capped_decay,
            capped_mobility,
            h,
        )
        # the wheels' slips once the skid's impulse has acted (at skid_ahead of M)
        sx, sy = ct * bx + st * by, ct * by - st * bx  # in the axes now
        yaw = skid_ahead * bx * ii
        share_l = n_l / (n_l + n_r) if n_l + n_r > 0.0 else 0.5
        xl, yl, xr, yr = contact_impulses(
            vx + om * d + sx * im - yaw * d,
            vy - om * ha - r * wl + sy * im + yaw * ha,
            vy + om * ha - r * wr + sy * im - yaw * ha,
            ct,
            st,
            im,
            ii,
            d,
            ha,
            rr * jl,
            rr * jr,
            _cap(mu_h, n_l, grip_l),
            _cap(mu_h, n_r, grip_r),
            share_l,
        )
        px, py = xl + xr + bx, yl + yr + by  # along the axes a turn theta back
        vx += (ct * px + st * py) * im
        vy += (ct * py - st * px) * im
        om += (d * (xl + xr) + ha * (yr - yl)) * ii - yaw
        ax, ay = px * im_h, py * im_h  # M's acceleration, in the body's axes mid-turn
        wl -= r * yl * jl
        wr -= r * yr * jr
        # drift h/2 with the new velocities
        qc, qs, qsinc = half_turn(om * half)
        mc, ms = kc * qc - ks * qs, ks * qc + kc * qs
        x += half * qsinc * (vx * mc - vy * ms)
        y += half * qsinc * (vx * ms + vy * mc)
        ct, st = 1.0 - 2.0 * qs * qs, 2.0 * qs * qc
        c, sn = kc * ct - ks * st, ks * ct + kc * st
        delta += om * half
    # the body velocities held through the drift: in the world at the new heading
    return x, y, delta, vx * c - vy * sn, vx * sn + vy * c, om, wl, wr, ax, ay


@njit(cache=True, inline="always")
def _cap(mu_h, load, grip):
    """A tyre's friction circle over h: mu h N (a wheel lifted off has none;
    rigid wheels, mu = inf, always grip)."""
    if load <= 0.0:
        return 0.0
    return mu_h * load * grip
