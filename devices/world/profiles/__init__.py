"""Robot profiles: the TOML files in builtin/ and their loader."""

from devices.world.profiles.loader import (
    GRAVITY_M_S2,
    KINEMATIC_MODELS,
    MAX_SPEED_M_S,
    MOTOR_MODELS,
    RobotProfile,
    builtin_profile_names,
    builtin_profile_path,
    default_profile,
    load_profile,
    parse_profile,
    resolve_profile,
)

__all__ = [
    "GRAVITY_M_S2",
    "KINEMATIC_MODELS",
    "MAX_SPEED_M_S",
    "MOTOR_MODELS",
    "RobotProfile",
    "builtin_profile_names",
    "builtin_profile_path",
    "default_profile",
    "load_profile",
    "parse_profile",
    "resolve_profile",
]
