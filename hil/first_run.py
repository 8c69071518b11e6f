"""The first run's compile, said before it starts.

numba compiles a kernel only when its cache holds none for this state of the
source (devices.numba_cache gives each state a folder of its own); otherwise
it loads it in well under a second. Compiling takes long: about 20 s for the
simulator and a controller, a minute or more for the batched trainer. numba
broadcasts a "numba:compile" event as it starts a compile, after it has
looked in its cache and found nothing to load (numba.core.dispatcher), so
listening for that event tells exactly when a compile is starting: never on
a warm cache, always on a cold one, whatever the command and whichever
kernels it needs. Within a scope (`announcing`) the first compile of one of
our kernels is announced once, with what the scope compiles and about how
long it takes here; numba's own helpers compile in moments and are not."""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

from numba.core import event

from devices.numba_cache import PACKAGES


@dataclass(frozen=True)
class Stage:
    """What a piece of work compiles on its first run, and about how long
    that takes on a quiet machine with an empty cache (README, "The first run
    on a machine": hil eval 6.5 s; hil train 52 s, of which the trainer's kernels
    about two thirds and the best episode's replay a third)."""

    what: str
    about_s: int

    def line(self) -> str:
        return f"compiling {self.what} (first run, about {self.about_s} s; cached after)"


SIMULATOR = Stage("the simulator and the controllers", 10)
TRAINER = Stage("the simulator and learners", 40)
BEST_EPISODE = Stage("the replay of the best episode", 20)
BATCH = Stage("the batched simulator and evaluation", 30)
KERNELS = Stage("the bench's kernels", 10)

# what each command compiles (the TUI, which owns the terminal, says its own)
_BY_COMMAND = {
    "train": TRAINER,
    "reproduce": TRAINER,
    "sweep": TRAINER,
    "tune": BATCH,
    "eval": SIMULATOR,
    "emulate": SIMULATOR,
    "fil": SIMULATOR,
    "check-robot": SIMULATOR,
    "tui": None,
}


def stage_of(args) -> Stage | None:
    """What the command of `args` compiles on its first run: the learners
    for a training on the batched simulator, the simulator for one on a
    device, ...; None for the terminal UI."""
    command = getattr(args, "command", "")
    if command == "train" and getattr(args, "device", None) is not None:
        return SIMULATOR
    return _BY_COMMAND.get(command, KERNELS)


@dataclass
class _Scope:
    stage: Stage
    say: Callable[[str], None]
    packages: tuple[str, ...]
    said: bool = field(default=False)


_scopes: list[_Scope] = []  # innermost last
_lock = threading.Lock()


class _CompileListener(event.Listener):
    def on_start(self, ev) -> None:
        dispatcher = (ev.data or {}).get("dispatcher")
        module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
        with _lock:
            scope = _scopes[-1] if _scopes else None
            if scope is None or scope.said or module.partition(".")[0] not in scope.packages:
                return
            scope.said = True
        scope.say(scope.stage.line())

    def on_end(self, ev) -> None:
        pass


_listener = _CompileListener()
event.register("numba:compile", _listener)


@contextmanager
def announcing(
    stage: Stage | None, say: Callable[[str], None], packages: tuple[str, ...] = PACKAGES
) -> Iterator[None]:
    """Within the block, `say(stage.line())` as the first compile of a kernel
    of `packages` starts, in any thread; nothing when the cache has them all
    (or when `stage` is None). An inner block announces its own stage."""
    if stage is None:
        yield
        return
    scope = _Scope(stage, say, packages)
    with _lock:
        _scopes.append(scope)
    try:
        yield
    finally:
        with _lock:
            _scopes.remove(scope)
