"""`per_step`: how the code that runs every step of every robot is compiled.

numba counts the references to every array a compiled function holds: each
array of each tuple a function takes is counted up as the function begins and
down as it ends, each count an atomic add behind a call, and numba's pruning
pass removes few of them in functions of this size. A training step hands the
simulator's, the judge's and the agents' tuples (some 80 arrays) to the
physics, the rules and its own inlined pieces: about 120 counts a step, which
were more than half of its time. Without them the trainer runs 2.1x the
agent-steps per second (`benchmarks/train_throughput.py`, 50 agents), with
the same results bit for bit.

A function that allocates no array and returns none needs no counts: whoever
calls it holds every array it is given for as long as the call lasts.
`per_step` compiles such functions with numba's runtime off (its `_nrt`
option, the one numba's own tests use), so they count nothing. The rules for
a `per_step` function:

- it allocates nothing: numba refuses to compile an allocation in its own
  body or an inlined one (a typing error, or "NRT required but not enabled"
  for a slice assignment, which may copy);
- it returns no array and stores none where it outlives the call: numba
  does not refuse that, and a counted caller given such an array frees it
  too early;
- what it calls is `per_step` too or inlined (inline="always"). A plain njit
  function it calls is compiled without counts if this is its first caller,
  with them if another was (the cache does not tell the two apart), so an
  allocation there could leak rather than be refused.

Two of these are checked: a signature that returns an array fails its
compile (`ReturnsAnArray`), and `tests/test_per_step.py` checks that every
function a `per_step` function of ours calls, directly or through inlined
ones, is `per_step` or inlined.

Should a numba drop the option, `per_step` is plain `njit(cache=True)`:
slower, never wrong.
"""

from __future__ import annotations

from numba import njit
from numba.core import types
from numba.core.options import DefaultOptions

_NO_COUNTS = {"_nrt": False} if hasattr(DefaultOptions, "_nrt") else {}


# every per_step function, for tests/test_per_step.py to hold to the rules
KERNELS: list = []


class ReturnsAnArray(TypeError):
    """A per_step function was compiled to return an array."""


def _holds_an_array(t) -> bool:
    return isinstance(t, types.Buffer) or (
        isinstance(t, types.BaseTuple) and any(_holds_an_array(m) for m in t.types)
    )


def per_step(func=None, **options):
    """njit(cache=True) without reference counting, for a function that
    allocates no array and returns none (see the module's rules). Each
    signature is checked as numba compiles it: one that returns an array
    fails the compile (ReturnsAnArray)."""

    def decorate(f):
        kernel = njit(cache=True, **_NO_COUNTS, **options)(f)
        add = kernel.add_overload

        def checked(cres):
            if _holds_an_array(cres.signature.return_type):
                raise ReturnsAnArray(
                    f"{f.__module__}.{f.__qualname__} returns"
                    f" {cres.signature.return_type}: a per_step function"
                    f" returns no array (devices/world/sim/per_step.py)"
                )
            add(cres)

        kernel.add_overload = checked  # every compile and cache load comes through it
        KERNELS.append(kernel)
        return kernel

    return decorate if func is None else decorate(func)
