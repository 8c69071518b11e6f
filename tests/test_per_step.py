"""per_step: kernels compiled without numba's reference counts. They must
compute what plain njit computes, and refuse what they cannot do safely."""
import numpy as np
import pytest
from numba import njit
from numba.core.errors import NumbaError

from devices.world.sim.per_step import per_step


def _accumulate(total, values, i):
    for k in range(values.shape[1]):
        total[i] += values[i, k]


def test_a_per_step_function_computes_what_njit_computes():
    values = np.arange(12.0).reshape(3, 4)
    counted, uncounted = njit(_accumulate), per_step(_accumulate)
    a, b = np.zeros(3), np.zeros(3)
    for i in range(3):
        counted(a, values, i)
        uncounted(b, values, i)
    assert a.tolist() == b.tolist() == [6.0, 22.0, 38.0]


def test_it_compiles_without_reference_counting():
    uncounted = per_step(_accumulate)
    uncounted(np.zeros(1), np.ones((1, 2)), 0)
    assert uncounted.targetoptions.get("_nrt") is False


def test_an_allocation_in_a_per_step_function_is_refused_at_compile_time():
    @per_step
    def allocates(n):
        return np.zeros(n).sum()

    @per_step
    def copies_a_slice(dst, src):       # numba's slice assignment may allocate a copy
        dst[0, :2] = src[0, :2]

    with pytest.raises(NumbaError):
        allocates(3)
    with pytest.raises(NumbaError, match="NRT required but not enabled"):
        copies_a_slice(np.zeros((1, 2)), np.ones((1, 2)))


def test_a_per_step_caller_and_a_counted_caller_share_a_per_step_callee():
    """The trainer calls the physics and the rules without counts; the
    one-robot loop calls the same functions from counted code."""
    leaf = per_step(_accumulate)

    @per_step
    def uncounted_caller(total, values):
        for i in range(total.size):
            leaf(total, values, i)

    @njit
    def counted_caller(total, values):
        for i in range(total.size):
            leaf(total, values, i)

    values = np.ones((4, 3))
    a, b = np.zeros(4), np.zeros(4)
    uncounted_caller(a, values)
    counted_caller(b, values)
    assert a.tolist() == b.tolist() == [3.0] * 4
