"""The learners' options of `hil train` (and `hil reproduce`'s
--paper-defaults): one place, so that every command states the same defaults."""

from __future__ import annotations

import argparse

from hil.learning.actions import MIMO_SETS, MISO_SETS
from hil.learning.learners import LEARNERS, MAX_HOLD, MIMO_UPDATES, PAPER_LEARNERS
from hil.options.arguments import count, number


def _defaults(field: str) -> str:
    """Each learner's default for `field`, and the paper's where it differs."""
    parts = []
    for name, c in LEARNERS.items():
        paper = getattr(
            PAPER_LEARNERS.get(name, c), field
        )  # a learner a plug-in added has no paper value
        ours = getattr(c, field)
        parts.append(f"{name} {ours:g}" + ("" if ours == paper else f" (paper {paper:g})"))
    return "; ".join(parts)


def add_paper_defaults_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--paper-defaults",
        action="store_true",
        help="the learners' settings of the paper's text and Table I (alpha 0.01,"
        " beta 0.05, ...; docs/learning.md) instead of the settings chosen on"
        " paper-train (docs/reproduction.md, 'Learners that drive')",
    )


def add_learner_options(p: argparse.ArgumentParser) -> None:
    add_paper_defaults_option(p)
    p.add_argument(
        "--actions",
        choices=(*MISO_SETS, *MIMO_SETS),
        help="action set: for eps-miso and sa-miso the 9 pairs of eq (26) (miso9, the"
        " default) or the text's five modes (miso5); for sa-mimo one table per"
        " motor over eq (27)'s 21 levels (mimo21, the default) or one joint"
        " table over the 441 pairs (mimo441)",
    )
    p.add_argument(
        "--epsilon",
        type=number,
        help=f"eps-miso's exploration rate, in [0, 1] (default: {LEARNERS['eps-miso'].epsilon:g})",
    )
    p.add_argument(
        "--beta",
        type=number,
        help=f"annealing constant of eq (24), T = 1/(beta t), > 0 (default: sa-miso"
        f" {LEARNERS['sa-miso'].beta:g}, sa-mimo {LEARNERS['sa-mimo'].beta:g})",
    )
    p.add_argument(
        "--alpha", type=number, help=f"learning rate, in (0, 1] (default: {_defaults('alpha')})"
    )
    p.add_argument(
        "--gamma",
        type=number,
        help=f"discount factor per sample, in [0, 1] (default: {_defaults('gamma')})",
    )
    p.add_argument(
        "--q-init",
        type=number,
        help=f"initial Q-values (default: {_defaults('q_init')}; docs/learning.md)",
    )
    p.add_argument(
        "--hold",
        type=count(MAX_HOLD),
        help=f"the decision interval: each chosen action is held for this many"
        f" samples, with one update per decision (docs/learning.md; default:"
        f" {_defaults('hold')}; at most {MAX_HOLD})",
    )
    p.add_argument(
        "--mimo-update",
        choices=MIMO_UPDATES,
        help="sa-mimo's two tables: each bootstraps from its own maximum"
        " (independent) or both from the mean of the two maxima (shared);"
        f" default: {LEARNERS['sa-mimo'].mimo_update}",
    )
