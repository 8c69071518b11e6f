"""What a sweep's Ray workers share with the driver: the same `hil`, and so
the same compiled kernels.

Ray puts the folder the driver stands in when it starts Ray first on every
worker's sys.path, and makes it the workers' working folder (unless a runtime
env names a working_dir, which Ray would upload and unpack elsewhere: other
paths, so another numba cache key). Started from a checkout while the driver
runs an installed hil, the workers imported the checkout's: other code than
the driver's, and every worker compiled the kernels cold (issue 29: 404 s
against 9.4 s). So Ray is started from the folder that holds the driver's own
`hil` (`from_drivers_hil`), and every task first checks that its worker runs
the driver's hil (`mismatch`), the sweep failing in one line if not. On the
same files a worker computes the driver's numba cache key, and on this
machine (where it inherits the driver's NUMBA_CACHE_DIR) finds the driver's
cache folder and loads the kernels the driver compiled; on an empty cache the
driver compiles them first (`warm_up`), once, rather than every worker at once."""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import os
import socket
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from devices.numba_cache import PACKAGES
from hil.sweep.run import Worlds, batches, run_batch
from hil.sweep.spec import Point, SweepSpec


class WrongWorker(RuntimeError):
    """A Ray worker runs another hil than the driver."""


def hil_home() -> Path:
    """The folder that holds the `hil` package this process imported."""
    import hil

    return Path(hil.__file__).resolve().parents[1]


def code_digest(root: Path, packages: tuple[str, ...] = PACKAGES) -> str:
    """A hash of the content of every .py file of `packages` under `root`:
    the same code on any machine, wherever it is installed."""
    digest = hashlib.sha256()
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            digest.update(f"{path.relative_to(root).as_posix()}\0".encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


@dataclass(frozen=True)
class Origin:
    """Where a process's hil comes from, and where its kernels are cached."""

    host: str
    package: str  # the hil package's folder, resolved
    code: str  # code_digest of the packages beside it
    cache: str  # numba's cache folder ("" for numba's default)


def here() -> Origin:
    """This process's Origin."""
    return _here()


@functools.cache  # the files read once per process
def _here() -> Origin:
    import numba

    home = hil_home()
    return Origin(
        socket.gethostname(),
        str(home / "hil"),
        code_digest(home),
        str(numba.config.CACHE_DIR or ""),
    )


def mismatch(driver: Origin, worker: Origin) -> str | None:
    """Why `worker` may not run the driver's tasks, or None. Another machine
    must run the same code (installed anywhere); this machine, the same files,
    for the kernels the driver compiled to be the workers' too."""
    if worker.code != driver.code:
        return (
            f"the Ray worker on {worker.host} runs other code than the driver: hil from"
            f" {worker.package}, the driver's from {driver.package} on {driver.host};"
            f" install the same hil on every node"
        )
    if worker.host == driver.host and worker.package != driver.package:
        return (
            f"the Ray workers import hil from {worker.package}, the driver from"
            f" {driver.package}: start Ray (ray start) from the driver's environment"
        )
    return None


def run_checked(driver: Origin, task, *args):
    """A Ray task's body: `task(*args)` once this worker is found to run the
    driver's hil (WrongWorker if not)."""
    problem = mismatch(driver, here())
    if problem is not None:
        raise WrongWorker(problem)
    return task(*args)


def cache_is_empty() -> bool:
    """numba's cache folder holds no kernel at all: nothing of this source
    was compiled on this machine yet (a new install, an edit)."""
    import numba

    folder = numba.config.CACHE_DIR
    return bool(folder) and not any(Path(folder).rglob("*.nbi"))


def warm_up_points(todo: list[Point]) -> list[Point]:
    """One point of each kind of learner (or baseline) among `todo`."""
    kinds: dict[tuple, Point] = {}
    for p in todo:
        kinds.setdefault((p.learner, p.actions, p.mimo_update), p)
    return list(kinds.values())


def warm_up(spec: SweepSpec, worlds: Worlds, todo: list[Point]) -> None:
    """Compile in this process the kernels the sweep's tasks load: two
    episodes and one try of one point of each kind. Before the tasks on an
    empty cache, so that the workers on this machine load them instead of
    each compiling them all at the same time (the cores compiling the same
    code twice: docs/sweep.md, "How long it takes")."""
    tiny = dataclasses.replace(spec, episodes=2, tries=1, eval_tracks=spec.eval_tracks[:1])
    points = warm_up_points(todo)
    for batch in batches(points, len(points)):
        run_batch(tiny, worlds, batch)


def refusal(exc: BaseException) -> str | None:
    """The line to stop a sweep with when a task failed because its worker
    cannot run the driver's hil: it runs another (WrongWorker), or could not
    load the task's arguments (a hil that fails to import, or lacks what the
    driver sent); None for any other failure."""
    from ray.exceptions import RaySystemError, RayTaskError

    cause = exc.cause if isinstance(exc, RayTaskError) else None
    if isinstance(cause, WrongWorker):
        return str(cause)
    if isinstance(cause, RaySystemError):
        first = next((line for line in str(cause).splitlines() if line.strip()), "")
        return (
            f"a Ray worker could not load the sweep's task: {first} (do the workers import the"
            f" driver's hil? docs/sweep.md, Engines)"
        )
    return None


@contextlib.contextmanager
def from_drivers_hil() -> Iterator[None]:
    """Within the block, the working folder is the one that holds the
    driver's hil (for ray.init: see the module's text), the one before
    after it. Only ray.init runs within: no thread of a sweep, and no file
    of it written, sees the change."""
    before = os.getcwd()
    os.chdir(hil_home())
    try:
        yield
    finally:
        os.chdir(before)
