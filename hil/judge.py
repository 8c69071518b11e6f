"""The judged episode, once: the rules (hil.rules) applied to one robot's
frames, whatever feeds them (a device, the firmware driving on board, a log
being replayed, the TUI's playback), and what an episode's verdict is.

A feeder calls `begin(frame, reverse)` with the episode's first frame, then
`update(frame, left, right)` with each frame that followed a command, while
`running`; `result()` is the verdict. The batched simulator and the trainer
apply the same rules to N robots at once (hil.eval.batch_episode, the trainer's
kernel) through the same compiled functions.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from devices.device import (
    MARKER_LEFT,
    MARKER_RIGHT,
    DeviceError,
    DeviceFault,
    GroundTruth,
    ProtocolViolation,
    SensorFrame,
)
from devices.world.sim.per_step import per_step
from hil.observation import Observation
from hil.rules import (
    DEVICE_FAULT,
    END_NAMES,
    LINK_LOST,
    PROTOCOL_ERROR,
    RUNNING,
    ArrayGeometry,
    Direct,
    EpisodeRules,
    EpisodeState,
    begin_robot,
    score_value,
    update_all,
    update_robot,
)

ONE = np.ones(1, bool)


@dataclass(frozen=True)
class EpisodeResult:
    direction: str
    segments: int  # credited by the judge, what the score counts
    time_s: float
    score: float
    end: str
    steps: int
    total_reward: float
    detail: str = ""  # e.g. the device error behind "link-lost"
    judge: str = "markers"  # who credited the segments (hil.rules.JUDGES)
    marker_segments: int = 0  # what the marker sensors counted
    truth_segments: int | None = None  # what the true progress passed (None: no truth)
    # the boundaries the marker sensors had passed, by the truth: what their
    # count should be (they trail the array, so a lap the truth completes
    # ends before they reach the goal marker)
    markers_passed: int | None = None

    @property
    def disagreement(self) -> str:
        """'' when every count agrees with what it should be, else what differs:
        the markers against the boundaries the marker sensors passed, the
        truth against a referee's count."""
        markers_due = (
            self.markers_passed if self.markers_passed is not None else self.truth_segments
        )
        wrong = markers_due is not None and self.marker_segments != markers_due
        counts = [("markers", self.marker_segments)]
        if self.truth_segments is not None:
            counts.append(("truth", self.truth_segments))
        if self.judge == "operator":
            counts.append(("operator", self.segments))
            if self.truth_segments is not None:
                wrong = wrong or self.segments != self.truth_segments
            else:
                wrong = self.segments != self.marker_segments
        if not wrong:
            return ""
        text = ", ".join(f"{name} {n}" for name, n in counts)
        if markers_due is not None and markers_due != self.truth_segments:
            text += f"; the marker sensors had passed {markers_due}"
        return text

    def as_dict(self) -> dict:
        return {**asdict(self), "disagreement": self.disagreement}


def device_end(exc: DeviceError) -> int:
    """The end a device's error makes: a fault the robot reported (an ERROR
    frame), a frame or a sequence the protocol does not allow, or silence."""
    if isinstance(exc, DeviceFault):
        return DEVICE_FAULT
    if isinstance(exc, ProtocolViolation):
        return PROTOCOL_ERROR
    return LINK_LOST


def frame_arrays(frame: SensorFrame, count: int):
    """One frame as the rules take a batch of one: sensors, markers, time, and
    the ground truth's progress and distance off the line (None without)."""
    sensors = frame.sensor_array(count)[None, :]
    markers = np.array([[bool(frame.markers & MARKER_LEFT), bool(frame.markers & MARKER_RIGHT)]])
    truth = frame.truth
    if truth is None:
        return sensors, markers, np.array([frame.t_s]), None, None
    return (
        sensors,
        markers,
        np.array([frame.t_s]),
        np.array([truth.progress_m]),
        np.array([truth.off_track_m]),
    )


