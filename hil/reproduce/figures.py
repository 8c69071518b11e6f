"""The figures of `hil reproduce`: Fig. 6 (the learning curves over seeds)
and Table II (the best score of five tries), drawn and saved as hil.plots
draws every figure."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hil.plots import figure

if TYPE_CHECKING:  # for the annotations only; not imported at run time
    from matplotlib.figure import Figure

    from hil.reproduce.run import Reproduction

# Fig. 6's controllers (the paper's four and our PD) and Table II's rows, in order
FIG6_CURVES = ("eps-miso", "sa-miso", "sa-mimo", "p", "pd")

TABLE2_ROWS = ("p", "eps-miso", "sa-miso", "sa-mimo", "eps-miso-5", "sa-miso-5", "pd")

BAND = (25, 75)  # the spread over seeds: the interquartile range


def _spread(rep: Reproduction, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Median and interquartile band over the seeds of one controller, per episode."""
    curves = np.array([r.curve for r in rep.of(name)], dtype=float)
    low, high = np.percentile(curves, BAND, axis=0)
    return np.median(curves, axis=0), low, high


def fig6(rep: Reproduction, last: int = 100) -> Figure:
    """Fig. 6: score per episode of each controller, the median over seeds with
    the interquartile band, (a) over the whole training and (b) its last `last`
    episodes. P and PD are one run each (no band)."""
    fig = figure(10, 4.2)
    whole, tail = fig.subplots(1, 2, gridspec_kw={"width_ratios": (3, 2)})
    episodes = np.arange(1, rep.episodes + 1)
    cut = max(0, rep.episodes - last)
    for k, name in enumerate(FIG6_CURVES):
        median, low, high = _spread(rep, name)
        runs = len(rep.of(name))
        label = f"{name} ({runs} seeds)" if runs > 1 else name
        for ax, part in ((whole, slice(None)), (tail, slice(cut, None))):
            ax.plot(
                episodes[part],
                median[part],
                color=f"C{k}",
                lw=1.0,
                label=label,
                gid=f"median-{name}",
            )
            if runs > 1:
                ax.fill_between(
                    episodes[part],
                    low[part],
                    high[part],
                    color=f"C{k}",
                    alpha=0.2,
                    lw=0,
                    gid=f"band-{name}",
                )
    whole.set(
        xlabel="episode",
        ylabel="score (eq 28)",
        title=f"(a) {rep.episodes} episodes on {rep.settings['train_track']}",
    )
    tail.set(
        xlabel="episode",
        ylabel="score (eq 28), its own scale",
        title=f"(b) the last {rep.episodes - cut}",
    )
    for ax in (whole, tail):
        ax.grid(alpha=0.3)
    whole.legend(loc="lower right", fontsize="small")
    fig.suptitle(
        f"Fig. 6: median over seeds, band {BAND[0]}th-{BAND[1]}th percentile"
        f" (robot {rep.settings['robot']})",
        fontsize="medium",
    )
    return fig


def _value_label(ax, value: float, y: float, top: float, text: str) -> None:
    """A bar's number: inside it, at its root, when the bar is long enough to
    hold it; else just past its end (a failing learner's bar is short)."""
    inside = value > 0.4 * top
    ax.annotate(
        text,
        (0 if inside else value, y),
        xytext=(4, 0),
        textcoords="offset points",
        va="center",
        fontsize="small",
        color="white" if inside else "black",
    )


def table2(summary: dict) -> Figure:
    """Table II as bars: the best of five tries on the complex path, ours (mean
    over seeds, whiskers from min to max) beside the paper's where it has one;
    (b) the same numbers on an axis that starts near the top, where the
    scores of complete laps differ by tenths and (a)'s bars look equal."""
    rows = [n for n in TABLE2_ROWS if n in summary["table2"]]
    t2 = summary["table2"]
    fig = figure(12, 0.55 * len(rows) + 1.8)
    ax, near = fig.subplots(1, 2, sharey=True, gridspec_kw={"width_ratios": (3, 2)})
    y = np.arange(len(rows))
    ours = np.array([t2[n]["best_of_five_mean"] for n in rows])
    whiskers = np.array(
        [
            [t2[n]["best_of_five_mean"] - t2[n]["best_of_five_min"] for n in rows],
            [t2[n]["best_of_five_max"] - t2[n]["best_of_five_mean"] for n in rows],
        ]
    )
    paper_rows = [i for i, n in enumerate(rows) if t2[n]["paper"] is not None]
    paper = np.array([t2[rows[i]]["paper"] for i in paper_rows])
    height = 0.38
    ax.barh(
        y - height / 2,
        ours,
        height,
        xerr=whiskers,
        color="C0",
        capsize=3,
        label="ours: mean over seeds (min-max)",
        gid="ours",
    )
    ax.barh(
        y[paper_rows] + height / 2, paper, height, color="C7", label="paper, Table II", gid="paper"
    )
    top = max([*ours, *paper])
    for i, n in enumerate(rows):
        _value_label(
            ax,
            ours[i],
            y[i] - height / 2,
            top,
            f"{ours[i]:.2f}  ({t2[n]['tries_complete']}/{t2[n]['tries']} complete)",
        )
        if t2[n]["paper"] is not None:
            _value_label(ax, t2[n]["paper"], y[i] + height / 2, top, f"{t2[n]['paper']:.2f}")
    ax.set_yticks(y, [t2[n]["label"] for n in rows], fontsize="small")
    ax.invert_yaxis()  # the table's order, top to bottom
    settings = summary["settings"]
    ax.set(
        xlabel=f"best score of {settings['tries']} tries (eq 28), from 0",
        title=f"(a) Table II: {settings['eval_track']}, robot {settings['robot']}",
    )
    ax.grid(axis="x", alpha=0.3)
    ax.legend(loc="lower left", bbox_to_anchor=(0, 1.08), ncols=2, fontsize="small", frameon=False)
    _near_the_top(near, y, height, ours, y[paper_rows], paper, top)
    return fig


def _near_the_top(ax, y, height, ours, paper_y, paper, top, span: float = 10.0) -> None:
    """Table II's numbers as points on an axis from `span` below the best to
    just above it; a number below the axis is an arrow at its left edge,
    labelled, so that no point is silently off the picture."""
    low, high = top - span, top + 0.1 * span
    for ys, values, colour, gid in (
        (y - height / 2, ours, "C0", "ours-near"),
        (paper_y + height / 2, paper, "C7", "paper-near"),
    ):
        inside = values >= low
        ax.plot(values[inside], ys[inside], "o", color=colour, gid=gid)
        ax.plot(np.full((~inside).sum(), low), ys[~inside], "<", color=colour)
        for v, yy in zip(values[~inside], ys[~inside]):
            ax.annotate(
                f"{v:.2f}",
                (low, yy),
                xytext=(8, 0),
                textcoords="offset points",
                va="center",
                fontsize="small",
            )
    ax.set_xlim(low, high)
    ax.ticklabel_format(useOffset=False, axis="x")
    ax.set(
        xlabel=f"the same, axis from {low:.2f} to {high:.2f}\n(arrows: below the axis)",
        title="(b) near the top",
    )
    ax.grid(axis="x", alpha=0.3)
