"""A controller as a C header for the firmware's stand-alone mode
(`hil export-policy`, devices/firmware/src/policy.c).

A Q-learning agent becomes its greedy action for every state. The state is
computed on board from the count and the index sum of the active sensors:
the bench's error is atan2 of the mean lateral position, which only depends
on the mean index sum / count, so each bucket boundary becomes the largest
mean index (a fraction num / den) that still lands at or above it. The
exporter derives those fractions from the bench's own encoder for every
count and sum the array can produce, and checks that the integer rule gives
the same bucket for each. P and PD gains become the formula of
hil/controllers/pd.py, evaluated in float on board.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from devices.protocol.messages import duty_to_wire
from hil.controllers.pd import PDController
from hil.learning.agent_file import Agent
from hil.learning.encoding import StateEncoder, symbol
from hil.learning.qlearning import greedy

# how every header written here begins (hil fil --standalone checks it)
HEADER_MARKER = "/* Written by hil export-policy"


class ExportError(ValueError):
    """The controller cannot be expressed for the firmware."""


@dataclass(frozen=True)
class PolicyHeader:
    text: str
    kind: str  # "q" or "pd"
    states: int  # table rows (q); 0 for pd


def _c_array(ctype: str, name: str, values) -> str:
    body = ", ".join(str(int(v)) for v in values)
    return f"static const {ctype} {name}[{len(values)}] PROGMEM = {{{body}}};"


def mean_index_symbol(count: int, total: int, encoder: StateEncoder, profile) -> int:
    """The bench's bucket for a reading whose active sensors have this count
    and index sum (the line at mean index total / count)."""
    half = 0.5 * (profile.sensor_count - 1)
    lateral = (half - total / count) * profile.sensor_pitch_m
    return symbol(
        math.atan2(lateral, profile.array_ahead_of_com_m), True, encoder.buckets, encoder.e_max
    )


def achievable(sensors: int):
    """Every (count, index sum) a reading of `sensors` sensors can have."""
    for count in range(1, sensors + 1):
        low = count * (count - 1) // 2
        high = count * (2 * sensors - count - 1) // 2
        for total in range(low, high + 1):
            yield count, total


def bucket_thresholds(encoder: StateEncoder, profile) -> list[Fraction]:
    """For k = 1 .. buckets - 1: the largest mean index whose bucket is >= k,
    checked to give the encoder's bucket for every reading the array can make."""
    by_mean: dict[Fraction, int] = {}
    for count, total in achievable(profile.sensor_count):
        by_mean[Fraction(total, count)] = mean_index_symbol(count, total, encoder, profile)
    means = sorted(by_mean)
    for a, b in itertools.pairwise(means):
        if by_mean[b] > by_mean[a]:
            raise ExportError(
                "the bucket does not fall as the line moves right; the encoder"
                " cannot be written as thresholds"
            )
    thresholds = []
    for k in range(1, encoder.buckets):
        at_or_above = [m for m in means if by_mean[m] >= k]
        if not at_or_above:
            raise ExportError(f"bucket {k} is never reached by this sensor array")
        thresholds.append(max(at_or_above))
    for count, total in achievable(profile.sensor_count):
        if onboard_bucket(count, total, thresholds) != by_mean[Fraction(total, count)]:
            raise ExportError(
                f"the integer bucket rule differs from the encoder at"
                f" {count} sensors, index sum {total}"
            )
    return thresholds


def onboard_bucket(count: int, total: int, thresholds: list[Fraction]) -> int:
    """The firmware's integer rule (policy.c), for checking it here."""
    return sum(1 for t in thresholds if total * t.denominator <= t.numerator * count)


def q_policy(agent: Agent, profile, source: str) -> PolicyHeader:
    enc, aset = agent.encoder, agent.config.action_set
    expected = StateEncoder.for_profile(profile, enc.buckets, enc.previous)
    if not math.isclose(expected.e_max, enc.e_max, rel_tol=1e-12):
        raise ExportError(
            f"the agent's encoder (e_max {enc.e_max:.6f} rad) was made for another"
            f" sensor array than robot '{profile.name}' ({expected.e_max:.6f} rad);"
            f" pass the --robot it was trained with"
        )
    if agent.config.hold != 1:
        raise ExportError(
            f"the agent holds each action for {agent.config.hold} samples; the"
            f" firmware's stand-alone policy decides every sample: export an"
            f" agent trained with --hold 1"
        )
    if enc.buckets % 2 == 0:
        # the centre boundary then sits at e = 0, where the bench's float sum
        # of sensor positions decides the bucket by rounding (+-1e-17)
        raise ExportError(
            f"the agent has {enc.buckets} error buckets; an even count puts a"
            f" bucket boundary at the centred line, where the bench's bucket"
            f" depends on float rounding and the firmware's cannot match it:"
            f" train with an odd --buckets"
        )
    thresholds = bucket_thresholds(enc, profile)
    for t in thresholds:
        if t.numerator > 0xFFFF or t.denominator > 0xFFFF:
            raise ExportError(f"threshold {t} does not fit 16 bits")
    left, right = [], []
    for s in range(enc.states):
        a0 = greedy(agent.q[0], s, aset.size)
        a1 = greedy(agent.q[1], s, aset.size) if aset.mimo else a0
        left.append(duty_to_wire(float(aset.left[a0])))
        right.append(duty_to_wire(float(aset.right[a1])))
    text = "\n".join(
        [
            f"{HEADER_MARKER} from {source}: {agent.config.name}, seed {agent.seed},",
            f" * {enc.describe()}; robot '{profile.name}'. Duties in units of 1e-4. */",
            "#define POLICY_KIND POLICY_Q",
            f"#define POLICY_SENSORS {profile.sensor_count}",
            f"#define POLICY_BUCKETS {enc.buckets}",
            f"#define POLICY_PREVIOUS {int(enc.previous)}",
            "/* bucket > k while sum / count <= NUM[k] / DEN[k] (sum: of the active sensors' indices) */",
            _c_array("uint16_t", "POLICY_THRESHOLD_NUM", [t.numerator for t in thresholds]),
            _c_array("uint16_t", "POLICY_THRESHOLD_DEN", [t.denominator for t in thresholds]),
            "/* state -> duty */",
            _c_array("int16_t", "POLICY_LEFT", left),
            _c_array("int16_t", "POLICY_RIGHT", right),
            "",
        ]
    )
    return PolicyHeader(text, "q", enc.states)


def pd_policy(controller: PDController, profile, source: str) -> PolicyHeader:
    gains = {k: float(np.asarray(getattr(controller, k))[0]) for k in ("base", "kp", "kd")}
    f = lambda v: f"{v!r}f"
    text = "\n".join(
        [
            (
                f"{HEADER_MARKER} from {source}: {controller.name} with base"
                f" {gains['base']:g}, kp {gains['kp']:g}, kd {gains['kd']:g}; robot '{profile.name}'. */"
            ),
            "#define POLICY_KIND POLICY_PD",
            f"#define POLICY_SENSORS {profile.sensor_count}",
            f"#define POLICY_PITCH_M {f(profile.sensor_pitch_m)}",
            f"#define POLICY_AHEAD_M {f(profile.array_ahead_of_com_m)}",
            f"#define POLICY_TS_S {f(profile.ts_s)}",
            f"#define POLICY_BASE {f(gains['base'])}",
            f"#define POLICY_KP {f(gains['kp'])}",
            f"#define POLICY_KD {f(gains['kd'])}",
            "",
        ]
    )
    return PolicyHeader(text, "pd", 0)
