"""Ctrl-C and SIGTERM as the commands take them.

Either signal raises KeyboardInterrupt in the main thread, as Ctrl-C does by
default, so that every device loop commands zero duty on its way out and a
training keeps what it trained. Two moments are different:

- While numba compiles in the main thread. An exception raised there can
  land in one of LLVM's callbacks into Python, which drops it and leaves the
  library half built: numba then fails as it saves it to its cache
  ("RuntimeError: no compiled object yet"), and the command ends in a
  traceback with nothing saved. So the signal is held, said at once, and
  raised as the compile ends (numba's "numba:compiler_lock" event, which
  spans the cache look-up, the compile and the save).
- While a command writes what it has (`saving`): the agent, the curve, the
  figures, the log. Stopping there would lose the work the signal means to
  keep, so the signal is said (what is being written) and the writing goes on;
  `saving` tells afterwards that one came.

Messages are written with os.write: a handler that printed could interrupt a
print to the same stream (a reentrant call, a RuntimeError)."""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from numba.core import event

SIGNALS = (signal.SIGINT, signal.SIGTERM)


@dataclass
class _State:
    prog: str = "hil"
    compiling: int = 0  # depth of numba's compiler lock in the main thread
    compiles: int = 0  # of its compiles proper (not cache loads)
    held: bool = False  # a signal came during a compile
    held_said: bool = False
    saving: Saving | None = None


_state = _State()


def _say(text: str) -> None:
    try:
        os.write(2, f"{_state.prog}: {text}\n".encode())
    except OSError:  # stderr closed: nothing to say it on
        pass


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _handler(signum, frame) -> None:
    if _state.saving is not None:
        _state.saving.interrupted = True
        _say(f"interrupted; {_state.saving.describe()}")
        return
    if _state.compiling > 0:
        _state.held = True
        if _state.compiles > 0:  # a cache load is over in moments: said if a compile follows
            _say_held()
        return
    raise KeyboardInterrupt


def _say_held() -> None:
    if not _state.held_said:
        _state.held_said = True
        _say(
            "interrupted; stopping as soon as the compile in progress ends (numba cannot be"
            " stopped halfway; what it compiled is cached for the next run)"
        )


class _Depth(event.Listener):
    """Counts the main thread's nesting in one kind of numba event."""

    def __init__(self, field: str) -> None:
        self.field = field

    def on_start(self, ev) -> None:
        if _main_thread():
            setattr(_state, self.field, getattr(_state, self.field) + 1)

    def on_end(self, ev) -> None:
        if _main_thread():
            setattr(_state, self.field, getattr(_state, self.field) - 1)


class _CompilerLock(_Depth):
    def on_end(self, ev) -> None:
        super().on_end(ev)
        if _main_thread() and _state.compiling == 0 and _state.held and _state.saving is None:
            _state.held = _state.held_said = False
            raise KeyboardInterrupt  # the lock is released: numba's work is whole


class _Compile(_Depth):
    def on_start(self, ev) -> None:
        super().on_start(ev)
        if _main_thread() and _state.held:
            _say_held()  # held during a cache look-up, and now a compile starts


event.register("numba:compiler_lock", _CompilerLock("compiling"))
event.register("numba:compile", _Compile("compiles"))


@contextmanager
def installed(prog: str) -> Iterator[None]:
    """The handler for SIGINT and SIGTERM within the block, messages headed
    `prog`; the previous handlers after it. Only the main thread can set
    handlers: elsewhere (a test calling main in a thread) nothing changes."""
    if not _main_thread():
        yield
        return
    _state.prog, _state.held, _state.held_said = prog, False, False
    previous = {sig: signal.signal(sig, _handler) for sig in SIGNALS}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            # None: the handler was not Python's; the default is what we can give back
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)


class Saving:
    """What is being written, for the line a signal gets meanwhile."""

    def __init__(self, describe: Callable[[str], str]) -> None:
        self._describe = describe
        self.now = ""  # the part being written
        self.interrupted = False  # a signal came meanwhile

    def step(self, now: str) -> None:
        self.now = now

    def describe(self) -> str:
        return self._describe(self.now)


@contextmanager
def saving(describe: Callable[[str], str]) -> Iterator[Saving]:
    """Within the block a signal does not stop the command: it is said,
    `describe(what is being written now)` after 'interrupted; ', and noted
    (Saving.interrupted). A signal held by a compile is noted the same way."""
    record = Saving(describe)
    before, _state.saving = _state.saving, record
    if _state.held:
        record.interrupted, _state.held, _state.held_said = True, False, False
    try:
        yield record
    finally:
        _state.saving = before
