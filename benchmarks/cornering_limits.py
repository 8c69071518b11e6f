"""The speed at which a steady circle starts to slide, measured in the simulator.

For each circle radius (of the axle's midpoint P) and each front support, the
robot starts on the steady motion of a left circle with its wheels held at that
circle's speeds by ideal motors (paper-real's geometry, mass, tyres and load
transfer otherwise; no noise), runs for 2 s, and holds if M stays within 1 um
of its circle; the sliding speed is found by bisection to 1 mm/s. A Markdown
table for docs/model.md (tests/test_dynamics.py works two of its cells by hand):

    .venv/bin/python benchmarks/cornering_limits.py
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace

import numpy as np

from devices.world.profiles import GRAVITY_M_S2, RobotProfile, resolve_profile
from devices.world.sim.batch import BatchSim
from devices.world.tracks.geometry import Pose, Segment, Track

RADII_M = (0.10, 0.25, 0.30, 0.35, 0.50, 1.00)


def variants(real: RobotProfile) -> dict[str, RobotProfile]:
    base = replace(
        real,
        motor_model="ideal",
        max_rpm=2400.0,
        dead_band=0.0,
        gain_mismatch=0.0,
        wheel_slip=0.0,
        sensor_flip=0.0,
    )
    return {
        "skid (paper-real)": base,
        "skid, h = 0 (no load transfer)": replace(base, com_height_m=0.0),
        "ball caster": replace(base, support="caster", skid_mu=0.0),
        "no support (before)": replace(
            base, support="none", support_ahead_of_axle_m=0.0, skid_mu=0.0, com_height_m=0.0
        ),
    }


def holds(p: RobotProfile, radius: float, speed: float, seconds: float = 2.0) -> bool:
    a, r, w_max, d = p.width_m, p.wheel_radius_m, p.max_wheel_speed_rad_s, p.com_ahead_of_axle_m
    w = speed / radius
    duty_l, duty_r = w * (radius - a / 2) / r / w_max, w * (radius + a / 2) / r / w_max
    track = Track(
        "straight", "", (Segment("straight", 20.0),), Pose(0.0, 0.0, 0.0), False, time_limit_s=20.0
    )
    sim = BatchSim(p, track, n=1)
    s = sim.state
    s.x[:], s.y[:], s.heading[:] = 0.0, 0.0, 0.0
    s.vx[:], s.vy[:], s.omega[:] = -w * d, speed, w
    s.ax[:], s.ay[:] = -w * w * radius, -w * w * d
    s.w_left[:], s.w_right[:] = duty_l * w_max, duty_r * w_max
    on_circle = math.hypot(radius, d)
    for _ in range(int(round(seconds / p.ts_s))):
        sim.step(np.full(1, duty_l), np.full(1, duty_r))
        if abs(math.dist((s.x[0], s.y[0]), (-radius, -d)) - on_circle) > 1e-6:
            return False
    return True


def sliding_speed(p: RobotProfile, radius: float) -> float:
    lo, hi = 0.0, 3.0
    while hi - lo > 1e-3:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if holds(p, radius, mid) else (lo, mid)
    return lo


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="paper-real")
    args = parser.parse_args()
    profiles = variants(resolve_profile(args.robot))
    print("| circle radius of P | " + " | ".join(profiles) + " |")
    print("| --- |" + " --- |" * len(profiles))
    for radius in RADII_M:
        cells = []
        for p in profiles.values():
            v = sliding_speed(p, radius)
            cells.append(f"{v:.3f} m/s ({v * v / radius / GRAVITY_M_S2:.2f} g)")
        print(f"| {radius:.2f} m | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