class Judge:
    """One robot's episode under the rules, frame by frame."""

    def __init__(self, rules: EpisodeRules, geometry: ArrayGeometry) -> None:
        self.rules = rules
        self.count = len(geometry.lateral_m)
        self.state = EpisodeState(rules, geometry, 1)
        self.steps, self.total_reward = 0, 0.0
        self.has_truth = False
        # the latest frame as the rules saw it: (1, count) sensors, (1, 2) markers
        self.sensors = self.markers = None
        # update()'s scalars travel in arrays of one, filled in place: a judged
        # frame is on the critical path of a lockstep link (docs/transports.md)
        self._t, self._left, self._right = np.zeros(1), np.zeros(1), np.zeros(1)
        self._progress, self._off, self._reward = np.zeros(1), np.zeros(1), np.zeros(1)
        self._update = Direct(update_all)

    def begin(self, frame: SensorFrame, reverse: bool) -> None:
        sensors, markers, t, progress, _ = frame_arrays(frame, self.count)
        self.has_truth = progress is not None
        self.state.begin(ONE, sensors, markers, t, progress, np.array([reverse]))
        self.steps, self.total_reward = 0, 0.0
        self.sensors, self.markers = sensors, markers

    def update(self, frame: SensorFrame, left: float, right: float) -> float:
        """Fold in the frame that followed the command (left, right); the reward."""
        sensors = frame.sensor_array(self.count)[None, :]
        markers = np.array([[frame.markers & MARKER_LEFT, frame.markers & MARKER_RIGHT]], bool)
        truth = frame.truth
        self._t[0], self._left[0], self._right[0] = frame.t_s, left, right
        if truth is not None:
            self._progress[0], self._off[0] = truth.progress_m, truth.off_track_m
        args = (
            self.state.judging,
            sensors,
            markers,
            self._t,
            self._left,
            self._right,
            self._progress,
            self._off,
            truth is not None,
            self._reward,
        )
        self._update(*args)
        reward = float(self._reward[0])
        self.total_reward += reward
        self.steps += 1
        self.sensors, self.markers = sensors, markers
        return reward

    def run_frames(self, f: FrameArrays, reverse: bool) -> JudgedFrames:
        """A whole recorded episode at once: `begin` with its first frame, then
        `update` with each frame that followed a command, while running, as a
        feeder would call them one by one (the same compiled rules, in one
        call: a replay judges millions of frames)."""
        n = len(f.t_s)
        out = JudgedFrames(
            np.zeros(n, np.int64), np.zeros(n), np.zeros(n), np.zeros(n, bool), np.zeros(n)
        )
        r, g, j = self.state.judging
        judged, total = _judge_frames(
            r,
            g,
            j,
            f.sensors,
            f.markers,
            f.t_s,
            f.left,
            f.right,
            f.progress,
            f.off_track,
            f.has_truth,
            reverse,
            out.segments,
            out.t,
            out.error,
            out.seen,
            out.reward,
        )
        self.has_truth = bool(f.has_truth[0])
        self.steps, self.total_reward = judged - 1, total
        self.sensors, self.markers = f.sensors[judged - 1 : judged], f.markers[judged - 1 : judged]
        return out.cut(judged)

    @property
    def running(self) -> bool:
        return self.state.end[0] == RUNNING

    @property
    def end(self) -> str:
        return END_NAMES.get(int(self.state.end[0]), "running")

    def end_by(self, exc: DeviceError) -> str:
        """End the episode for a device's error; the error's text, for the result's detail."""
        self.end_as(device_end(exc))
        return str(exc)

    def end_as(self, code: int) -> None:
        """End the episode for a cause outside the rules (the link, a person)."""
        self.state.end[0] = code

    def result(self, direction: str, detail: str = "", end: str | None = None) -> EpisodeResult:
        """The verdict; `end` names an end the rules did not make (the firmware
        that never stopped)."""
        return verdict(
            self.state,
            0,
            self.has_truth,
            self.steps,
            self.total_reward,
            direction,
            detail,
            end or self.end,
        )


def verdict(
    state: EpisodeState,
    i: int,
    has_truth: bool,
    steps: int,
    total_reward: float,
    direction: str,
    detail: str = "",
    end: str | None = None,
) -> EpisodeResult:
    """Robot i's verdict from the rules' state of N robots (a Judge's is robot 0
    of one; the Gymnasium vector environment judges N at once)."""
    j, rules = state.judge, state.rules
    judge = "truth" if rules.credits_truth and has_truth else "markers"
    return EpisodeResult(
        direction,
        int(j.segments[i]),
        float(j.t[i]),
        score_value(float(j.segments[i]), float(j.t[i])),
        end or END_NAMES.get(int(j.end[i]), "running"),
        steps,
        total_reward,
        detail,
        judge,
        int(j.marker_segments[i]),
        int(j.truth_segments[i]) if has_truth else None,
        _markers_passed(state, i) if has_truth else None,
    )


