"""Robot profiles: geometry, motors, IR array, sampling time, non-idealities.

Profiles are TOML files in centimetres and milliseconds (the units of Table I
and of a ruler on a real robot); the loader converts everything to SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from devices.world.config import ConfigError, Section, builtin_file, builtin_names, read_toml

KINEMATIC_MODELS = ("exact", "paper")
MOTOR_MODELS = ("ideal", "dc")
SUPPORT_KINDS = ("skid", "caster")  # what carries the front: slides, or rolls
GRAVITY_M_S2 = 9.80665
MAX_SPEED_M_S = 20.0  # far above the fastest line followers (a few m/s)
# The simulator keeps each robot's commands for this many periods back: a
# latency of a second at 10 ms would need a ring of 100 (docs/model.md).
MAX_LATENCY_PERIODS = 50
MARKER_SENSOR_MIN_M = 0.0095  # half the 19 mm Robotrace line


@dataclass(frozen=True)
class RobotProfile:
    """A robot in SI units. See docs/model.md for the meaning of each field."""

    name: str
    kinematics: str  # "exact" or "paper"
    length_m: float  # along the heading (the paper's b in eqs 7 and 11)
    width_m: float  # wheel track, contact point to contact point (the paper's a)
    wheel_radius_m: float
    com_ahead_of_axle_m: float
    max_rpm: float
    motor_lag_s: float  # first-order time constant; 0 is an ideal motor
    sensor_count: int
    sensor_pitch_m: float
    sensors_ahead_of_axle_m: float
    marker_sensors_ahead_of_axle_m: float
    marker_sensor_offset_m: float
    ts_s: float
    wheel_slip: float  # std-dev of the fractional slip (kinematics) or grip loss (dynamics)
    sensor_flip: float  # probability that one sensor reading is inverted per sample
    # the duty's path, both motor models
    dead_band: float = 0.0  # |duty| below this drives nothing
    gain_mismatch: float = 0.0  # (left - right) / mean motor gain
    # rigid-body dynamics: on with DC motors or with tyres (a finite mu)
    motor_model: str = "ideal"  # "ideal": wheel speed = duty * w_max (with lag); "dc"
    mu: float = math.inf  # tyre friction coefficient; inf = wheels never slip
    mass_kg: float = 0.0
    yaw_gyration_m: float = 0.0  # radius of gyration about M: I = m k^2
    wheel_inertia_kg_m2: float = 0.0  # per wheel: wheel + rotor through the gearbox
    stall_torque_nm: float = 0.0  # at the wheel, full duty
    stall_current_a: float = 0.0
    no_load_current_a: float = 0.0
    current_limit_a: float = 0.0
    # what carries the rest of the weight (docs/model.md, "Normal loads")
    com_height_m: float = 0.0  # M above the ground: load transfer; 0 = none
    support: str = "none"  # "none": the wheels carry the whole weight; "skid"; "caster"
    support_ahead_of_axle_m: float = 0.0
    skid_mu: float = 0.0  # the skid's sliding friction; 0 for a caster
    # how much later than the sample-and-hold a command acts (docs/model.md)
    latency_s: float = 0.0

    @property
    def max_wheel_speed_rad_s(self) -> float:
        return self.max_rpm * 2.0 * math.pi / 60.0

    @property
    def max_speed_m_s(self) -> float:
        return self.max_wheel_speed_rad_s * self.wheel_radius_m

    @property
    def array_ahead_of_com_m(self) -> float:
        return self.sensors_ahead_of_axle_m - self.com_ahead_of_axle_m

    @property
    def marker_ahead_of_com_m(self) -> float:
        return self.marker_sensors_ahead_of_axle_m - self.com_ahead_of_axle_m

    @property
    def motion(self) -> str:
        """What moves the robot, for headers and logs: 'dynamics', or the kinematic model."""
        return "dynamics" if self.dynamic else self.kinematics

    @property
    def dynamic(self) -> bool:
        """Whether the rigid-body dynamics move the robot (else the kinematic model)."""
        return self.motor_model == "dc" or math.isfinite(self.mu)

    @property
    def support_share(self) -> float:
        """The fraction of the weight the front support carries at rest (lever
        rule about the axle: d / d_support); 0 without one."""
        if self.support == "none":
            return 0.0
        return self.com_ahead_of_axle_m / self.support_ahead_of_axle_m

    @property
    def yaw_inertia_kg_m2(self) -> float:
        return self.mass_kg * self.yaw_gyration_m**2

    @property
    def array_half_span_m(self) -> float:
        return 0.5 * (self.sensor_count - 1) * self.sensor_pitch_m

    @property
    def has_noise(self) -> bool:
        return self.wheel_slip > 0 or self.sensor_flip > 0

    def sensor_lateral_m(self) -> list[float]:
        """Lateral position of each sensor, positive to the robot's left.

        Sensor 0 is the leftmost one seen from behind the robot, and bit i of
        a sensor mask is sensor i.
        """
        half = 0.5 * (self.sensor_count - 1)
        return [(half - i) * self.sensor_pitch_m for i in range(self.sensor_count)]


def load_profile(path: str | Path) -> RobotProfile:
    """Load and validate a robot profile TOML file."""
    path = Path(path)
    return parse_profile(read_toml(path, "robot profile"), path)


def parse_profile(data: dict, path: str | Path) -> RobotProfile:
    """Validate a robot profile's parsed TOML; `path` names it in messages
    (and gives the default name). hil calibrate builds candidates this way."""
    path = Path(path)
    doc = Section(str(path), data)
    name = doc.string("name", path.stem)
    doc.string("description", "")
    kinematics = doc.string("kinematics", "exact", choices=KINEMATIC_MODELS)
    body = doc.section("body", required=True)
    motors = doc.section("motors", required=True)
    sensors = doc.section("sensors", required=True)
    tyres = doc.section("tyres")
    support = doc.section("support")
    timing = doc.section("timing")
    noise = doc.section("noise")
    cm, mm, ms = 0.01, 0.001, 0.001
    # a line follower's sizes: a value past these is a typo in the unit, and
    # would make the simulator meaningless (or too slow to step)
    size_cm = {"low": 0, "low_open": True, "high": 100.0}
    motor_model = motors.string("model", "ideal", choices=MOTOR_MODELS)
    dc = motor_model == "dc"
    mu = tyres.number("mu", math.inf, low=0, low_open=True, high=3.0)
    dynamic = dc or math.isfinite(mu)
    # fields the dynamics needs: required when it is on, 0 (unused) otherwise
    needed = None if dynamic else 0.0
    for_dc = None if dc else 0.0
    positive = {"low": 0, "low_open": True}
    array_ahead_cm = sensors.number("ahead_of_axle_cm", **size_cm)
    stall_current = motors.number("stall_current_a", for_dc, **positive, high=100.0)
    # no [support]: the wheels carry the whole weight, as before the section existed
    kind = support.string("kind", choices=SUPPORT_KINDS) if doc.has("support") else "none"
    support_ahead_cm = 0.0 if kind == "none" else support.number("ahead_of_axle_cm", **size_cm)
    skid_mu = support.number("mu", low=0, high=3.0) if kind == "skid" else 0.0
    profile = RobotProfile(
        name=name,
        kinematics=kinematics,
        length_m=body.number("length_cm", **size_cm) * cm,
        width_m=body.number("width_cm", **size_cm) * cm,
        wheel_radius_m=body.number("wheel_radius_cm", **size_cm) * cm,
        com_ahead_of_axle_m=body.number("com_ahead_of_axle_cm", low=0, high=100.0) * cm,
        max_rpm=motors.number("max_rpm", low=0, low_open=True, high=100_000.0),
        motor_lag_s=motors.number("lag_ms", 0.0, low=0, high=10_000.0) * ms,
        sensor_count=sensors.integer("count", low=1, high=32),
        sensor_pitch_m=sensors.number("pitch_mm", low=0, low_open=True, high=100.0) * mm,
        sensors_ahead_of_axle_m=array_ahead_cm * cm,
        marker_sensors_ahead_of_axle_m=sensors.number(
            "marker_ahead_of_axle_cm", array_ahead_cm, low=0, high=100.0
        )
        * cm,
        marker_sensor_offset_m=sensors.number("marker_offset_mm", low=0, low_open=True, high=1000.0)
        * mm,
        ts_s=timing.number("ts_ms", 10.0, low=0.1, high=1000.0) * ms,
        latency_s=timing.number("latency_ms", 0.0, low=0, high=1000.0) * ms,
        wheel_slip=noise.number("wheel_slip", 0.0, low=0, high=1),
        sensor_flip=noise.number("sensor_flip", 0.0, low=0, high=0.5),
        dead_band=motors.number("dead_band", 0.0, low=0, high=0.5),
        gain_mismatch=motors.number("gain_mismatch", 0.0, low=-0.5, high=0.5),
        motor_model=motor_model,
        mu=mu,
        mass_kg=body.number("mass_g", needed, **positive, high=20_000.0) / 1000.0,
        yaw_gyration_m=body.number("yaw_gyration_cm", needed, **size_cm) * cm,
        wheel_inertia_kg_m2=motors.number("wheel_inertia_g_cm2", for_dc, **positive, high=100_000.0)
        * 1e-7,
        stall_torque_nm=motors.number("stall_torque_mnm", for_dc, **positive, high=100_000.0)
        / 1000.0,
        stall_current_a=stall_current,
        no_load_current_a=motors.number("no_load_current_a", for_dc, low=0, high=100.0),
        current_limit_a=motors.number("current_limit_a", stall_current, **positive, high=100.0),
        com_height_m=body.number("com_height_cm", 0.0, low=0, high=100.0) * cm,
        support=kind,
        support_ahead_of_axle_m=support_ahead_cm * cm,
        skid_mu=skid_mu,
    )
    if kind == "caster" and support.has("mu"):
        raise ConfigError(
            f"{path}: field 'support.mu': expected none with kind = \"caster\""
            f" (a caster rolls; only a skid slides)"
        )
    for section in (body, motors, sensors, tyres, timing, noise, support, doc):
        section.finish()
    if profile.sensors_ahead_of_axle_m <= profile.com_ahead_of_axle_m:
        raise ConfigError(
            f"{path}: field 'sensors.ahead_of_axle_cm': expected a value greater"
            f" than body.com_ahead_of_axle_cm (the array must be ahead of the"
            f" centre of mass, where the error angle is measured)"
        )
    if kind != "none" and profile.support_ahead_of_axle_m <= profile.com_ahead_of_axle_m:
        raise ConfigError(
            f"{path}: field 'support.ahead_of_axle_cm': expected a value greater"
            f" than body.com_ahead_of_axle_cm (the wheels and the support must"
            f" have the centre of mass between them, or the robot tips over)"
        )
    if profile.max_speed_m_s > MAX_SPEED_M_S:
        raise ConfigError(
            f"{path}: field 'motors.max_rpm': expected a top speed of at most"
            f" {MAX_SPEED_M_S:g} m/s, but {profile.max_rpm:g} rpm on"
            f" {profile.wheel_radius_m * 100:g} cm wheels is"
            f" {profile.max_speed_m_s:.1f} m/s"
        )
    # Marker sensors may sit inside the array's span: Robotrace markers are 40-80 mm
    # from the line (docs/tracks.md), and line and marker sensors see only their own
    # kind, so they need not be outside the line sensors; only clear of the line.
    if profile.marker_sensor_offset_m <= MARKER_SENSOR_MIN_M:
        raise ConfigError(
            f"{path}: field 'sensors.marker_offset_mm': expected more than"
            f" {MARKER_SENSOR_MIN_M * 1000:g} mm, so that marker sensors sit beside"
            f" the 19 mm line"
        )
    if profile.latency_s > MAX_LATENCY_PERIODS * profile.ts_s:
        raise ConfigError(
            f"{path}: field 'timing.latency_ms': expected at most {MAX_LATENCY_PERIODS}"
            f" sampling periods ({MAX_LATENCY_PERIODS * profile.ts_s * 1000:g} ms at"
            f" ts_ms = {profile.ts_s * 1000:g}); a robot that late drives blind"
        )
    if dc and profile.motor_lag_s > 0:
        raise ConfigError(
            f"{path}: field 'motors.lag_ms': expected 0 with model = \"dc\""
            f" (the DC motor's lag comes from its torque and the robot's inertia)"
        )
    if dc and profile.no_load_current_a >= profile.stall_current_a:
        raise ConfigError(
            f"{path}: field 'motors.no_load_current_a': expected less than"
            f" motors.stall_current_a ({profile.stall_current_a:g} A)"
        )
    return profile


PROFILES = "world/profiles/builtin"


def builtin_profile_names() -> list[str]:
    return builtin_names(PROFILES)


def resolve_profile(spec: str) -> RobotProfile:
    """A built-in profile name, or a path to a profile file."""
    return load_profile(builtin_file(PROFILES, spec, "robot profile"))


def builtin_profile_path(name: str = "paper") -> Path:
    return builtin_file(PROFILES, name, "robot profile")


def default_profile() -> RobotProfile:
    """Table I's robot."""
    return resolve_profile("paper")
