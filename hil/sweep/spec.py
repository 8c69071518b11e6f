"""The sweep specification: a TOML file of learners, parameter values, seeds,
tracks and robots (docs/sweep.md), read and validated like a track: an error
names the file, the field and what was expected (ConfigError, exit status 2).

`points(spec)` expands it into the sweep's points in a fixed order, which is
the order of the table.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from devices.world.config import ConfigError, Section, read_toml
from hil.controllers.pd import P_DEFAULTS, PD_DEFAULTS
from hil.learning.actions import MIMO_SETS, MISO_SETS
from hil.learning.encoding import DEFAULT_BUCKETS
from hil.learning.learners import CHOSEN, LEARNERS, MAX_HOLD, MIMO_UPDATES, PAPER_LEARNERS, within
from hil.options.arguments import MAX_BUCKETS, MAX_EPISODES, MAX_SEEDS, MAX_TRIES
from hil.options.setup import BASELINES as SETUP_BASELINES, LEARNING_RANGES

BASELINES = tuple(SETUP_BASELINES)
LEARNER_NAMES = (*LEARNERS, *BASELINES)
# what each kind of learner may vary: its exploration constant, the trainer's
# parameters and the state's buckets; a baseline, its gains
LEARNING_PARAMS = ("alpha", "gamma", "q_init", "buckets", "hold")
PARAMS = {
    **{
        name: ("beta" if c.annealing else "epsilon", *LEARNING_PARAMS)
        for name, c in LEARNERS.items()
    },
    "p": ("base", "kp"),
    "pd": ("base", "kp", "kd"),
}
# each parameter's bounds: (low, low included, high, high included); None: no bound
RANGES = {
    **LEARNING_RANGES,
    "q_init": (-1e6, True, 1e6, True),
    "buckets": (1, True, MAX_BUCKETS, True),
    "hold": (1, True, MAX_HOLD, True),
    "base": (-1.0, True, 1.0, True),
    "kp": (0.0, True, 1e3, True),
    "kd": (0.0, True, 1e3, True),
}
INTEGER_PARAMS = ("buckets", "hold")
# A point trained with the chosen defaults (hil.learning.learners.CHOSEN) says
# so in its key, by a hash of them: a point file made with other defaults (the
# paper's, before they were chosen, or an earlier choice) is not taken for it.
CHOSEN_TAG = hashlib.sha256(json.dumps(CHOSEN, sort_keys=True).encode()).hexdigest()[:12]
MAX_SAMPLES = 100_000
MAX_VALUES = 10_000
MAX_POINTS = 1_000_000  # each point is a training run: more is a mistake


@dataclass(frozen=True)
class LearnerSpec:
    name: str
    actions: str | None  # None: the learner's own set
    settings: tuple[dict, ...]  # each setting: parameter -> value, in PARAMS order
    mimo_update: str | None = None  # sa-mimo: None keeps the learner's own


@dataclass(frozen=True)
class SweepSpec:
    source: str
    learners: tuple[LearnerSpec, ...]
    seeds: tuple[int, ...]
    train_tracks: tuple[str, ...]
    eval_tracks: tuple[str, ...]
    robots: tuple[str, ...]
    episodes: int
    tries: int
    eval_seed: int | None  # None: each point's tries are drawn from its own seed
    paper_defaults: bool = False  # unvaried parameters: the paper's, not the chosen ones


@dataclass(frozen=True)
class Point:
    """One agent to train (or one baseline to drive) and evaluate: a learner
    with one setting, on one training track and robot, with one seed."""

    index: int  # its row order in the table
    learner: str
    actions: str | None
    params: tuple[tuple[str, float | int], ...]
    seed: int
    train_track: str
    robot: str
    mimo_update: str | None = None
    paper_defaults: bool = False

    @property
    def settings(self) -> dict:
        return dict(self.params)

    @property
    def baseline(self) -> bool:
        return self.learner in BASELINES

    @property
    def buckets(self) -> int:
        return int(self.settings.get("buckets", DEFAULT_BUCKETS))

    def key(self, spec: SweepSpec) -> dict:
        """Everything the point's result depends on: the same key, the same result."""
        return {
            "learner": self.learner,
            "actions": self.actions,
            "params": self.settings,
            "seed": self.seed,
            "train_track": self.train_track,
            "robot": self.robot,
            "episodes": 0 if self.baseline else spec.episodes,
            "tries": spec.tries,
            "eval_tracks": list(spec.eval_tracks),
            "eval_seed": self.seed if spec.eval_seed is None else spec.eval_seed,
            # only where they apply, so that the points of earlier sweeps keep their keys
            **({"mimo_update": self.mimo_update} if self.mimo_update else {}),
            **({"defaults": CHOSEN_TAG} if not (self.baseline or self.paper_defaults) else {}),
        }

    def ident(self, spec: SweepSpec) -> str:
        """A name for the point's file, from its key alone (so --resume finds
        it again even if the spec gained other points)."""
        text = json.dumps(self.key(spec), sort_keys=True)
        return f"{self.learner}-s{self.seed}-" + hashlib.sha256(text.encode()).hexdigest()[:16]


