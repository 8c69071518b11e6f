"""Running a sweep: its points packed into batches for the batched trainer,
each batch trained and evaluated (`run_batch`), and the results as one table.

A point's result depends on its own settings and seed alone (the trainer's
agents share nothing; see tests/test_sweep.py), so the table is the same for
any packing of the points into batches, any number of workers and either
engine (hil/sweep/engines.py); rows are sorted by point.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from devices.world.profiles import RobotProfile, resolve_profile
from devices.world.tracks import Track, resolve_track
from hil.controllers.pd import make_p, make_pd
from hil.controllers.q_agent import QController
from hil.eval.batch_tries import evaluate_batch
from hil.files import atomic_write
from hil.judge import EpisodeResult
from hil.learning.agent_file import Agent
from hil.learning.encoding import StateEncoder
from hil.learning.learners import learner as learner_preset
from hil.learning.trainer import BatchTrainer
from hil.sweep.spec import Point, SweepSpec, defaults

CURVE_WINDOW = 100  # the learning-curve summary: the last 100 training episodes
# the table's columns, in order; a parameter a learner does not have is empty (null in JSON)
PARAM_COLUMNS = (
    "actions",
    "mimo_update",
    "epsilon",
    "beta",
    "alpha",
    "gamma",
    "q_init",
    "buckets",
    "hold",
    "base",
    "kp",
    "kd",
)
COLUMNS = (
    "index",
    "point",
    "learner",
    *PARAM_COLUMNS,
    "seed",
    "robot",
    "train_track",
    "eval_track",
    "episodes",
    "tries",
    "eval_seed",
    "best_score",
    "completion_rate",
    "mean_lap_s",
    "mean_score",
    "curve_last100_mean",
    "curve_last100_complete",
    "curve_best",
)


@dataclass(frozen=True)
class Worlds:
    """The robots and tracks a sweep names, loaded once by the driver and
    shipped to the workers (which may be on machines without the files)."""

    robots: dict[str, RobotProfile]
    tracks: dict[str, Track]

    @classmethod
    def of(cls, spec: SweepSpec) -> Worlds:
        return cls(
            {r: resolve_profile(r) for r in spec.robots},
            {t: resolve_track(t) for t in (*spec.train_tracks, *spec.eval_tracks)},
        )


@dataclass
class PointResult:
    point: Point
    record: dict  # what DIR/points/<ident>.json holds
    agent: Agent | None = None  # the trained agent, when asked for


def batches(points: list[Point], batch_size: int) -> list[list[Point]]:
    """The points packed into batches of at most `batch_size` agents; a batch
    shares the trainer's robot, track and state encoding (its buckets), and
    baselines, which do not train, go in batches of their own."""
    groups: dict[tuple, list[Point]] = {}
    for p in points:
        groups.setdefault((p.baseline, p.robot, p.train_track, p.buckets), []).append(p)
    return [g[k : k + batch_size] for g in groups.values() for k in range(0, len(g), batch_size)]


def auto_batch_size(todo: int, workers: int, cap: int = 64) -> int:
    """Enough batches to keep every worker busy, none so big that a killed
    sweep loses much: at most `cap` agents each."""
    return max(1, min(cap, math.ceil(todo / max(1, workers))))


def evaluate_controllers(
    controllers: list, profile: RobotProfile, track: Track, tries: int, seeds: list[int]
) -> list[list[EpisodeResult]]:
    """Each controller's tries (directions and device seeds from its seed),
    the five-try protocol of `hil eval --device sim`, all controllers of one
    seed in one batch on the batched simulator (hil.eval.batch_tries: equal try for
    try to the one-robot loop, tested there)."""
    out: list[list[EpisodeResult] | None] = [None] * len(controllers)
    for seed in sorted(set(seeds)):
        which = [i for i, s in enumerate(seeds) if s == seed]
        results = evaluate_batch(
            [controllers[i] for i in which], profile, track, tries=tries, seed=seed
        )
        for i, r in zip(which, results):
            out[i] = r
    return out


def _curve_summary(score: np.ndarray, end: np.ndarray, steps: np.ndarray) -> dict:
    last = slice(max(0, len(score) - CURVE_WINDOW), len(score))
    return {
        "curve_last100_mean": float(score[last].mean()),
        "curve_last100_complete": float((end[last] == 1).mean()),
        "curve_best": float(score.max()),
        "steps": int(steps.sum()),
    }  # steps: for throughput


def _tries_summary(tries: list[EpisodeResult]) -> dict:
    laps = [t.time_s for t in tries if t.end == "complete"]
    return {
        "best_score": max(t.score for t in tries),
        "completion_rate": len(laps) / len(tries),
        "mean_lap_s": float(np.mean(laps)) if laps else None,
        "mean_score": float(np.mean([t.score for t in tries])),
        "scores": [t.score for t in tries],
        "ends": [t.end for t in tries],
        "times": [t.time_s for t in tries],
    }


def _config(p: Point):
    params = {k: v for k, v in p.settings.items() if k != "buckets"}
    return learner_preset(
        p.learner, paper=p.paper_defaults, actions=p.actions, mimo_update=p.mimo_update, **params
    )


def _baseline(p: Point, profile: RobotProfile):
    make = make_p if p.learner == "p" else make_pd
    return make(profile.ts_s, **p.settings)


def run_batch(
    spec: SweepSpec, worlds: Worlds, batch: list[Point], keep_agents: bool = False, threads: int = 0
) -> list[PointResult]:
    """Train the batch's agents together (baselines: none to train), then
    evaluate each on every evaluation track. `threads`: the trainer's cores
    in this process (0: numba's default, every core)."""
    if threads:
        import numba

        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    first = batch[0]
    profile = worlds.robots[first.robot]
    agents: list[Agent | None] = [None] * len(batch)
    curves: list[dict] = [{} for _ in batch]
    if first.baseline:
        controllers = [_baseline(p, profile) for p in batch]
    else:
        encoder = StateEncoder.for_profile(profile, first.buckets)
        trainer = BatchTrainer(
            profile,
            worlds.tracks[first.train_track],
            [_config(p) for p in batch],
            [p.seed for p in batch],
            spec.episodes,
            encoder,
        )
        trainer.run()
        meta = {"track": first.train_track, "robot": profile.name, "encoder": encoder.describe()}
        agents = [trainer.agent(i, meta) for i in range(len(batch))]
        for i in range(len(batch)):
            log = trainer.curve(i)
            curves[i] = _curve_summary(log.score, log.end, log.steps)
        controllers = [QController(a) for a in agents]
    eval_seeds = [p.seed if spec.eval_seed is None else spec.eval_seed for p in batch]
    by_track = {
        t: evaluate_controllers(controllers, profile, worlds.tracks[t], spec.tries, eval_seeds)
        for t in spec.eval_tracks
    }
    out = []
    for i, p in enumerate(batch):
        evals = {t: _tries_summary(by_track[t][i]) for t in spec.eval_tracks}
        record = {"point": p.ident(spec), "key": p.key(spec), "curve": curves[i], "eval": evals}
        out.append(PointResult(p, record, agents[i] if keep_agents else None))
    return out


# ---- the points' files and the table -------------------------------------------------------


def point_path(out: Path, p: Point, spec: SweepSpec) -> Path:
    return out / "points" / f"{p.ident(spec)}.json"


def write_point(out: Path, spec: SweepSpec, result: PointResult) -> None:
    """One finished point, atomically: a killed sweep has it whole or not at all."""
    with atomic_write(point_path(out, result.point, spec), "w") as f:
        f.write(json.dumps(result.record, indent=1, sort_keys=True) + "\n")


def read_point(out: Path, spec: SweepSpec, p: Point) -> dict | None:
    """The point's record if DIR holds it for these very settings, else None."""
    path = point_path(out, p, spec)
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return None  # missing, or not ours: computed again
    return record if record.get("key") == p.key(spec) else None


def rows_of(spec: SweepSpec, p: Point, record: dict) -> list[dict]:
    """The point's table rows, one per evaluation track."""
    used = {**defaults(p.learner, p.paper_defaults), **p.settings}
    params = {c: used.get(c) for c in PARAM_COLUMNS}
    params["actions"] = None if p.baseline else _config(p).actions
    params["mimo_update"] = None if p.baseline or p.learner != "sa-mimo" else _config(p).mimo_update
    rows = []
    for track in spec.eval_tracks:
        e = record["eval"][track]
        rows.append(
            {
                "index": p.index,
                "point": record["point"],
                "learner": p.learner,
                **params,
                "seed": p.seed,
                "robot": p.robot,
                "train_track": p.train_track,
                "eval_track": track,
                "episodes": record["key"]["episodes"],
                "tries": spec.tries,
                "eval_seed": record["key"]["eval_seed"],
                **{k: e[k] for k in ("best_score", "completion_rate", "mean_lap_s", "mean_score")},
                **{k: record["curve"].get(k) for k in COLUMNS if k.startswith("curve_")},
            }
        )
    return rows


def table(spec: SweepSpec, pts: list[Point], records: dict[int, dict]) -> list[dict]:
    """Every row, sorted by point (then evaluation track, in the spec's order)."""
    return [
        row
        for p in sorted(pts, key=lambda q: q.index)
        for row in rows_of(spec, p, records[p.index])
    ]


def _cell(v) -> str:
    if v is None:
        return ""
    return repr(v) if isinstance(v, float) else str(v)


def table_csv(rows: Iterable[dict]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in rows:
        w.writerow([_cell(r[c]) for c in COLUMNS])
    return buf.getvalue()


def write_table(out: Path, rows: list[dict]) -> list[Path]:
    """DIR/table.csv and DIR/table.json, each written atomically."""
    with atomic_write(out / "table.csv", "w") as f:
        f.write(table_csv(rows))
    with atomic_write(out / "table.json", "w") as f:
        f.write(json.dumps(rows, indent=1) + "\n")
    return [out / "table.csv", out / "table.json"]
