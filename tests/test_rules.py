import math

import numpy as np
import pytest
from numba import njit

from hil.rules import (
    COMPLETE,
    JUDGES,
    LINE_LOST,
    RUNNING,
    TIMEOUT,
    WRONG_WAY,
    ArrayGeometry,
    EpisodeRules,
    EpisodeState,
    error_of_row,
    reward_value,
    score,
)

GEOM = ArrayGeometry(np.array([(15.5 - i) * 0.005 for i in range(32)]), 0.10)


@njit
def _errors(sensors, lateral, ahead, e, seen):
    for i in range(sensors.shape[0]):
        e[i], seen[i] = error_of_row(sensors, i, lateral, ahead)


def line_error(sensors: np.ndarray, geometry: ArrayGeometry) -> tuple[np.ndarray, np.ndarray]:
    """`error_of_row`, compiled as the rules call it, for every row of a (N, count) boolean array."""
    n = sensors.shape[0]
    e, seen = np.zeros(n), np.zeros(n, bool)
    _errors(np.ascontiguousarray(sensors, bool), geometry.lateral_m, geometry.ahead_m, e, seen)
    return e, seen


def reward(e_before, e_after, duty_left, duty_right, off_centre_s) -> np.ndarray:
    """`reward_value` (eq 25) over arrays broadcast together."""
    args = np.broadcast_arrays(
        *(np.asarray(v, float) for v in (e_before, e_after, duty_left, duty_right, off_centre_s))
    )
    return np.array([reward_value(*row) for row in zip(*(a.ravel() for a in args))]).reshape(
        args[0].shape
    )


def row(*on):
    r = np.zeros((1, 32), bool)
    r[0, list(on)] = True
    return r


def test_error_is_the_angle_at_m_to_the_mean_active_sensor():
    # sensors 15 and 16 straddle the centre: mean 0
    e, seen = line_error(row(15, 16), GEOM)
    assert e[0] == 0 and seen[0]
    # sensors 0..3 are at +77.5, +72.5, +67.5, +62.5 mm: mean 70 mm to the left
    e, _ = line_error(row(0, 1, 2, 3), GEOM)
    assert e[0] == pytest.approx(math.atan2(0.070, 0.10))
    e, _ = line_error(row(31), GEOM)
    assert e[0] == pytest.approx(-math.atan2(0.0775, 0.10))
    e, seen = line_error(row(), GEOM)
    assert not seen[0] and e[0] == 0


def test_reward_eq25_hand_worked():
    # |e| drops 0.3 -> 0.1, duties 0.8 and 0.4, off-centre for 0.5 s:
    # 0.2 + 0.6 - 0.5 * 0.1 = 0.75
    assert reward(
        np.array([-0.3]), np.array([0.1]), np.array([0.8]), np.array([0.4]), np.array([0.5])
    )[0] == pytest.approx(0.75)
    # on the line, full speed, error unchanged: the speed term only
    assert reward(np.zeros(1), np.zeros(1), np.ones(1), np.ones(1), np.zeros(1))[0] == 1.0


def test_score_eq28_hand_worked():
    # 32 segments in 16 s: 320 - 0.5; 8 in 20 s: 80 - 2.5; none in 3 s: -3
    assert score(np.array([32, 8, 0]), np.array([16.0, 20.0, 3.0])).tolist() == [319.5, 77.5, -3.0]


RULES = EpisodeRules.make(segments=2, time_limit_s=1.0, max_speed_m_s=1.0)


def begin(n=1, progress=None, rules=RULES):
    st = EpisodeState(rules, GEOM, n)
    ones = np.ones(n, bool)
    st.begin(
        ones,
        np.repeat(row(15, 16), n, 0),
        np.zeros((n, 2), bool),
        np.zeros(n),
        None if progress is None else np.zeros(n),
    )
    return st


def frame(st, t, sensors=None, marker=False, duty=1.0, progress=None):
    markers = np.array([[marker, False]])
    return st.update(
        row(15, 16) if sensors is None else sensors,
        markers,
        np.array([t]),
        np.array([duty]),
        np.array([duty]),
        None if progress is None else np.array([progress]),
    )


