"""Two kinematic models of the differential-drive robot.

Both move the centre of mass M, which sits `d` ahead of the wheel axle, by one
sampling period Ts with the wheel speeds (rad/s) held constant. Headings are
the paper's: measured from +y, counter-clockwise positive, so the forward unit
vector is (-sin delta, cos delta). docs/model.md derives both and compares them.

The models are scalar functions compiled with numba, so that the batched
simulator, the trainer and the one-robot device all run the same code;
`exact_step` and `paper_step` apply them element-wise to numpy arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

EXACT, PAPER = 0, 1
MODEL_IDS = {"exact": EXACT, "paper": PAPER}


@dataclass(frozen=True)
class Geometry:
    track_m: float  # a: distance between the wheels' contact points
    com_ahead_m: float  # d: centre of mass ahead of the axle
    wheel_radius_m: float  # r


@njit(cache=True, inline="always")
def _sign(v: float) -> float:
    return 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)


@njit(cache=True, inline="always")
def exact_motion(x, y, delta, w_left, w_right, a, d, r, ts):
    """Exact motion about the instantaneous centre of curvature.

    The axle midpoint moves along a circular arc (a straight line when both
    wheels agree); the chord of that arc is v*Ts*sinc(theta/2) in the direction
    of the mid-step heading, which needs no special case for theta -> 0.
    """
    v = 0.5 * r * (w_left + w_right)
    theta = r * (w_right - w_left) / a * ts
    half = 0.5 * theta
    chord = v * ts * (math.sin(half) / half if half != 0.0 else 1.0)
    mid = delta + half
    new_delta = delta + theta
    # axle midpoint = M - d*h(delta); new M = new axle + d*h(new delta)
    new_x = x + d * math.sin(delta) - chord * math.sin(mid) - d * math.sin(new_delta)
    new_y = y - d * math.cos(delta) + chord * math.cos(mid) + d * math.cos(new_delta)
    return new_x, new_y, new_delta


@njit(cache=True, inline="always")
def paper_motion(x, y, delta, w_left, w_right, a, d, r, ts):
    """Eqs (1)-(21) of the paper, with the interpretations of docs/model.md.

    The wheel speeds split into a common part at the slower wheel's speed
    (a straight move, eqs 1-4, when both turn the same way; a spin about M,
    eqs 16-18, when they turn opposite ways) and the faster wheel's residual,
    which pivots the robot about the slower wheel (eqs 5-12).
    """
    abs_l, abs_r = abs(w_left), abs(w_right)
    slow = min(abs_l, abs_r)
    right_faster = abs_r > abs_l
    fast = w_right if right_faster else w_left
    same = w_left * w_right >= 0
    # eqs (1)-(4): straight part at the slower wheel's speed, rad/s * r = rev/s * 2 pi r
    v_f = _sign(w_left + w_right) * slow * r if same else 0.0
    # eqs (16)-(18): opposite directions spin M in place at the slower magnitude
    alpha_trn = 0.0 if same else _sign(w_right) * slow * (2 * r / a) * ts
    # eqs (5)-(6) and (16): the faster wheel's residual pivots about the slower wheel
    residual = fast - _sign(fast) * slow
    phi = residual * (r / a) * ts * (1.0 if right_faster else -1.0)
    side = -1.0 if right_faster else 1.0  # pivot wheel: -1 left, +1 right
    alpha = -side * phi
    # eqs (7)-(11) with c the distance from a wheel to M (docs/model.md)
    c = math.hypot(a / 2, d)
    gamma = math.atan2(2 * d, a)
    big_g = math.sqrt(max((a / 2) ** 2 + c * c - a * c * math.cos(gamma + alpha), 0.0))
    x_rot = side * big_g * math.sin(alpha)  # robot frame, +x to the right
    y_rot = big_g * math.cos(alpha) - d
    # eq (12): into the world frame at the old heading; eqs (13)-(15), (19)-(21)
    sin_d, cos_d = math.sin(delta), math.cos(delta)
    new_x = x - sin_d * v_f * ts + x_rot * cos_d - y_rot * sin_d
    new_y = y + cos_d * v_f * ts + x_rot * sin_d + y_rot * cos_d
    return new_x, new_y, delta + phi + alpha_trn


@njit(cache=True, inline="always")
def motion(model, x, y, delta, w_left, w_right, a, d, r, ts):
    if model == PAPER:
        return paper_motion(x, y, delta, w_left, w_right, a, d, r, ts)
    return exact_motion(x, y, delta, w_left, w_right, a, d, r, ts)


@njit(cache=True)
def _apply(model, x, y, delta, wl, wr, a, d, r, ts, ox, oy, od):
    for i in range(x.size):
        ox[i], oy[i], od[i] = motion(model, x[i], y[i], delta[i], wl[i], wr[i], a, d, r, ts)


def _elementwise(model: int, x, y, delta, w_left, w_right, g: Geometry, ts: float):
    arrays = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (x, y, delta, w_left, w_right))
    )
    shape = arrays[0].shape
    flat = [np.ascontiguousarray(v).ravel() for v in arrays]
    out = [np.empty(flat[0].size) for _ in range(3)]
    _apply(model, *flat, g.track_m, g.com_ahead_m, g.wheel_radius_m, ts, *out)
    return tuple(o.reshape(shape)[()] for o in out)


def exact_step(x, y, delta, w_left, w_right, g: Geometry, ts: float):
    """`exact_motion` over numpy arrays (or scalars)."""
    return _elementwise(EXACT, x, y, delta, w_left, w_right, g, ts)


def paper_step(x, y, delta, w_left, w_right, g: Geometry, ts: float):
    """`paper_motion` over numpy arrays (or scalars)."""
    return _elementwise(PAPER, x, y, delta, w_left, w_right, g, ts)
