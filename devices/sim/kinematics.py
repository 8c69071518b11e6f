"""Two kinematic models of the differential-drive robot, over arrays.

Both move the centre of mass M, which sits `d` ahead of the wheel axle, by one
sampling period Ts with the wheel speeds (rad/s) held constant. Headings are
the paper's: measured from +y, counter-clockwise positive. docs/model.md
derives both and compares them.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Geometry:
    track_m: float          # a: distance between the wheels' contact points
    com_ahead_m: float      # d: centre of mass ahead of the axle
    wheel_radius_m: float   # r


def exact_step(x: np.ndarray, y: np.ndarray, delta: np.ndarray, w_left: np.ndarray,
               w_right: np.ndarray, g: Geometry, ts: float):
    """Exact motion about the instantaneous centre of curvature.

    The axle midpoint moves along a circular arc (a straight line when both
    wheels agree); the chord of that arc is v*Ts*sinc(theta/2) in the direction
    of the mid-step heading, which needs no special case for theta -> 0.
    """
    r, a, d = g.wheel_radius_m, g.track_m, g.com_ahead_m
    v = 0.5 * r * (w_left + w_right)
    theta = r * (w_right - w_left) / a * ts
    chord = v * ts * np.sinc(theta / (2 * np.pi))       # np.sinc(z) = sin(pi z)/(pi z)
    mid = delta + 0.5 * theta
    new_delta = delta + theta
    # axle midpoint = M - d*h(delta); new M = new axle + d*h(new delta)
    new_x = x + d * np.sin(delta) - chord * np.sin(mid) - d * np.sin(new_delta)
    new_y = y - d * np.cos(delta) + chord * np.cos(mid) + d * np.cos(new_delta)
    return new_x, new_y, new_delta


def paper_step(x: np.ndarray, y: np.ndarray, delta: np.ndarray, w_left: np.ndarray,
               w_right: np.ndarray, g: Geometry, ts: float):
    """Eqs (1)-(21) of the paper, with the interpretations of docs/model.md.

    The wheel speeds split into a common part at the slower wheel's speed
    (a straight move, eqs 1-4, when both turn the same way; a spin about M,
    eqs 16-18, when they turn opposite ways) and the faster wheel's residual,
    which pivots the robot about the slower wheel (eqs 5-12).
    """
    r, a, d = g.wheel_radius_m, g.track_m, g.com_ahead_m
    abs_l, abs_r = np.abs(w_left), np.abs(w_right)
    slow = np.minimum(abs_l, abs_r)
    right_faster = abs_r > abs_l
    fast = np.where(right_faster, w_right, w_left)
    same = w_left * w_right >= 0
    # eqs (1)-(4): straight part at the slower wheel's speed, rad/s * r = rev/s * 2 pi r
    v_f = np.where(same, np.sign(w_left + w_right) * slow, 0.0) * r
    # eqs (16)-(18): opposite directions spin M in place at the slower magnitude
    alpha_trn = np.where(same, 0.0, np.sign(w_right) * slow) * (2 * r / a) * ts
    # eqs (5)-(6) and (16): the faster wheel's residual pivots about the slower wheel
    residual = fast - np.sign(fast) * slow
    phi = residual * (r / a) * ts * np.where(right_faster, 1.0, -1.0)
    side = np.where(right_faster, -1.0, 1.0)          # pivot wheel: -1 left, +1 right
    alpha = -side * phi
    # eqs (7)-(11) with c the half-diagonal from axle corner to M (docs/model.md)
    c = np.hypot(a / 2, d)
    gamma = np.arctan2(2 * d, a)
    big_g = np.sqrt(np.maximum((a / 2) ** 2 + c * c - a * c * np.cos(gamma + alpha), 0.0))
    x_rot = side * big_g * np.sin(alpha)              # robot frame, +x to the right
    y_rot = big_g * np.cos(alpha) - d
    # eq (12): into the world frame at the old heading; eqs (13)-(15), (19)-(21)
    sin_d, cos_d = np.sin(delta), np.cos(delta)
    new_x = x - sin_d * v_f * ts + x_rot * cos_d - y_rot * sin_d
    new_y = y + cos_d * v_f * ts + x_rot * sin_d + y_rot * cos_d
    return new_x, new_y, delta + phi + alpha_trn


MODELS = {"exact": exact_step, "paper": paper_step}
