"""A sweep's report: per learner, the score at each setting over seeds, the
best setting, and the learners ranked at their best settings with bootstrap
confidence intervals over seeds; as Markdown (DIR/report.md) and figures
(PNG and SVG, drawn as hil/plots.py draws: a Figure on the Agg canvas).

Everything is computed from the table's rows alone, so the report of a
table is the same whichever engine produced it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hil import plots
from hil.files import atomic_write
from hil.learning.learners import LEARNERS
from hil.sweep.run import PARAM_COLUMNS

if TYPE_CHECKING:
    from matplotlib.figure import Figure

CONFIDENCE = 0.95
RESAMPLES = 10_000
BOOTSTRAP_SEED = 0  # the intervals are reproducible: the same table, the same report
TUNABLE = tuple(c for c in PARAM_COLUMNS if c not in ("actions", "mimo_update"))


def label(row: dict) -> str:
    """The learner as the report names it: the MISO learners with five
    actions are told apart, as in hil reproduce (eps-miso-5), and so are the
    MIMO learner's joint table (sa-mimo-joint) and an update other than the
    default's (sa-mimo-independent, or sa-mimo-shared under other defaults)."""
    if row["actions"] == "mimo441":
        return row["learner"] + "-joint"
    update = row.get("mimo_update")
    if update and update != LEARNERS[row["learner"]].mimo_update:
        return f"{row['learner']}-{update}"
    return row["learner"] + ("-5" if row["actions"] == "miso5" else "")


def context(row: dict) -> str:
    return f"{row['robot']}: {row['train_track']} -> {row['eval_track']}"


