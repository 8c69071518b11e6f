"""The fields of a robot profile that hil calibrate can fit, with their physical ranges.

A field is named as its profile file names it, `section.key` (docs/model.md
gives each one's meaning and source). A size that must stay positive is
fitted as its ratio to the base profile's value (log scale: a 10% change is
one step whatever the unit); a field that may be zero or negative is fitted
on a linear scale.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Field:
    name: str  # section.key in a profile file
    low: float  # physical range, in the file's units
    high: float
    log: bool  # fitted as a ratio (a positive size) or on a linear scale
    step: float  # a linear field's unit of change (a log field's is a ratio of e)
    meaning: str
    unset: float | None = None  # its value where a profile file leaves it out
    within: float = 0.0  # a linear field's tolerance (below); 0: LINEAR_TOLERANCE
    search: tuple[float, float] = ()  # the range the fit's search covers; () = around the base

    @property
    def section(self) -> str:
        return self.name.partition(".")[0]

    @property
    def key(self) -> str:
        return self.name.partition(".")[2]

    def to_x(self, value: float, base: float) -> float:
        """The optimiser's coordinate of `value`: 0 at the base profile's."""
        return math.log(value / base) if self.log else (value - base) / self.step

    def from_x(self, x: float, base: float) -> float:
        return base * math.exp(x) if self.log else base + x * self.step

    def x_bounds(self, base: float) -> tuple[float, float]:
        return self.to_x(self.low, base), self.to_x(self.high, base)

    def tolerance(self, value: float) -> float:
        """The widest 95% half-interval at which the logs identify the field:
        a quarter of its value for a size, LINEAR_TOLERANCE for a fraction."""
        if self.log:
            return LOG_TOLERANCE * abs(value)
        return self.within or LINEAR_TOLERANCE


LOG_TOLERANCE = 0.25  # a size known to +-25% (95%) is a measurement; wider, a guess
LINEAR_TOLERANCE = 0.04  # a dead band or a gain mismatch to +-0.04 of full duty


# Ranges: what a line follower of this kind can have (a micro gearmotor
# robot of 50 g to 3 kg); past them a value is a wrong unit, not a robot.
FIELDS: dict[str, Field] = {
    f.name: f
    for f in (
        Field("motors.max_rpm", 60.0, 6000.0, True, 0.0, "no-load wheel speed at full duty"),
        Field(
            "motors.stall_torque_mnm", 5.0, 2000.0, True, 0.0, "wheel torque at stall, full duty"
        ),
        Field("motors.current_limit_a", 0.05, 20.0, True, 0.0, "the driver's current limit"),
        Field("motors.dead_band", 0.0, 0.4, False, 0.05, "duty below which a wheel does not turn"),
        Field("motors.gain_mismatch", -0.3, 0.3, False, 0.05, "(left - right) / mean motor gain"),
        Field("tyres.mu", 0.1, 2.5, True, 0.0, "tyre friction coefficient"),
        Field("body.mass_g", 50.0, 3000.0, True, 0.0, "the robot's mass"),
        Field(
            "body.yaw_gyration_cm",
            1.0,
            40.0,
            True,
            0.0,
            "radius of gyration about the centre of mass",
        ),
        Field(
            "support.ahead_of_axle_cm",
            1.0,
            60.0,
            True,
            0.0,
            "the skid or caster ahead of the axle (its share of the weight is d / this)",
        ),
        Field(
            "sensors.ahead_of_axle_cm", 1.0, 60.0, True, 0.0, "the sensor array ahead of the axle"
        ),
        # Known to half a 10 ms period, it is a measurement: the loop then
        # acts within the period it would act in.
        Field(
            "timing.latency_ms",
            0.0,
            200.0,
            False,
            5.0,
            "the loop's latency past the sample-and-hold, sensors and commands together",
            unset=0.0,
            within=5.0,
            # the base's is its absence: the robot's may be periods away
            search=(0.0, 60.0),
        ),
    )
}

# Fitted unless --fit names others: what P and PD runs on a course pin down
# (top speed, the straight-line drift, grip in the curves, the loop's
# latency, which sets how far the robot swings about the line). The dead band and
# the current limit trade off against each other in the curves, and torque
# against mass at the start, so runs like these do not identify them
# (docs/calibration.md, "What the logs identify").
DEFAULT_FIT = ("motors.max_rpm", "motors.gain_mismatch", "tyres.mu", "timing.latency_ms")

# Names a user may reach for that are one field here, and why.
ONE_FIELD = {
    # A log of a closed loop tells only the sum of the two: a controller
    # without memory of its own gives the same loop whichever end is late.
    "latency": "timing.latency_ms",
    "sensor_latency": "timing.latency_ms",
    "command_latency": "timing.latency_ms",
}


def parse_fields(text: str) -> tuple[Field, ...]:
    """`--fit a,b,c` as fields; ValueError naming an unknown one."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise ValueError("--fit: expected field names, e.g. motors.max_rpm,tyres.mu")
    out = []
    for n in names:
        field = FIELDS.get(ONE_FIELD.get(n, n))
        if field is None:
            raise ValueError(
                f"--fit {n}: not a field hil calibrate fits (expected some of {', '.join(FIELDS)})"
            )
        if field in out:
            raise ValueError(f"--fit {n}: named twice")
        out.append(field)
    return tuple(out)
