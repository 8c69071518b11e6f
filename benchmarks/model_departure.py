"""How far the paper's kinematics (eqs 1-21) departs from the exact model.

For each hand-worked case of tests/test_kinematics.py, both models start from
the same pose and integrate the same constant wheel speeds; the table gives the
distance between their centres of mass M and the difference of their headings
after one sampling period and over a longer run (1 s by default), as a Markdown
table for docs/model.md:

    .venv/bin/python benchmarks/model_departure.py
    .venv/bin/python benchmarks/model_departure.py --ts-ms 5
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace

import numpy as np

from devices.world.profiles import default_profile
from devices.world.sim.kinematics import Geometry, exact_step, paper_step


def cases(w: float) -> list[tuple[str, float, float]]:
    """(name, w_left, w_right) in rad/s, w = the top wheel speed."""
    return [
        ("straight, full speed", w, w),
        ("spin in place, full speed", -w, w),
        ("pivot about the stopped left wheel, full speed", 0.0, w),
        ("arc, w_l = 0.5 w_max, w_r = w_max", 0.5 * w, w),
        ("counter-rotating, w_l = -0.5 w_max, w_r = w_max", -0.5 * w, w),
    ]


def run(step, g: Geometry, ts: float, w_left: float, w_right: float, steps: int):
    """Poses of M after 0..steps sampling periods from the origin, heading 0."""
    x, y, h = np.zeros(1), np.zeros(1), np.zeros(1)
    wl, wr = np.full(1, w_left), np.full(1, w_right)
    out = [(0.0, 0.0, 0.0)]
    for _ in range(steps):
        x, y, h = step(x, y, h, wl, wr, g, ts)
        out.append((float(x[0]), float(y[0]), float(h[0])))
    return np.array(out)


def table(ts_ms: float | None = None, seconds: float = 1.0) -> str:
    profile = default_profile()
    if ts_ms is not None:
        profile = replace(profile, ts_s=ts_ms * 1e-3)
    g = Geometry(profile.width_m, profile.com_ahead_of_axle_m, profile.wheel_radius_m)
    ts = profile.ts_s
    steps = int(round(seconds / ts))
    w = profile.max_wheel_speed_rad_s
    span = f"{steps * ts:g} s"
    lines = [
        f"Geometry a = {g.track_m * 100:g} cm, d = {g.com_ahead_m * 100:g} cm,"
        f" r = {g.wheel_radius_m * 100:g} cm, w_max = {profile.max_rpm:g} RPM"
        f" = {w:.4f} rad/s, Ts = {ts * 1e3:g} ms ({steps} steps in {span}).",
        "",
        f"| case | exact M moves per step (mm) | position error per step (mm)"
        f" | heading error per step (deg) | position error after {span} (mm)"
        f" | largest position error within {span} (mm) | heading error after {span} (deg) |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    worst_heading = 0.0
    for name, wl, wr in cases(w):
        ex = run(exact_step, g, ts, wl, wr, steps)
        pa = run(paper_step, g, ts, wl, wr, steps)
        err = np.hypot(ex[:, 0] - pa[:, 0], ex[:, 1] - pa[:, 1]) * 1e3
        dh = np.degrees(np.abs(ex[:, 2] - pa[:, 2]))
        move = math.hypot(ex[1, 0], ex[1, 1]) * 1e3
        worst_heading = max(worst_heading, float(dh.max()))
        lines.append(
            f"| {name} | {move:.3f} | {err[1]:.4f} | {degrees(dh[1])} | {err[-1]:.3f}"
            f" | {err.max():.3f} | {degrees(dh[-1])} |"
        )
    lines += [
        "",
        (
            f"Headings agree to rounding: the largest heading difference is"
            f" {worst_heading:.1e} deg."
            if worst_heading < 1e-9
            else f"The largest heading difference is {worst_heading:.3g} deg."
        ),
    ]
    return "\n".join(lines)


def degrees(value: float) -> str:
    """A heading difference; rounding noise (below 1e-9 deg) prints as 0."""
    return "0" if value < 1e-9 else f"{value:.3g}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--ts-ms",
        type=float,
        default=None,
        help="sampling period in ms (default: the profile's, 10 ms)",
    )
    p.add_argument("--seconds", type=float, default=1.0, help="length of the long run (default: 1)")
    args = p.parse_args()
    print(table(args.ts_ms, args.seconds))


if __name__ == "__main__":
    main()
