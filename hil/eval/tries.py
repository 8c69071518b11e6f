"""The evaluation runner: the paper's protocol of `tries` episodes, each in a
random direction, judged by the rules and recorded. `hil eval`, `hil fil
--standalone`, `hil reproduce` and the TUI's evaluation all call `evaluate`.

What plays one try is passed in (`Play`): a controller on a device
(`on_device`), or the firmware driving on board (hil.eval.standalone).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from devices.device import Device, DeviceInfo, ProtocolViolation
from devices.transports.identity import named
from devices.world.profiles import builtin_profile_names
from devices.world.tracks import builtin_names
from devices.world.tracks.sight import first_place
from hil.controllers.base import Controller
from hil.eval.episode import run_episode, try_seeds
from hil.judge import EpisodeResult, operator_verdict
from hil.rules import ArrayGeometry, EpisodeRules
from hil.run_log import RunLog, link_summary, log_clock

# play(reverse, seed, direction, on_frame) -> the try's result
Play = Callable[[bool, int, str, Callable | None], EpisodeResult]
# referee(try number, the rules' result) -> segments a person credits
Referee = Callable[[int, EpisodeResult], int]


class JudgeError(ValueError):
    """A judge that this device cannot support (truth without ground truth)."""


def check_fits_profile(info: DeviceInfo, profile, track=None) -> None:
    """Refuse a robot whose hello does not match the profile the bench uses
    for it: the array's geometry, the error and the controllers' timing come
    from the profile, so a robot of another shape would be judged wrong; and
    one whose hello names another robot profile, or another track than
    `track` (devices.transports.identity), would be judged against the wrong
    robot or course."""
    names = named(info.identity)
    if names.get("robot", profile.name) != profile.name:
        raise ProtocolViolation(
            f"the robot's hello names the robot profile {names['robot']}, and the bench uses"
            f" {profile.name}: {_pass('--robot', names['robot'], builtin_profile_names())}"
        )
    if track is not None and names.get("track", track.name) != track.name:
        raise ProtocolViolation(
            f"the robot's hello names the track {names['track']}, and the bench's --track is"
            f" {track.name}: {_pass('--track', names['track'], builtin_names())}"
        )
    if info.sensor_count != profile.sensor_count:
        raise ProtocolViolation(
            f"the robot reports {info.sensor_count} sensors, and the robot profile"
            f" {profile.name} has {profile.sensor_count}: give --robot a profile of this robot"
            f" (its [sensors] count = {info.sensor_count}, with the array's pitch; docs/model.md)"
        )
    if abs(info.ts_s - profile.ts_s) > 1e-3 * profile.ts_s:
        raise ProtocolViolation(
            f"the robot samples every {info.ts_s * 1e3:g} ms, and the robot profile"
            f" {profile.name} every {profile.ts_s * 1e3:g} ms: give --robot a profile with [timing]"
            f" ts_ms = {info.ts_s * 1e3:g}"
        )


def _pass(option: str, name: str, builtins: list[str]) -> str:
    """The option that fits a name: the built-in of that name, or the file it came from."""
    if name in builtins:
        return f"pass {option} {name}"
    return f"pass {option} the file that the robot's {name} was loaded from"


def choose_judge(choice: str | None, info: DeviceInfo, track=None) -> str:
    """The judge for a device: `choice`, or truth where the device sends
    ground truth and markers where it does not. The markers judge is refused
    on a `track` where the marker sensors cannot tell markers apart."""
    if choice is None:
        choice = "truth" if info.ground_truth else "markers"
    if choice == "truth" and not info.ground_truth:
        raise JudgeError(
            f"the judge 'truth' needs ground truth, and this device ({info.kind})"
            f" sends none: use markers or operator"
        )
    if choice == "markers" and track is not None and track.marker_warnings:
        # a count of markers there is wrong, and every score after it (docs/tracks.md)
        raise JudgeError(
            f"the markers judge cannot be trusted on track {track.name}: at"
            f" {first_place(track.marker_warnings)}; judge with truth"
            f"{'' if info.ground_truth else ' (on a device that sends it) or operator'}"
        )
    return choice


def on_device(
    device: Device, controller: Controller, rules: EpisodeRules, geometry: ArrayGeometry
) -> Play:
    """A controller driving `device`, one try at a time."""

    def play(reverse: bool, seed: int, direction: str, on_frame) -> EpisodeResult:
        return run_episode(device, controller, rules, geometry, reverse, seed, direction, on_frame)

    return play


def evaluate(
    play: Play,
    track,
    rules: EpisodeRules,
    tries: int = 5,
    seed: int = 0,
    run_log: RunLog | None = None,
    on_try=None,
    on_frame=None,
    telemetry=None,
    device: Device | None = None,
    referee: Referee | None = None,
) -> list[EpisodeResult]:
    """`tries` episodes, directions and device seeds drawn from `seed`.

    With a `run_log` every frame and episode is recorded (`telemetry()` adds
    the controller's state to each frame; the `device`'s link counters go with
    each episode's end); `on_frame(frame, command, state, reward)` also sees
    every frame (a view), `on_try(k, result)` every result. Under the
    operator judge, `referee` gives each try's segments."""
    results = []
    for k, (reverse, dev_seed) in enumerate(try_seeds(seed, tries), start=1):
        direction = track.direction_label(reverse)
        hooks = [on_frame] if on_frame is not None else []
        if run_log is not None:
            run_log.episode_start(k, reverse, dev_seed, direction)
            hooks.append(run_log.frame_hook(telemetry))
        result = play(reverse, dev_seed, direction, _one_hook(hooks))
        if rules.judge == "operator":
            if referee is None:
                raise JudgeError("the operator judge needs someone to ask: no referee was given")
            result = operator_verdict(result, referee(k, result), rules.segments)
        if run_log is not None:
            run_log.episode_end(
                k, result, reverse, dev_seed, link_summary(device) if device is not None else None
            )
        results.append(result)
        if on_try is not None:
            on_try(k, result)
        if device is not None and device.refused:
            break  # ERROR 5: the session is over, later tries cannot run
    return results


def _one_hook(hooks: list):
    if not hooks:
        return None
    if len(hooks) == 1:
        return hooks[0]  # one hook: called directly, the common case

    def every(f, c, s, r):
        for hook in hooks:
            hook(f, c, s, r)

    return every


def evaluate_on_device(
    device: Device,
    controller: Controller,
    profile,
    track,
    tries: int,
    seed: int,
    judge: str | None = None,
    run_log: RunLog | None = None,
    device_spec: str = "",
    agent_file: Path | None = None,
    on_try=None,
    on_frame=None,
    referee: Referee | None = None,
) -> tuple[EpisodeRules, list[EpisodeResult]]:
    """An open device's evaluation, recorded to `run_log` if given: what `hil
    eval` and the TUI run. Returns the rules it judged by and the results.
    Tapping the device's wire into the log is the caller's: from before the
    hello to after the closing STOP, which are outside the tries."""
    check_fits_profile(device.info, profile, track)
    rules = EpisodeRules.for_run(track, profile, choose_judge(judge, device.info, track))
    geometry = ArrayGeometry.of(profile)
    if run_log is not None:
        run_log.begin(
            profile,
            track,
            rules,
            geometry,
            controller.config(),
            device_spec,
            seed,
            agent_file,
            log_clock(device),
        )
    results = evaluate(
        on_device(device, controller, rules, geometry),
        track,
        rules,
        tries,
        seed,
        run_log,
        on_try,
        on_frame,
        getattr(controller, "telemetry", None),
        device,
        referee,
    )
    return rules, results
