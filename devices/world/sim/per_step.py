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

- it allocates nothing: numba refuses to compile an allocation there (a
  typing error, or "NRT required but not enabled" for a slice assignment,
  which may copy), so this one cannot slip through;
- it returns no array and stores none where it outlives the call;
- what it calls either is `per_step` too or is inlined (inline="always");
  a plain njit function it calls first is compiled the same way, since numba
  passes the option on.

Should a numba drop the option, `per_step` is plain `njit(cache=True)`:
slower, never wrong.
"""
from __future__ import annotations

from numba import njit
from numba.core.options import DefaultOptions

_NO_COUNTS = {"_nrt": False} if hasattr(DefaultOptions, "_nrt") else {}


def per_step(func=None, **options):
    """njit(cache=True) without reference counting, for a function that
    allocates no array and returns none (see the module's rules)."""
    decorate = njit(cache=True, **_NO_COUNTS, **options)
    return decorate if func is None else decorate(func)