def test_markers_count_segments_and_completion_ends_the_episode():
    st = begin()
    frame(st, 0.01)
    frame(st, 0.10, marker=True)  # 0.1 m of commanded travel: counts
    frame(st, 0.11, marker=True)  # still on the same marker: no new edge
    assert st.segments[0] == 1 and st.end[0] == RUNNING
    frame(st, 0.12)
    frame(st, 0.20, marker=True)
    assert st.segments[0] == 2 and st.end[0] == COMPLETE
    assert st.scores()[0] == pytest.approx(20 - 0.20 / 2)
    # once ended, later frames change nothing
    frame(st, 0.5, marker=False)
    assert st.t[0] == pytest.approx(0.20)


def test_a_robot_wiggling_over_one_marker_counts_it_once():
    st = begin()
    frame(st, 0.10, marker=True)
    for k in range(10):  # off and on again without driving forward
        frame(st, 0.11 + 0.02 * k, marker=False, duty=0.0)
        frame(st, 0.12 + 0.02 * k, marker=True, duty=0.0)
    assert st.segments[0] == 1


def test_line_lost_after_the_grace_period_and_error_is_held():
    st = begin()
    frame(st, 0.01, sensors=row(0, 1))
    held = st.error[0]
    frame(st, 0.02, sensors=row())
    frame(st, 0.05, sensors=row())
    assert st.end[0] == RUNNING and st.error[0] == held and not st.seen[0]
    frame(st, 0.06, sensors=row())  # 0.05 s since the line was last seen
    assert st.end[0] == LINE_LOST


def test_wrong_way_needs_ground_truth_and_timeout_truncates():
    truth = RULES._replace(judge_code=JUDGES.index("truth"))
    st = begin(progress=True, rules=truth)
    frame(st, 0.01, progress=0.30)
    frame(st, 0.02, progress=0.25)
    assert st.end[0] == RUNNING
    frame(st, 0.03, progress=0.19)
    assert st.end[0] == WRONG_WAY
    # judged by the markers, the ends come from the frames alone: the truth
    # is recorded, not used (what a robot without truth would have been judged)
    st = begin(progress=True)
    for t, p in ((0.01, 0.30), (0.02, 0.25), (0.03, 0.19)):
        frame(st, t, progress=p)
    assert st.end[0] == RUNNING
    st = begin()
    frame(st, 1.0)
    assert st.end[0] == TIMEOUT


def test_off_centre_time_accumulates_and_resets():
    st = begin()
    frame(st, 0.01, sensors=row(0))
    frame(st, 0.02, sensors=row(0))
    assert st.off_centre_s[0] == pytest.approx(0.02)
    frame(st, 0.03, sensors=row(15, 16))
    assert st.off_centre_s[0] == 0


def test_a_rise_on_either_marker_bit_counts():
    st = begin()
    both = lambda st, t, l, r: st.update(
        row(15, 16),
        np.array([[l, r]]),
        np.array([t]),  # noqa: E731
        np.ones(1),
        np.ones(1),
    )
    both(st, 0.08, True, False)  # left rises after 8 cm: counts
    both(st, 0.16, True, True)  # right rises 8 cm later while left is still on
    assert st.segments[0] == 2


def test_timeout_at_exactly_the_limit_despite_summed_periods():
    st = EpisodeState(EpisodeRules.make(segments=2, time_limit_s=0.6, max_speed_m_s=1.0), GEOM, 1)
    st.begin(np.ones(1, bool), row(15, 16), np.zeros((1, 2), bool), np.zeros(1))
    t = 0.0
    for _ in range(60):
        t += 0.01  # 60 x 0.01 sums to 0.5999999999999999
        st.update(row(15, 16), np.zeros((1, 2), bool), np.array([t]), np.zeros(1), np.zeros(1))
    assert st.end[0] == TIMEOUT
