"""The fit: a profile's fields that bring the simulated tries nearest the
logged ones, which of them the logs pin down, and how closely.

Least squares (scipy.optimize.least_squares, trust-region reflective, within
each field's physical range) on the residuals of hil.calibration.residuals.
A field is identified when the profile check (move it by its tolerance, let
the others make up for it) raises the cost past the 95% chi-square bound,
and its Gauss-Newton 95% half-interval (the covariance from the Jacobian,
scaled by the residuals' own variance when the model fits worse than the
logs' scatter) is within that tolerance; the others go back to the base's
values. Intervals of the identified fields come from a bootstrap over tries,
each resample's fit taken one Gauss-Newton step from the full fit (no new
simulations; docs/calibration.md says what that assumes).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.stats import chi2, qmc

from devices.world.config import ConfigError
from hil.calibration.candidate import BaseProfile
from hil.calibration.fields import DEFAULT_FIT, Field
from hil.calibration.logged import LoggedRuns
from hil.calibration.residuals import Scatter, try_residuals
from hil.calibration.simulate import simulate_tries

Z95 = 1.96
BOOTSTRAP = 2000
GN_STEPS = 2  # Gauss-Newton steps of each profiled edge
MAX_STEPS = 12  # simulations per field and fit, at most (a fit takes ~3-6)
INVALID = 50.0  # each residual of a candidate the loader refuses (a wall, not a slope)
# the Jacobian's forward steps: 5% of a size, 0.015 of duty for a fraction
STEP_LOG, STEP_LINEAR = 0.05, 0.3
SEARCH_LOG, SEARCH_LINEAR = 0.35, 2.0  # the search's reach: x/ 1.42 of a size, 2 steps
START_MARGIN = 0.5  # of a coordinate: half a linear field's step (2.5 ms of latency)


@dataclass(frozen=True)
class FieldFit:
    field: Field
    base: float
    value: float  # the fit, or the base's value when not identified
    low: float  # 95% interval (bootstrap over tries); the base's value if not identified
    high: float
    half_width: float  # of the Gauss-Newton 95% interval, in the field's units (inf: none)
    identified: bool

    def as_dict(self) -> dict:
        return {
            "field": self.field.name,
            "base": self.base,
            "value": self.value,
            "interval": [self.low, self.high],
            "identified": self.identified,
            "half_width_95": self.half_width if np.isfinite(self.half_width) else None,
        }


@dataclass(frozen=True)
class Calibration:
    fields: list[FieldFit]
    rms_base: float  # residual RMS, in the logs' scatter units, at the base profile
    rms_fit: float
    segment_error_base: float  # median |segment time error| / logged segment time, at the base
    segment_error_fit: float
    starts: int  # fits from different starting points that were compared
    evaluations: int
    tries: int
    replicated: bool  # the scatter came from repeated tries (else from floors)

    def values(self) -> dict[Field, float]:
        return {f.field: f.value for f in self.fields if f.identified}


class Objective:
    """Residuals of a set of fields' coordinates, counting simulations."""

    def __init__(
        self,
        base: BaseProfile,
        runs: LoggedRuns,
        replicas: int,
        progress: Callable[[int, float], None] | None,
    ) -> None:
        self.base, self.runs, self.replicas, self.progress = base, runs, replicas, progress
        self.scatter = Scatter(runs.tries)
        self.evaluations = 0
        self.rows = [len(self._one(t.stats, [t.stats])) for t in runs.tries]

    def _one(self, logged, simulated) -> np.ndarray:
        return try_residuals(logged, simulated, self.scatter, self.runs.rules.segments)

    def values(self, fields: list[Field], x: np.ndarray) -> dict[Field, float]:
        return {f: f.from_x(float(v), self.base.value(f)) for f, v in zip(fields, x)}

    def __call__(self, fields: list[Field], x: np.ndarray) -> np.ndarray:
        self.evaluations += 1
        try:
            profile = self.base.with_values(self.values(fields, x))
        except ConfigError:
            return np.full(sum(self.rows), INVALID)
        sims = simulate_tries(
            profile, self.runs.track, self.runs.rules, self.runs.tries, self.replicas
        )
        r = np.concatenate([self._one(t.stats, s) for t, s in zip(self.runs.tries, sims)])
        if self.progress is not None:
            self.progress(self.evaluations, float(np.sqrt(np.mean(r**2))))
        return r

    def segment_error(self, r: np.ndarray) -> float:
        """Median relative error of the segments' times, from residuals."""
        out, at = [], 0
        for t, rows in zip(self.runs.tries, self.rows):
            n = t.stats.segments
            logged = np.diff(t.stats.boundaries, prepend=0.0)
            out.extend(np.abs(r[at : at + n]) * self.scatter.time_s / np.maximum(logged, 1e-3))
            at += rows
        return float(np.median(out)) if out else 0.0


