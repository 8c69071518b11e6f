"""Turning command-line choices into the objects of a run (shared by commands)."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from devices.device import Device
from devices.robot import KINEMATIC_MODELS, RobotProfile, default_profile, resolve_profile
from devices.can_device import CanDevice
from devices.mock_device import ScenarioError, mock_device
from devices.serial_device import serial_device
from devices.sim_device import SimDevice
from devices.tracks import Track, resolve_track
from hil.controllers.pd import make_p, make_pd
from hil.controllers.q_agent import QController
from hil.errors import UsageError
from hil.learning.agent_file import AgentFileError, load_agent

BASELINES = {"p": make_p, "pd": make_pd}


def robot(path: str | None, model: str | None) -> RobotProfile:
    profile = default_profile() if path is None else resolve_profile(path)
    if model is not None:
        if model not in KINEMATIC_MODELS:
            raise UsageError(f"unknown kinematic model '{model}' (expected one of"
                             f" {', '.join(KINEMATIC_MODELS)})")
        profile = replace(profile, kinematics=model)
    return profile


def track(spec: str) -> Track:
    return resolve_track(spec)


def controller(spec: str, profile: RobotProfile):
    """p, pd, or the path of a trained agent file."""
    if spec in BASELINES:
        return BASELINES[spec](profile.ts_s)
    if spec.endswith(".npz") or Path(spec).exists():
        try:
            return QController(load_agent(spec), label=Path(spec).name)
        except AgentFileError as exc:
            raise UsageError(str(exc)) from None
    raise UsageError(f"unknown controller '{spec}' (expected {', '.join(BASELINES)}"
                     f" or an agent file from hil train)")


def device(spec: str, profile: RobotProfile, the_track: Track) -> Device:
    """sim, serial:PORT[@BAUD], mock:SCENARIO (or can:INTERFACE:CHANNEL)."""
    kind, _, rest = spec.partition(":")
    if spec == "sim":
        return SimDevice(profile, the_track)
    if kind == "serial" and rest:
        return serial_device(rest)
    if kind == "can" and rest:
        try:
            return CanDevice(rest)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    if kind == "mock" and rest:
        try:
            return mock_device(rest, profile, the_track)
        except ScenarioError as exc:
            raise UsageError(str(exc)) from None
    raise UsageError(f"unknown device '{spec}' (expected sim, serial:PORT[@BAUD],"
                     f" can:INTERFACE:CHANNEL or mock:SCENARIO)")



