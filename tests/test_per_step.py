"""per_step: kernels compiled without numba's reference counts. They must
compute what plain njit computes, and refuse what they cannot do safely."""

import types

import numpy as np
import pytest
from numba import njit
from numba.core.errors import NumbaError

from devices.world.sim.per_step import ReturnsAnArray, per_step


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
    def copies_a_slice(dst, src):  # numba's slice assignment may allocate a copy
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


# ---- the project's own per_step functions hold to the rules ----------------------------------


def _dispatchers_called_by(kernel) -> set:
    """The numba functions `kernel`'s body names, directly (f(...)) or
    through a module (physics.step_robot(...))."""
    from numba.core.registry import CPUDispatcher

    code, scope = kernel.py_func.__code__, kernel.py_func.__globals__
    names = set(code.co_names)
    found = set()
    for name in names:
        value = scope.get(name)
        if isinstance(value, CPUDispatcher):
            found.add(value)
        elif isinstance(value, types.ModuleType):
            found.update(
                v for v in (getattr(value, n, None) for n in names) if isinstance(v, CPUDispatcher)
            )
    return found


def _ours(kernels) -> list:
    """The project's per_step functions (not this file's examples)."""
    return [
        k
        for k in kernels
        if k.py_func.__module__.split(".")[0] in ("devices", "hil", "logs", "tui")
    ]


def _is_inlined(dispatcher) -> bool:
    return dispatcher.targetoptions.get("inline") == "always"


def test_every_function_a_per_step_function_calls_is_per_step_or_inlined():
    import hil.eval.batch_tries  # noqa: E401,F401  (their kernels)
    from devices.world.sim.per_step import KERNELS

    kernels = set(KERNELS)
    wrong = []
    for kernel in _ours(KERNELS):
        seen, todo = set(), [kernel]
        while todo:  # through inlined functions, whose bodies are the kernel's
            for callee in _dispatchers_called_by(todo.pop()):
                if callee in kernels or callee in seen:
                    continue
                if not _is_inlined(callee):
                    wrong.append(
                        f"{kernel.py_func.__qualname__} calls {callee.py_func.__module__}."
                        f"{callee.py_func.__qualname__}"
                    )
                seen.add(callee)
                todo.append(callee)
    assert not wrong, wrong


def test_a_per_step_function_that_returns_an_array_is_refused_at_compile_time():
    """A counted caller takes a returned array as its own reference and frees
    it early (the process aborts); numba refuses a new array or a view, and
    per_step refuses an argument handed back."""

    @per_step
    def row(a, i):
        return a[i]

    @per_step
    def same(a):
        return a

    @per_step
    def pair(a):
        return 1.0, a

    with pytest.raises(NumbaError):
        row(np.zeros((2, 2)), 0)
    with pytest.raises(
        ReturnsAnArray, match="same returns array.*a per_step function returns no array"
    ):
        same(np.zeros(2))
    with pytest.raises(ReturnsAnArray, match="pair returns"):
        pair(np.zeros(2))