class Memo:
    """The residuals at the last point asked for: least_squares asks for
    them, then for the Jacobian at the same point, and a simulation is dear."""

    def __init__(self, fun: Callable[[np.ndarray], np.ndarray]) -> None:
        self.fun, self.x, self.r = fun, None, None

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if self.x is None or not np.array_equal(x, self.x):
            self.x, self.r = np.array(x, float), self.fun(x)
        return self.r


def forward_jacobian(fun: Memo, x: np.ndarray, fields: list[Field], upper) -> np.ndarray:
    """Forward differences with a fixed step per field (STEP_LOG, STEP_LINEAR).
    Fixed, because scipy's relative steps vanish at x = 0, the base profile,
    where every fit starts; large, because the statistics move in frames
    (10 ms) and sensors (5 mm), and the noise draws shift with the path, so a
    smaller step sees that staircase, not the slope."""
    r = fun(x)
    out = np.empty((r.size, x.size))
    for i, f in enumerate(fields):
        h = STEP_LOG if f.log else STEP_LINEAR
        if x[i] + h > upper[i]:
            h = -h  # at the upper bound: step down
        probe = np.array(x, float)
        probe[i] += h
        out[:, i] = (fun.fun(probe) - r) / h
    return out


def _covariance(jac: np.ndarray, r: np.ndarray) -> np.ndarray:
    m, p = jac.shape
    s2 = max(1.0, float(r @ r) / max(m - p, 1))
    info = jac.T @ jac
    if np.linalg.matrix_rank(info) < p:
        return np.full((p, p), np.inf)
    return s2 * np.linalg.inv(info)


def _half_widths(
    fields: list[Field], x: np.ndarray, cov: np.ndarray, base: BaseProfile
) -> list[float]:
    """Each field's Gauss-Newton 95% half-interval, in its units."""
    out = []
    for i, f in enumerate(fields):
        sd = np.sqrt(cov[i, i]) if np.isfinite(cov[i, i]) and cov[i, i] >= 0 else np.inf
        v = f.from_x(float(x[i]), base.value(f))
        out.append(
            float(v * (np.exp(Z95 * sd) - 1))
            if f.log and np.isfinite(sd)
            else float(Z95 * sd * f.step)
            if np.isfinite(sd)
            else np.inf
        )
    return out