def _markers_passed(state: EpisodeState, i: int) -> int | None:
    """The boundaries robot i's marker sensors had passed at its furthest true
    progress (None without course geometry)."""
    rules, j = state.rules, state.judge
    if rules.boundaries_m.shape[1] == 0:
        return None
    ends = rules.boundaries_m[1 if j.reverse[i] else 0]
    return int(np.searchsorted(ends, j.best_progress[i] - rules.marker_lag_m, side="right"))


@dataclass
class FrameArrays:
    """An episode's frames and the commands that followed them, as logged:
    frame k+1 followed command k. Truth fields are 0 where a frame has none."""

    sensors: np.ndarray  # (n, count) bool
    markers: np.ndarray  # (n, 2) bool
    t_s: np.ndarray  # (n,) device time
    progress: np.ndarray  # (n,) ground truth, where has_truth
    off_track: np.ndarray
    has_truth: np.ndarray  # (n,) bool
    left: np.ndarray  # (m,) the commands, in order
    right: np.ndarray


@dataclass
class JudgedFrames:
    """The judge's view after each judged frame (the first n of the episode's)."""

    segments: np.ndarray
    t: np.ndarray
    error: np.ndarray
    seen: np.ndarray
    reward: np.ndarray  # of the transition into the frame (0 for the first)

    def cut(self, n: int) -> JudgedFrames:
        return JudgedFrames(
            *(a[:n] for a in (self.segments, self.t, self.error, self.seen, self.reward))
        )


@per_step
def _judge_frames(
    r,
    g,
    j,
    sensors,
    markers,
    t_s,
    left,
    right,
    progress,
    off_track,
    has_truth,
    reverse,
    segments,
    t,
    error,
    seen,
    reward,
):
    """Judge.begin then Judge.update over an episode's arrays; the frames
    judged and the summed reward (summed in order, as Judge.update does)."""
    begin_robot(r, g, j, 0, sensors[0:1], markers[0:1], t_s[0], progress[0], reverse)
    segments[0], t[0], error[0], seen[0], reward[0] = (
        j.segments[0],
        j.t[0],
        j.error[0],
        j.seen[0],
        0.0,
    )
    total = 0.0
    k = 1
    while k < t_s.size and k - 1 < left.size and j.end[0] == RUNNING:
        rew = update_robot(
            r,
            g,
            j,
            0,
            sensors[k : k + 1],
            markers[k : k + 1],
            t_s[k],
            left[k - 1],
            right[k - 1],
            progress[k],
            off_track[k],
            has_truth[k],
        )
        total += rew
        segments[k], t[k], error[k], seen[k], reward[k] = (
            j.segments[0],
            j.t[0],
            j.error[0],
            j.seen[0],
            rew,
        )
        k += 1
    return k, total


def warm_up(rules: EpisodeRules, geometry: ArrayGeometry, controller=None) -> None:
    """Load the rules' compiled kernels (and the controller's) now, on a blank
    frame with and without ground truth: loading them at an episode's first
    frame takes ~0.2 s, longer than a robot's watchdog waits for its first
    command. Once loaded, a call costs microseconds."""
    for truth in (None, GroundTruth(0.0, 0.0, 0.0, 0.0, 0.0)):
        judge = Judge(rules, geometry)
        blank = SensorFrame(0, 0.0, 0, 0, truth)
        judge.begin(blank, False)
        judge.update(blank, 0.0, 0.0)
    if controller is not None:
        controller.act(
            Observation(judge.sensors, judge.markers, judge.state.error, judge.state.seen)
        )
        controller.reset(ONE)


def operator_verdict(result: EpisodeResult, segments: int, total: int) -> EpisodeResult:
    """The try as a referee credits it: `segments` completed, the score of
    eq (28) from them, and 'complete' when they are the whole course."""
    return replace(
        result,
        segments=segments,
        score=score_value(float(segments), result.time_s),
        judge="operator",
        end="complete" if segments >= total else result.end,
    )
