"""Turning command-line choices into the objects of a run (shared by commands)."""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

from devices.device import Device
from devices.robots.endpoint import Faults, RobotEndpoint
from devices.transports import emulator as emulator_transport, registry as transports
from devices.transports.registry import DeviceSpecError
from devices.world.profiles import (
    KINEMATIC_MODELS,
    RobotProfile,
    resolve_profile,
)
from devices.world.tracks import Track, resolve_track
from devices.world.tracks.sight import first_place
from hil.controllers.pd import make_p, make_pd
from hil.controllers.q_agent import QController
from hil.errors import UsageError
from hil.learning.agent_file import AgentFileError, load_agent
from hil.learning.learners import (
    LEARNING_RANGES,
    LearnerConfig,
    learner as learner_preset,
    range_text,
    within,
)
from hil.options.arguments import DEFAULT_ROBOT

BASELINES = {"p": make_p, "pd": make_pd}


def robot(path: str | None = None, model: str | None = None) -> RobotProfile:
    """The profile `path` names (a built-in's name or a file); None is the
    command line's default robot, DEFAULT_ROBOT, so both give one robot."""
    profile = resolve_profile(DEFAULT_ROBOT if path is None else path)
    if model is not None:
        if model not in KINEMATIC_MODELS:
            raise UsageError(
                f"unknown kinematic model '{model}' (expected one of {', '.join(KINEMATIC_MODELS)})"
            )
        if profile.dynamic:
            raise UsageError(
                f"--model {model}: robot '{profile.name}' is moved by its motors'"
                f" and tyres' dynamics, not by a kinematic model (docs/model.md);"
                f" --model is for kinematic profiles such as paper"
            )
        profile = replace(profile, kinematics=model)
    return profile


def track(spec: str) -> Track:
    """The track `spec` names; a place where the marker sensors cannot tell
    markers apart is said on stderr (the markers judge refuses the track)."""
    loaded = resolve_track(spec)
    if loaded.marker_warnings:
        print(f"hil: warning: {marker_warning(loaded)}", file=sys.stderr, flush=True)
    return loaded


def marker_warning(track: Track) -> str:
    """One line for a track's marker_warnings."""
    return (
        f"{track.source}: the marker sensors cannot tell markers apart at"
        f" {first_place(track.marker_warnings)}; judged by truth its scores hold, the"
        f" markers judge refuses it"
    )


def check_learning(name: str, value: float | None, prefix: str = "--") -> None:
    """A learning parameter (epsilon, alpha, gamma, beta) in its range, or a
    UsageError naming it as `prefix + name` (--epsilon on the command line)."""
    if value is None:
        return
    if not within(value, LEARNING_RANGES[name]):
        raise UsageError(f"{prefix}{name} {value:g}: expected {range_text(LEARNING_RANGES[name])}")


def learner(name: str, prefix: str = "--", paper: bool = False, **params) -> LearnerConfig:
    """A learner's preset (the chosen settings, or with `paper` the paper's)
    with the parameters given (None keeps the preset's), each range-checked
    first."""
    for key in LEARNING_RANGES:
        check_learning(key, params.get(key), prefix)
    q_init = params.get("q_init")
    if q_init is not None and not math.isfinite(q_init):
        raise UsageError(f"{prefix}q-init {q_init}: expected a finite number")
    # an option the learner does not use is a mistake worth a word, not silence
    if params.get("epsilon") is not None and name != "eps-miso":
        raise UsageError(
            f"{prefix}epsilon: only eps-miso explores with epsilon ({name} anneals;"
            f" its constant is {prefix}beta)"
        )
    if params.get("mimo_update") is not None and name != "sa-mimo":
        raise UsageError(
            f"{prefix}mimo-update: only sa-mimo has two tables (the controller is {name})"
        )
    if params.get("beta") is not None and name == "eps-miso":
        raise UsageError(f"{prefix}beta: eps-miso does not anneal (its rate is {prefix}epsilon)")
    try:
        return learner_preset(name, paper=paper, **params)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _check_gains(spec: str, gains: dict, prefix: str) -> None:
    for name, value in gains.items():
        if not math.isfinite(value):
            raise UsageError(f"{prefix}{name} {value}: expected a finite number")
    if "base" in gains and not -1.0 <= gains["base"] <= 1.0:
        raise UsageError(f"{prefix}base {gains['base']:g}: expected a duty between -1 and 1")
    if "kd" in gains and spec != "pd":
        raise UsageError(
            f"{prefix}kd: only the pd controller has a derivative gain (the controller is {spec})"
        )


def controller(
    spec: str,
    profile: RobotProfile,
    base: float | None = None,
    kp: float | None = None,
    kd: float | None = None,
    prefix: str = "--",
):
    """p or pd (with any of its gains given, the others its defaults), or the
    path of a trained agent file (which takes no gains). `prefix` names the
    gains in errors: --kp on the command line."""
    gains = {k: v for k, v in (("base", base), ("kp", kp), ("kd", kd)) if v is not None}
    if spec in BASELINES:
        _check_gains(spec, gains, prefix)
        return BASELINES[spec](profile.ts_s, **gains)
    if spec.endswith(".npz") or Path(spec).exists():
        if gains:
            raise UsageError(
                f"{prefix}{next(iter(gains))}: gains are for p and pd, not for"
                f" an agent file ({spec})"
            )
        try:
            return QController(load_agent(spec), label=Path(spec).name)
        except AgentFileError as exc:
            raise UsageError(str(exc)) from None
    raise UsageError(
        f"unknown controller '{spec}' (expected {', '.join(BASELINES)}"
        f" or an agent file from hil train)"
    )


def device(spec: str, profile: RobotProfile, the_track: Track) -> Device:
    """The device a --device string names (devices/transports/registry.py:
    sim, serial:PORT[@BAUD], can:INTERFACE:CHANNEL, a served emulator or
    firmware, mock:SCENARIO, or an installed transport), not yet opened."""
    try:
        return transports.make(spec, profile, the_track)
    except DeviceSpecError as exc:
        raise UsageError(str(exc)) from None


def emulated_robot(
    profile: RobotProfile, the_track: Track, mode: str, faults: Faults | None = None
) -> RobotEndpoint:
    """`hil emulate`'s virtual robot: the simulator behind the wire protocol,
    stepping on each command (lockstep) or on its own clock (realtime)."""
    try:
        return emulator_transport.emulated_robot(profile, the_track, mode, faults)
    except DeviceSpecError as exc:
        raise UsageError(str(exc)) from None
