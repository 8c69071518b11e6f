"""Figures with matplotlib, as every command that draws makes them: a Figure
on the Agg canvas, written as PNG and SVG; and the learning curve of `hil
train` (the paper's Fig. 6 and Table II are hil/reproduce/figures.py's).

Each figure is built by a function that returns a matplotlib Figure (tested
on its line data before anything is saved) and written by `save` as PNG and
SVG. matplotlib is imported inside the functions, so a command that draws
nothing does not pay for it (about 0.3 s), and always through the Agg canvas:
no display, no pyplot state shared between figures.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hil.files import atomic_write, check_writable

if TYPE_CHECKING:  # for the annotations only; not imported at run time
    from matplotlib.figure import Figure

FORMATS = ("png", "svg")

DPI = 100


def figure(width_in: float, height_in: float) -> Figure:
    """A Figure on the non-interactive Agg canvas (nothing opens a window)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def paths(stem: Path) -> list[Path]:
    """The files `save` writes for `stem`: STEM.png and STEM.svg."""
    return [Path(stem).with_suffix(f".{fmt}") for fmt in FORMATS]


def check_figure_paths(stem: Path, overwrite: bool) -> None:
    """Refuse before any work, as for the agent files, if a figure would be overwritten."""
    for path in paths(stem):
        check_writable(path, overwrite)


def save(fig: Figure, stem: Path) -> list[Path]:
    """Write `fig` as STEM.png and STEM.svg, each atomically; the SVG without
    its date and with fixed element ids, so the same data gives the same bytes."""
    from matplotlib import rc_context

    written = []
    for path, fmt in zip(paths(stem), FORMATS):
        metadata = {"Date": None} if fmt == "svg" else {"Software": None}
        with rc_context({"svg.hashsalt": "hil"}), atomic_write(path, "wb") as f:
            fig.savefig(f, format=fmt, metadata=metadata)
        written.append(path)
    return written


def moving_average(values: Sequence[float], window: int) -> np.ndarray:
    """Trailing mean over the last `window` values, each included; the first
    window - 1 points average what there is so far (no padding)."""
    x = np.asarray(values, dtype=float)
    if window < 1:
        raise ValueError(f"window must be at least 1, got {window}")
    sums = np.cumsum(np.concatenate(([0.0], x)))
    k = np.arange(1, len(x) + 1)
    start = np.maximum(k - window, 0)
    return (sums[k] - sums[start]) / (k - start)


def learning_curve(score: Sequence[float], title: str, window: int = 100) -> Figure:
    """Score per episode (`score`, a thin line) with its trailing mean over
    `window` episodes."""
    fig = figure(8, 4)
    ax = fig.add_subplot()
    episodes = np.arange(1, len(score) + 1)
    # one thin path, not a marker per episode: the SVG stays tens of kB at 2000 episodes
    ax.plot(episodes, score, lw=0.6, alpha=0.45, color="C0", label="score per episode", gid="score")
    ax.plot(
        episodes,
        moving_average(score, window),
        color="C1",
        lw=1.8,
        label=f"mean of the last {window}",
        gid="mean",
    )
    ax.set(xlabel="episode", ylabel="score (eq 28)", title=title)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    return fig