def _string_list(doc: Section, key: str, default: list[str] | None = None) -> tuple[str, ...]:
    doc._seen.add(key)
    value = doc.table.get(key, default)
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
        raise doc.fail(key, "a name or a list of names (built-in or .toml paths)", value)
    return tuple(value)


def _seeds(doc: Section) -> tuple[int, ...]:
    doc._seen.add("seeds")
    value = doc.table.get("seeds")
    if value is None:
        raise doc.fail("seeds", "a count (seeds 0..N-1) or a list of seeds (field is missing)")
    if isinstance(value, int) and not isinstance(value, bool):
        if not 1 <= value <= MAX_SEEDS:
            raise doc.fail("seeds", f"a count between 1 and {MAX_SEEDS}", value)
        return tuple(range(value))
    ok = (
        isinstance(value, list)
        and value
        and len(value) <= MAX_SEEDS
        and all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2**32 for s in value)
    )
    if not ok:
        raise doc.fail(
            "seeds", f"a count or a list of at most {MAX_SEEDS} seeds between 0 and 2^32 - 1", value
        )
    if len(set(value)) != len(value):
        raise doc.fail("seeds", "distinct seeds", value)
    return tuple(value)


def _check_value(sec: Section, name: str, value: Any) -> float | int:
    low, low_in, high, high_in = RANGES[name]
    integer = name in INTEGER_PARAMS
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, int if integer else (int, float)):
        raise sec.fail(name, f"{kind}, a list of them, or a range table", value)
    if not within(value, RANGES[name]):
        bound = f"{'>=' if low_in else '>'} {low:g}" + (
            "" if high is None else f" and {'<=' if high_in else '<'} {high:g}"
        )
        raise sec.fail(name, f"{kind} {bound}", value)
    return int(value) if integer else float(value)


def _range(sec: Section, name: str, table: dict, search: str) -> dict:
    """A range table {low, high[, count][, log]}, checked."""
    r = Section(sec.source, table, f"{sec._name(name)}")
    integer = name in INTEGER_PARAMS
    low = _check_value(sec, name, r.integer("low") if integer else r.number("low"))
    high = _check_value(sec, name, r.integer("high") if integer else r.number("high"))
    if high < low:
        raise r.fail("high", f"at least low ({low:g})", high)
    log = r.boolean("log", False)
    if log and low <= 0:
        raise r.fail("low", "a number > 0 with log = true", low)
    count = r.integer("count", low=1, high=MAX_VALUES) if search == "grid" else None
    r.finish()
    return {"low": low, "high": high, "log": log, "count": count}


def _grid_values(name: str, r: dict) -> list:
    space = np.geomspace if r["log"] else np.linspace
    values = space(r["low"], r["high"], r["count"])
    if name in INTEGER_PARAMS:
        return sorted({int(round(v)) for v in values})
    return [float(v) for v in values]


def _draw(name: str, value, rng: np.random.Generator):
    """One random value of a parameter: from a list, or a range (uniform, or
    log-uniform with log = true)."""
    if isinstance(value, list):
        return value[int(rng.integers(len(value)))]
    low, high = value["low"], value["high"]
    if name in INTEGER_PARAMS:
        return int(rng.integers(low, high + 1))
    if value["log"]:
        return float(math.exp(rng.uniform(math.log(low), math.log(high))))
    return float(rng.uniform(low, high))