def _bootstrap(fields, x, jac, r, rows, base, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """95% intervals of the fields' values over resampled tries (one
    Gauss-Newton step from the fit per resample). Each resample's step is
    taken relative to the step the tries as logged give: on a rough
    residual the fit stops where that step is not zero, and the interval is
    of how the tries move the fit, not of that offset."""
    rng = np.random.default_rng(seed)
    k = len(rows)
    try:
        own = -np.linalg.solve(jac.T @ jac, jac.T @ r)
    except np.linalg.LinAlgError:
        own = np.zeros(x.size)
    x = x - own
    draws = []
    for _ in range(BOOTSTRAP):
        w = np.repeat(np.bincount(rng.integers(0, k, k), minlength=k), rows).astype(float)
        jw = jac * w[:, None]
        try:
            step = -np.linalg.solve(jw.T @ jac, jw.T @ r)
        except np.linalg.LinAlgError:
            continue
        draws.append(x + step)
    d = np.array(draws)
    lo, hi = np.percentile(d, 2.5, axis=0), np.percentile(d, 97.5, axis=0)
    to = lambda q: np.array([f.from_x(float(v), base.value(f)) for f, v in zip(fields, q)])  # noqa: E731
    return to(lo), to(hi)


def _fit(objective: Objective, base: BaseProfile, fields: list[Field], x0: np.ndarray):
    lo, hi = (np.array(b) for b in zip(*(f.x_bounds(base.value(f)) for f in fields)))
    # Start inside the range by a margin: trust-region reflective scales each
    # step by the distance to the bound, so a field starting on one (no
    # latency, latency_ms = 0) would never leave it.
    margin = np.minimum(START_MARGIN, (hi - lo) / 4)
    x0 = np.clip(x0, lo + margin, hi - margin)
    residuals = Memo(lambda v: objective(fields, v))
    return least_squares(
        residuals,
        x0,
        jac=lambda v: forward_jacobian(residuals, v, fields, hi),
        bounds=(lo, hi),
        x_scale=1.0,
        max_nfev=MAX_STEPS * len(fields),
    )


def _search_box(fields: list[Field], base: BaseProfile) -> tuple[np.ndarray, np.ndarray]:
    """The coordinates the search covers: each field's own search range, or
    SEARCH_LOG either way for a size and SEARCH_LINEAR steps for a fraction,
    within its physical range."""
    lo, hi = [], []
    for f in fields:
        b = base.value(f)
        if f.search:
            a, z = f.to_x(f.search[0], b), f.to_x(f.search[1], b)
        else:
            span = SEARCH_LOG if f.log else SEARCH_LINEAR
            a, z = -span, span
        bl, bh = f.x_bounds(b)
        lo.append(max(a, bl))
        hi.append(min(z, bh))
    return np.array(lo), np.array(hi)


def _start_points(
    objective: Objective,
    base: BaseProfile,
    fields: list[Field],
    search: int,
    starts: int,
    seed: int,
) -> list[np.ndarray]:
    """Where the local fits start: the `starts` lowest-cost of the base and
    `search` points spread over the search box (a scrambled Sobol sequence).
    A closed loop's residual has many valleys (each period of latency, the
    noise draws that shift with the path), and a robot's fields can be far
    from the base's guess: a local fit from the base alone stops in the
    first valley it meets."""
    points = [np.zeros(len(fields))]
    if search and fields:
        lo, hi = _search_box(fields, base)
        # the first `search` of a power of two of them (scipy warns on other counts)
        sobol = qmc.Sobol(len(fields), scramble=True, seed=seed)
        unit = sobol.random_base2(int(np.ceil(np.log2(search))))[:search]
        points += list(lo + unit * (hi - lo))
    if len(points) <= starts:
        return points
    cost = [float(np.sum(objective(fields, x) ** 2)) for x in points]
    return [points[k] for k in np.argsort(cost, kind="stable")[:starts]]


def _core_start(
    objective: Objective,
    base: BaseProfile,
    fields: list[Field],
    search: int,
    starts: int,
    seed: int,
) -> list[np.ndarray]:
    """With more fields than the default set, one more start: the default
    fields' own fit, the others at the base's values. A search spread over
    six fields is too sparse to find the valley that four find (measured:
    docs/calibration.md), and more fields can only fit as well from there."""
    core = [k for k, f in enumerate(fields) if f.name in DEFAULT_FIT]
    if not core or len(core) == len(fields):
        return []
    sub = [fields[k] for k in core]
    fits = [
        _fit(objective, base, sub, x)
        for x in _start_points(objective, base, sub, search, starts, seed)
    ]
    x = np.zeros(len(fields))
    x[core] = min(fits, key=lambda f: f.cost).x
    return [x]


def _profiled_cost(
    objective: Objective,
    fields: list[Field],
    sol,
    i: int,
    edge: float,
    upper: np.ndarray,
    lower: np.ndarray,
) -> float:
    """The least cost with field i held at `edge` (a coordinate): the other
    fields follow the fit's Jacobian to where they make up for it best,
    then GN_STEPS Gauss-Newton steps on that Jacobian refine them (one
    simulation each). An approximation of the profile likelihood, which
    re-fits the others in full: a ridge along which two fields trade off
    (a dead band against a current limit) shows as a small rise here."""
    others = [k for k in range(len(fields)) if k != i]
    jo = sol.jac[:, others]
    x = np.array(sol.x, float)
    x[i] = edge
    r = sol.fun + sol.jac[:, i] * (edge - sol.x[i])  # the linear guess at the edge
    best = np.inf
    for _ in range(GN_STEPS + 1):
        if others:
            step = np.linalg.lstsq(jo, -r, rcond=None)[0]
            x[others] = np.clip(x[others] + step, lower[others] + 1e-9, upper[others] - 1e-9)
        r = objective(fields, x)
        best = min(best, 0.5 * float(r @ r))
    return best


def _profile_rise(objective: Objective, base: BaseProfile, fields: list[Field], sol) -> list[float]:
    """For each field: how much the cost must rise (the smaller of the two
    edges) when the field is moved by its tolerance either way."""
    lower, upper = (np.array(b) for b in zip(*(f.x_bounds(base.value(f)) for f in fields)))
    values = objective.values(fields, sol.x)
    rises = []
    for i, f in enumerate(fields):
        v, tol = values[f], f.tolerance(values[f])
        costs = []
        for edge in (v - tol, v + tol):
            edge = min(max(edge, f.low), f.high)
            if edge == v:
                continue  # at the range's end: no room to move that way
            costs.append(
                _profiled_cost(objective, fields, sol, i, f.to_x(edge, base.value(f)), upper, lower)
            )
        rises.append(min(costs) - sol.cost if costs else np.inf)
    return rises


def calibrate(
    base: BaseProfile,
    runs: LoggedRuns,
    fields: tuple[Field, ...],
    replicas: int = 8,
    starts: int = 1,
    search: int = 0,
    progress: Callable[[int, float], None] | None = None,
    seed: int = 0,
) -> Calibration:
    """Fit `fields` (the best of `starts` fits, from the lowest-cost of the
    base and `search` points spread over the fields' ranges). A field is identified when moving it by its tolerance either
    way, the others making up for it as well as they can, raises the cost
    past the 95% chi-square bound, and its Gauss-Newton interval is that
    narrow too; the others go back to the base's values and the identified
    ones are fitted once more without them."""
    objective = Objective(base, runs, replicas, progress)
    r0 = objective([], np.zeros(0))
    active = list(fields)
    fits = [
        _fit(objective, base, active, x)
        for x in _start_points(objective, base, active, search, starts, seed)
        + _core_start(objective, base, active, search, starts, seed)
    ]
    best = min(fits, key=lambda f: f.cost)
    s2 = max(1.0, 2 * best.cost / max(best.fun.size - len(active), 1))
    needed = 0.5 * s2 * chi2.ppf(0.95, 1)
    widths = _half_widths(active, best.x, _covariance(best.jac, best.fun), base)
    rises = _profile_rise(objective, base, active, best)
    fitted = objective.values(active, best.x)
    keep = [
        f for i, f in enumerate(active) if rises[i] > needed and widths[i] <= f.tolerance(fitted[f])
    ]
    judged = dict(zip(active, widths))
    results: list[FieldFit] = []
    r_fit = r0
    if keep:
        x0 = np.array([best.x[active.index(f)] for f in keep])
        sol = best if keep == active else _fit(objective, base, keep, x0)
        r_fit = sol.fun
        widths = _half_widths(keep, sol.x, _covariance(sol.jac, sol.fun), base)
        lows, highs = _bootstrap(keep, sol.x, sol.jac, sol.fun, objective.rows, base, seed)
        fitted = objective.values(keep, sol.x)
        for i, f in enumerate(keep):
            results.append(
                FieldFit(
                    f, base.value(f), fitted[f], float(lows[i]), float(highs[i]), widths[i], True
                )
            )
    for f in fields:
        if f not in keep:
            v = base.value(f)
            results.append(FieldFit(f, v, v, v, v, judged[f], False))
    results.sort(key=lambda ff: fields.index(ff.field))
    return Calibration(
        results,
        float(np.sqrt(np.mean(r0**2))),
        float(np.sqrt(np.mean(r_fit**2))),
        objective.segment_error(r0),
        objective.segment_error(r_fit),
        starts,
        objective.evaluations,
        len(runs.tries),
        objective.scatter.replicated,
    )
