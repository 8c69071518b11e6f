"""Where a sweep's batches run: `local` (this process, or a pool of worker
processes) or `ray` (Ray tasks, on this machine or a cluster). Each engine
calls `done(results)` in the driver as each batch finishes, in whatever order
they finish; the table does not depend on it."""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

from hil.errors import UsageError
from hil.files import make_folders
from hil.learning.agent_file import save_agent
from hil.sweep import ray_workers
from hil.sweep.run import (
    PointResult,
    Worlds,
    auto_batch_size,
    batches,
    read_point,
    run_batch,
    table,
    write_point,
    write_table,
)
from hil.sweep.spec import Point, SweepSpec, points

ENGINES = ("local", "ray")
PARENT_POLL_S = 0.25  # how often a pool worker checks that the sweep lives
Done = Callable[[list[PointResult]], None]


def cores() -> int:
    return os.cpu_count() or 1


def run_local(
    spec: SweepSpec,
    worlds: Worlds,
    batches: list[list[Point]],
    workers: int,
    keep_agents: bool,
    done: Done,
) -> None:
    """One worker: the batches in turn in this process, the trainer on every
    core. More: a pool of processes, a batch each at a time, the cores shared
    out among them (numba's threads), so N workers never run N x cores threads."""
    if workers <= 1 or len(batches) <= 1:
        for b in batches:
            done(run_batch(spec, worlds, b, keep_agents))
        return
    threads = max(1, cores() // workers)
    # spawn, not fork: the parent may already run numba's thread pool, which a fork would copy
    pool = ProcessPoolExecutor(
        min(workers, len(batches)),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=watch_parent,
        initargs=(os.getpid(),),
    )
    try:
        pending = {pool.submit(run_batch, spec, worlds, b, keep_agents, threads) for b in batches}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in finished:
                done(f.result())
    except BaseException:
        # Ctrl-C or SIGTERM: the batches in progress are lost anyway (--resume
        # runs them again), so stop their processes rather than wait for them
        workers_now = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in workers_now:
            proc.terminate()
        raise
    pool.shutdown()


def watch_parent(parent: int) -> None:
    """A pool worker's start: end this worker when the sweep's process dies.
    A SIGKILL gives the pool no chance to stop its workers, which then wait
    on its queue for ever; an orphan's parent becomes another process, which
    a thread here sees within PARENT_POLL_S (the trainer's kernels release
    the GIL). Windows keeps an orphan's parent id: there the watch never fires."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)  # no clean-up to run: the batch is lost either way

    threading.Thread(target=watch, name="hil-parent-watch", daemon=True).start()


def _ray():
    try:
        import ray
    except ImportError:
        raise UsageError(
            "--engine ray needs Ray, which is not installed: pip install 'hil[ray]'"
            " (or use --engine local)"
        ) from None
    return ray


@contextlib.contextmanager
def ray_session(workers: int | None, address: str | None) -> Iterator[int]:
    """Ray for the sweep: with no `address` started on this machine with
    `workers` CPUs (default: all), else the cluster there joined; yields the
    CPUs it has, and stops on the way out the Ray it started. Started from
    the folder of the driver's hil, so that the workers import it too
    (hil.sweep.ray_workers)."""
    ray = _ray()
    started = not ray.is_initialized()
    if started:
        try:
            with ray_workers.from_drivers_hil():
                _init(ray, workers, address)
        except ConnectionError as exc:
            raise UsageError(f"--address {address}: no Ray cluster there ({exc})") from None
    try:
        yield int(ray.cluster_resources().get("CPU", 1))
    finally:
        if started:
            ray.shutdown()


def _init(ray, workers: int | None, address: str | None) -> None:
    if address is None:
        ray.init(
            num_cpus=workers or cores(),
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=False,
        )
    else:
        ray.init(address=address, log_to_driver=False, configure_logging=False)


def run_ray(
    spec: SweepSpec, worlds: Worlds, batches: list[list[Point]], keep_agents: bool, done: Done
) -> None:
    """Each batch a Ray task of one CPU (its trainer on one thread), in a
    ray_session; as many run at once as the cluster has CPUs. A worker that
    runs another hil than this process refuses its task, and the sweep stops
    with its reason (hil.sweep.ray_workers.mismatch)."""
    ray = _ray()
    task = ray.remote(num_cpus=1)(ray_workers.run_checked)
    shared = (ray.put(ray_workers.here()), run_batch, ray.put(spec), ray.put(worlds))
    pending = [task.remote(*shared, b, keep_agents, 1) for b in batches]
    try:
        while pending:
            finished, pending = ray.wait(pending, num_returns=1)
            try:
                results = ray.get(finished[0])
            except ray.exceptions.RayTaskError as exc:
                refused = ray_workers.refusal(exc)
                if refused is not None:
                    raise UsageError(refused) from None
                raise
            done(results)
    except BaseException:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise


@dataclass
class SweepRun:
    spec: SweepSpec
    points: list[Point]
    rows: list[dict]
    records: dict[int, dict]  # each point's record (DIR/points/), by its index
    computed: int  # points trained and evaluated by this run
    reused: int  # points --resume found in DIR
    batches: int
    elapsed_s: float
    files: list[Path]


def run_sweep(
    spec: SweepSpec,
    out: Path,
    engine: str = "local",
    workers: int | None = None,
    address: str | None = None,
    batch_size: int = 0,
    resume: bool = False,
    keep_agents: bool = False,
    progress: Callable[[int, int, float], None] | None = None,
) -> SweepRun:
    """The sweep `spec` into folder `out`: each finished point to
    out/points/<point>.json as it finishes, then the table (table.csv,
    table.json) from all of them. `progress(done, total, elapsed_s)` after
    each batch. With `resume`, points already in `out` are not run again."""
    t0 = time.perf_counter()
    if engine not in ENGINES:
        raise UsageError(f"unknown engine '{engine}' (expected one of {', '.join(ENGINES)})")
    if engine == "ray":
        _ray()  # not installed: say so before any work
    pts = points(spec)
    worlds = Worlds.of(spec)  # a bad track or robot name fails here, before any work
    folder = out / "points"
    if not resume and folder.is_dir() and any(folder.glob("*.json")):
        raise UsageError(
            f"{out} already holds a sweep's points; pass --resume to continue it,"
            f" or choose another --out"
        )
    make_folders("--out", out, folder, *([out / "agents"] if keep_agents else []))
    records: dict[int, dict] = {}
    if resume:
        for p in pts:
            found = read_point(out, spec, p)
            if found is not None:
                records[p.index] = found
    reused = len(records)
    todo = [p for p in pts if p.index not in records]

    def done(results: list[PointResult]) -> None:
        for r in results:
            if r.agent is not None:
                save_agent(r.agent, out / "agents" / f"{r.record['point']}.npz")
            write_point(out, spec, r)  # last: a point on disk has its agent too
            records[r.point.index] = r.record
        if progress is not None:
            progress(len(records) - reused, len(todo), time.perf_counter() - t0)

    with contextlib.ExitStack() as stack:
        if engine == "ray" and todo and address is None and ray_workers.cache_is_empty():
            ray_workers.warm_up(spec, worlds, todo)  # the workers here find them compiled
        if engine == "ray" and todo:
            cpus = stack.enter_context(ray_session(workers, address))
            workers = workers or cpus  # a cluster's CPUs are known once joined
        # local: one process by default, the trainer's threads on every core:
        # faster here than a pool, which pays its start and shares the cores
        # (docs/sweep.md, benchmarks/sweep_engines.py --rate)
        workers = workers or 1
        packed = batches(todo, batch_size or auto_batch_size(len(todo), workers))
        if engine == "local":
            run_local(spec, worlds, packed, workers, keep_agents, done)
        elif packed:
            run_ray(spec, worlds, packed, keep_agents, done)
    rows = table(spec, pts, records)
    files = write_table(out, rows)
    return SweepRun(
        spec, pts, rows, records, len(todo), reused, len(packed), time.perf_counter() - t0, files
    )