def _learner(sec: Section) -> LearnerSpec:
    name = sec.string("name", choices=LEARNER_NAMES)
    actions = mimo_update = None
    if name in LEARNERS and not LEARNERS[name].action_set.mimo:  # MISO: 9 or 5 levels
        actions = sec.string("actions", LEARNERS[name].actions, choices=MISO_SETS)
    if name == "sa-mimo":  # given, or None: the learner's own (the key stays as it was)
        actions = sec.string("actions", None, choices=MIMO_SETS) if sec.has("actions") else None
        mimo_update = (
            sec.string("mimo_update", None, choices=MIMO_UPDATES)
            if sec.has("mimo_update")
            else None
        )
    search = sec.string("search", "grid", choices=("grid", "random"))
    values: dict[str, Any] = {}
    for param in PARAMS[name]:
        if not sec.has(param):
            continue
        sec._seen.add(param)
        raw = sec.table[param]
        if isinstance(raw, dict):
            values[param] = _range(sec, param, raw, search)
        elif isinstance(raw, list):
            if not raw or len(raw) > MAX_VALUES:
                raise sec.fail(param, f"a list of 1 to {MAX_VALUES} values", raw)
            checked = [_check_value(sec, param, v) for v in raw]
            if len(set(checked)) != len(checked):
                raise sec.fail(param, "distinct values", raw)
            values[param] = checked
        else:
            values[param] = [_check_value(sec, param, raw)]
    if search == "grid":
        axes = [(p, _grid_values(p, v) if isinstance(v, dict) else v) for p, v in values.items()]
        # counted from the axes' lengths before any setting is made: three axes
        # of 10,000 values would be 10^12 settings
        count = math.prod(len(vals) for _, vals in axes)
        if count > MAX_SAMPLES:
            raise sec.fail(
                "search",
                f"a grid of at most {MAX_SAMPLES:,} settings (this one has"
                f" {' x '.join(str(len(v)) for _, v in axes)} = {count:,});"
                f' use search = "random"',
            )
        settings = tuple(
            dict(zip([p for p, _ in axes], combo))
            for combo in itertools.product(*(vals for _, vals in axes))
        )
    else:
        samples = sec.integer("samples", low=1, high=MAX_SAMPLES)
        rng = np.random.default_rng(sec.integer("seed", 0, low=0))
        settings = tuple({p: _draw(p, v, rng) for p, v in values.items()} for _ in range(samples))
    sec.finish()
    return LearnerSpec(name, actions, settings, mimo_update)


def load_spec(path: str | Path) -> SweepSpec:
    """The sweep spec at `path`, validated (ConfigError naming file, field, expectation)."""
    path = Path(path)
    doc = Section(str(path), read_toml(path, "sweep spec"))
    seeds = _seeds(doc)
    train = _string_list(doc, "train_tracks", ["paper-train"])
    evals = _string_list(doc, "eval_tracks", ["paper-complex"])
    robots = _string_list(doc, "robots", ["paper"])
    # each setting is trained on every robot, track and seed: the points are
    # counted as the learners' settings are made, and refused past MAX_POINTS
    per_setting = len(seeds) * len(train) * len(robots)
    learners, count = [], 0
    for sec in doc.tables("learner"):
        learners.append(_learner(sec))
        count += len(learners[-1].settings) * per_setting
        if count > MAX_POINTS:
            raise doc.fail(
                "learner",
                f"a sweep of at most {MAX_POINTS:,} points (settings x"
                f" robots x train_tracks x seeds); this one has {count:,} by"
                f" {sec.where}",
            )
    learners = tuple(learners)
    episodes = doc.integer("episodes", 2000, low=1, high=MAX_EPISODES)
    tries = doc.integer("tries", 5, low=1, high=MAX_TRIES)
    eval_seed = doc.integer("eval_seed", low=0) if doc.has("eval_seed") else None
    paper_defaults = doc.boolean("paper_defaults", False)
    doc.finish()
    base = path.parent
    # a file named in the spec is found beside the spec, as a track's include would be
    local = lambda names: tuple(
        str(base / n)
        if (n.endswith(".toml") or "/" in n)  # noqa: E731
        and not Path(n).is_absolute()
        else n
        for n in names
    )
    return SweepSpec(
        str(path),
        learners,
        seeds,
        local(train),
        local(evals),
        local(robots),
        episodes,
        tries,
        eval_seed,
        paper_defaults,
    )


def points(spec: SweepSpec) -> list[Point]:
    """Every point of the sweep, in table order: learner (as listed), setting,
    robot, training track, seed."""
    out = []
    for ls in spec.learners:
        for setting in ls.settings:
            params = tuple((p, setting[p]) for p in PARAMS[ls.name] if p in setting)
            for robot, track, seed in itertools.product(spec.robots, spec.train_tracks, spec.seeds):
                out.append(
                    Point(
                        len(out),
                        ls.name,
                        ls.actions,
                        params,
                        seed,
                        track,
                        robot,
                        ls.mimo_update,
                        spec.paper_defaults,
                    )
                )
    return out


def defaults(learner_name: str, paper: bool = False) -> dict:
    """What a parameter the spec does not vary is, for the table."""
    if learner_name == "p":
        return dict(P_DEFAULTS)
    if learner_name == "pd":
        return dict(PD_DEFAULTS)
    c = (PAPER_LEARNERS if paper else LEARNERS)[learner_name]
    out = {
        "alpha": c.alpha,
        "gamma": c.gamma,
        "q_init": c.q_init,
        "buckets": DEFAULT_BUCKETS,
        "hold": c.hold,
        "mimo_update": c.mimo_update if learner_name == "sa-mimo" else None,
    }
    out["beta" if c.annealing else "epsilon"] = c.beta if c.annealing else c.epsilon
    return out


__all__ = ["ConfigError", "Point", "SweepSpec", "LearnerSpec", "load_spec", "points", "defaults"]