def bootstrap_ci(
    values: np.ndarray,
    confidence: float = CONFIDENCE,
    resamples: int = RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean: resample the seeds with
    replacement. One value has no spread: its interval is the value itself."""
    x = np.asarray(values, float)
    if x.size < 2:
        return float(x[0]), float(x[0])
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, size=(resamples, x.size))].mean(axis=1)
    tail = (1.0 - confidence) / 2 * 100
    lo, hi = np.percentile(means, [tail, 100 - tail])
    return float(lo), float(hi)


@dataclass
class Setting:
    label: str
    params: dict  # the tunable parameters' values (None: not the learner's)
    scores: np.ndarray  # best of the tries, one per seed (in seed order)
    completion: float  # mean completion rate of the tries over seeds
    first_index: int  # its first row in the table: ties go to the earlier

    @property
    def mean(self) -> float:
        return float(self.scores.mean())

    @property
    def sd(self) -> float:
        return float(self.scores.std(ddof=1)) if self.scores.size > 1 else 0.0


def settings(rows: list[dict]) -> dict[str, list[Setting]]:
    """Per context, each learner's settings with their scores over seeds."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        key = (context(r), label(r), tuple(r.get(c) for c in TUNABLE))  # older tables lack some
        groups.setdefault(key, []).append(r)
    out: dict[str, list[Setting]] = {}
    for (ctx, lab, values), rs in groups.items():
        rs = sorted(rs, key=lambda r: r["seed"])
        out.setdefault(ctx, []).append(
            Setting(
                lab,
                dict(zip(TUNABLE, values)),
                np.array([r["best_score"] for r in rs]),
                float(np.mean([r["completion_rate"] for r in rs])),
                min(r["index"] for r in rs),
            )
        )
    return out


def best(context_settings: list[Setting]) -> dict[str, Setting]:
    """Each learner's best setting: the highest mean score over seeds, then
    the higher completion rate, then the earlier in the spec."""
    chosen: dict[str, Setting] = {}
    for s in context_settings:
        c = chosen.get(s.label)
        if c is None or (s.mean, s.completion, -s.first_index) > (
            c.mean,
            c.completion,
            -c.first_index,
        ):
            chosen[s.label] = s
    return chosen


def ranking(context_settings: list[Setting]) -> list[dict]:
    """The learners at their best settings, best first, with the mean score's interval."""
    out = []
    for lab, s in best(context_settings).items():
        lo, hi = bootstrap_ci(s.scores)
        out.append(
            {
                "learner": lab,
                "mean": s.mean,
                "ci_low": lo,
                "ci_high": hi,
                "seeds": int(s.scores.size),
                "completion_rate": s.completion,
                "settings": {k: v for k, v in s.params.items() if v is not None},
            }
        )
    return sorted(out, key=lambda r: -r["mean"])


def varied(rows: list[dict]) -> list[str]:
    """The parameters that take more than one value for some learner."""
    seen: dict[tuple, set] = {}
    for r in rows:
        for c in TUNABLE:
            if r.get(c) is not None:
                seen.setdefault((label(r), c), set()).add(r.get(c))
    return [c for c in TUNABLE if any(len(v) > 1 for (_, p), v in seen.items() if p == c)]


# ---- figures ---------------------------------------------------------------------------------


def score_vs(param: str, by_context: dict[str, list[Setting]]) -> Figure:
    """Each setting's mean best-of-tries score against `param`, its bar the
    bootstrap interval of that mean (inside the scores' own range, where a
    standard deviation's bar would pass the largest score), one panel per
    context."""
    fig = plots.figure(4.2 * len(by_context), 3.4)
    axes = fig.subplots(1, len(by_context), squeeze=False)[0]
    for ax, (ctx, ss) in zip(axes, by_context.items()):
        labels = [
            lab
            for lab in dict.fromkeys(s.label for s in ss)
            if any(s.params[param] is not None for s in ss if s.label == lab)
        ]
        for lab in labels:
            mine = sorted(
                (s for s in ss if s.label == lab and s.params[param] is not None),
                key=lambda s: s.params[param],
            )
            x = [s.params[param] for s in mine]
            means = np.array([s.mean for s in mine])
            cis = np.array([bootstrap_ci(s.scores) for s in mine]).reshape(-1, 2)
            bars = ax.errorbar(
                x,
                means,
                yerr=[means - cis[:, 0], cis[:, 1] - means],
                fmt="o",
                capsize=3,
                label=lab,
                alpha=0.85,
            )
            # and each seed's own score, faint, so a bimodal spread shows as two clusters
            ax.plot(
                np.repeat(x, [s.scores.size for s in mine]),
                np.concatenate([s.scores for s in mine]),
                ".",
                alpha=0.3,
                color=bars.lines[0].get_color(),
            )
        xs = [s.params[param] for s in ss if s.params[param] is not None]
        if xs and min(xs) > 0 and max(xs) / min(xs) >= 20:
            ax.set_xscale("log")
        ax.set_xlabel(param)
        ax.set_ylabel(f"best score (mean, {CONFIDENCE:.0%} CI over seeds)")
        ax.ticklabel_format(useOffset=False, axis="y")
        ax.set_title(ctx, fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return fig


def ranking_figure(by_context: dict[str, list[Setting]]) -> Figure:
    """The learners at their best settings: mean score and its interval over seeds."""
    fig = plots.figure(
        4.2 * len(by_context), 1.2 + 0.45 * max(len(best(ss)) for ss in by_context.values())
    )
    axes = fig.subplots(1, len(by_context), squeeze=False)[0]
    for ax, (ctx, ss) in zip(axes, by_context.items()):
        ranked = ranking(ss)[::-1]  # best at the top
        y = np.arange(len(ranked))
        means = np.array([r["mean"] for r in ranked])
        err = np.array(
            [[r["mean"] - r["ci_low"] for r in ranked], [r["ci_high"] - r["mean"] for r in ranked]]
        )
        ax.errorbar(means, y, xerr=err, fmt="o", capsize=4, color="C0")
        ax.set_yticks(y, [r["learner"] for r in ranked])
        ax.ticklabel_format(useOffset=False, axis="x")
        from matplotlib.ticker import MaxNLocator

        ax.xaxis.set_major_locator(MaxNLocator(4))  # close scores: long labels, few of them
        low, high = ax.get_xlim()  # close scores: the span is said
        ax.set_xlabel(
            f"mean best score, {CONFIDENCE:.0%} bootstrap CI over seeds\n"
            f"(the axis spans {high - low:.3g} points)"
        )
        ax.set_title(ctx, fontsize=9)
        ax.grid(alpha=0.3, axis="x")
    return fig


# ---- the Markdown ----------------------------------------------------------------------------


def _params_text(params: dict) -> str:
    return (
        ", ".join(
            f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}"
            for k, v in params.items()
            if v is not None
        )
        or "defaults"
    )


def summary(rows: list[dict]) -> dict:
    """The report's numbers, as --json prints them."""
    by = settings(rows)
    return {ctx: {"ranking": ranking(ss)} for ctx, ss in by.items()}


def write_report(
    out: Path, rows: list[dict], spec_name: str, draw: bool = True
) -> tuple[Path, list[Path]]:
    """DIR/report.md and its figures (score-vs-PARAM, ranking; PNG and SVG)."""
    by = settings(rows)
    drawn: list[Path] = []
    params = varied(rows)
    if draw:
        for p in params:
            drawn += plots.save(score_vs(p, by), out / f"score-vs-{p.replace('_', '-')}")
        drawn += plots.save(ranking_figure(by), out / "ranking")
    seeds = sorted({r["seed"] for r in rows})
    lines = [
        f"# Sweep: {spec_name}",
        "",
        f"{len({r['point'] for r in rows})} points ({len(seeds)} seeds each), {len(rows)} rows"
        f" in table.csv / table.json. Score: the best of each agent's {rows[0]['tries']}"
        f" tries (the paper's Table II measure); a seed's agent is trained and evaluated"
        f" from that seed.",
        "",
        f"Intervals: {CONFIDENCE:.0%} percentile bootstrap of the mean over seeds"
        f" ({RESAMPLES:,} resamples, seeded: the same table gives the same intervals)."
        f" The best setting is chosen on the same seeds it is scored on, so its interval"
        f" is optimistic; confirm a winner on fresh seeds.",
        "",
    ]
    for ctx, ss in by.items():
        lines += [
            f"## {ctx}",
            "",
            "### Ranking of the learners at their best settings",
            "",
            "| rank | learner | mean score | 95% CI | seeds | tries complete | best setting |",
            "|---:|---|---:|---|---:|---:|---|",
        ]
        for k, r in enumerate(ranking(ss), start=1):
            lines.append(
                f"| {k} | {r['learner']} | {r['mean']:.2f} | {r['ci_low']:.2f} –"
                f" {r['ci_high']:.2f} | {r['seeds']} | {100 * r['completion_rate']:.0f}% |"
                f" {_params_text(r['settings'])} |"
            )
        lines += [
            "",
            "### Every setting",
            "",
            "| learner | setting | mean score | sd over seeds | tries complete |",
            "|---|---|---:|---:|---:|",
        ]
        for s in sorted(ss, key=lambda s: s.first_index):
            lines.append(
                f"| {s.label} | {_params_text(s.params)} | {s.mean:.2f} | {s.sd:.2f} |"
                f" {100 * s.completion:.0f}% |"
            )
        lines.append("")
    if drawn:
        lines += ["## Figures", ""]
        lines += [f"![score against {p}](score-vs-{p.replace('_', '-')}.png)" for p in params]
        lines += ["![ranking](ranking.png)", ""]
    report = out / "report.md"
    with atomic_write(report, "w") as f:
        f.write("\n".join(lines))
    return report, drawn
