"""The base profile's file, and candidate profiles made from it with some
fields changed (the file's own values for everything else)."""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

from devices.world.config import builtin_file, read_toml
from devices.world.profiles import RobotProfile, parse_profile
from devices.world.profiles.loader import PROFILES
from hil.calibration.fields import Field


@dataclass(frozen=True)
class BaseProfile:
    path: Path
    data: dict  # its TOML, parsed
    profile: RobotProfile

    @classmethod
    def load(cls, spec: str) -> BaseProfile:
        path = builtin_file(PROFILES, spec, "robot profile")
        data = read_toml(path, "robot profile")
        return cls(path, data, parse_profile(data, path))

    def value(self, field: Field) -> float:
        """The base's value of `field`; ValueError when its file has none."""
        try:
            return float(self.data[field.section][field.key])
        except (KeyError, TypeError):
            if field.unset is not None:
                return field.unset
            raise ValueError(
                f"the base profile {self.profile.name} has no {field.name} to fit"
                f" from (a field --fit names, or fits by default): calibrate from a"
                f" profile with the dynamics and that field (paper-real;"
                f" docs/model.md)"
            ) from None

    def with_values(self, values: dict[Field, float]) -> RobotProfile:
        """The base with `values`; ConfigError if the profile they make is
        not a robot (the loader's checks)."""
        data = copy.deepcopy(self.data)
        for field, v in values.items():
            data.setdefault(field.section, {})[field.key] = float(v)
        return parse_profile(data, self.path)
