"""The reproduction report: Fig. 6 as data and a terminal chart, Table II side
by side with the paper's, in Markdown, CSV and JSON."""

from __future__ import annotations

import csv
import io
import json

import numpy as np

from hil.reproduce.run import LEARNER_ORDER, PAPER_LABELS, PAPER_ROW, PAPER_TABLE_II, Reproduction

NAMES = LEARNER_ORDER + ("p", "pd")
MARKS = {
    "eps-miso": "e",
    "sa-miso": "s",
    "sa-mimo": "m",
    "eps-miso-5": "f",
    "sa-miso-5": "t",
    "p": "p",
    "pd": "d",
}
MAIN_CURVES = ("eps-miso", "sa-miso", "sa-mimo", "p", "pd")


def _motion(kinematics: str) -> str:
    """What the settings' 'kinematics' says moves the robot, in words."""
    return "rigid-body dynamics" if kinematics == "dynamics" else f"{kinematics} kinematics"


def summarise(rep: Reproduction) -> dict:
    out = {
        "seeds": rep.seeds,
        "episodes": rep.episodes,
        "settings": rep.settings,
        "timings_s": rep.timings,
        "fig6": {},
        "table2": {},
    }
    for name in NAMES:
        runs = rep.of(name)
        curves = np.array([r.curve for r in runs])
        tail = curves[:, -100:]
        explored = np.array([r.explored[-100:].mean() for r in runs])
        complete = np.array([r.complete[-100:].mean() for r in runs])
        out["fig6"][name] = {
            "runs": len(runs),
            "last100_mean": float(tail.mean(axis=1).mean()),
            "last100_std_within_run": float(tail.std(axis=1).mean()),
            "last100_mean_spread_over_seeds": float(tail.mean(axis=1).std()),
            "last100_complete": float(complete.mean()),
            "last100_explored": float(explored.mean()),
            "first100_mean": float(curves[:, :100].mean()),
            "episodes_to_first_complete": _first_complete(runs),
        }
        best = np.array([r.best_of_five for r in runs])
        row = PAPER_ROW.get(name)
        label = PAPER_LABELS.get(name, name)
        if name.endswith("-5"):
            label = f"{PAPER_LABELS[row]}, five modes"
        out["table2"][name] = {
            "paper": PAPER_TABLE_II.get(row),
            "label": label,
            "best_of_five_mean": float(best.mean()),
            "best_of_five_std": float(best.std()),
            "best_of_five_min": float(best.min()),
            "best_of_five_max": float(best.max()),
            "tries_complete": int(sum(t.end == "complete" for r in runs for t in r.tries)),
            "tries": int(sum(len(r.tries) for r in runs)),
            "per_seed": [
                {
                    "seed": r.seed,
                    "best_of_five": r.best_of_five,
                    "tries": [t.as_dict() for t in r.tries],
                }
                for r in runs
            ],
        }
    ours = sorted(PAPER_TABLE_II, key=lambda n: -out["table2"][n]["best_of_five_mean"])
    theirs = sorted(PAPER_TABLE_II, key=lambda n: -PAPER_TABLE_II[n])
    five = {"p": "p", "eps-miso": "eps-miso-5", "sa-miso": "sa-miso-5", "sa-mimo": "sa-mimo"}
    ours_five = sorted(PAPER_TABLE_II, key=lambda n: -out["table2"][five[n]]["best_of_five_mean"])
    out["ranking"] = {"paper": theirs, "ours": ours, "ours_five_modes": ours_five}
    return out


def ranking(scores: dict) -> str:
    """'a > b = c': best first, '=' between scores equal to two decimals."""
    names = sorted(scores, key=lambda n: -scores[n])
    text = names[0]
    for prev, name in zip(names, names[1:]):
        text += (" = " if round(scores[prev], 2) == round(scores[name], 2) else " > ") + name
    return text


def _first_complete(runs) -> float | None:
    firsts = [int(np.argmax(r.complete)) + 1 for r in runs if r.complete.any()]
    return float(np.median(firsts)) if firsts else None


def fig6_csv(rep: Reproduction) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["episode", "controller", "runs", "mean", "std", "min", "max"])
    for name in NAMES:
        curves = np.array([r.curve for r in rep.of(name)])
        for k in range(curves.shape[1]):
            col = curves[:, k]
            w.writerow(
                [
                    k + 1,
                    name,
                    len(col),
                    f"{col.mean():.4f}",
                    f"{col.std():.4f}",
                    f"{col.min():.4f}",
                    f"{col.max():.4f}",
                ]
            )
    return buf.getvalue()


def chart(
    rep: Reproduction,
    start: int = 0,
    end: int | None = None,
    width: int = 72,
    height: int = 16,
    names=MAIN_CURVES,
) -> str:
    """Mean score per bin of episodes, one letter per controller."""
    end = end or rep.episodes
    span = end - start
    bins = min(width, span)
    edges = np.linspace(start, end, bins + 1).astype(int)
    series = {}
    for name in names:
        mean = np.array([r.curve for r in rep.of(name)]).mean(axis=0)
        series[name] = np.array([mean[a:b].mean() for a, b in zip(edges[:-1], edges[1:])])
    lo = min(s.min() for s in series.values())
    hi = max(s.max() for s in series.values())
    if hi - lo < 1e-9:
        hi = lo + 1.0
    grid = [[" "] * bins for _ in range(height)]
    for name, s in series.items():
        rows = np.clip(((s - lo) / (hi - lo) * (height - 1)).round().astype(int), 0, height - 1)
        for col, row in enumerate(rows):
            cell = grid[height - 1 - row][col]
            grid[height - 1 - row][col] = MARKS[name] if cell == " " else "*"
    lines = []
    for k, row in enumerate(grid):
        value = hi - (hi - lo) * k / (height - 1)
        lines.append(f"{value:8.2f} |" + "".join(row))
    lines.append(" " * 9 + "+" + "-" * bins)
    lines.append(" " * 10 + f"episode {start + 1}".ljust(bins - len(str(end))) + str(end))
    legend = ", ".join(f"{MARKS[n]} = {n}" for n in names)
    lines.append(" " * 10 + legend + ", * = several")
    return "\n".join(lines)


def markdown(rep: Reproduction, summary: dict, figures: bool = False) -> str:
    """The report; `figures`: link fig6.png and table2.png (written beside it)."""
    s = rep.settings
    f6, t2 = summary["fig6"], summary["table2"]
    k = len(rep.seeds)
    out = [
        "# Reproduction of Fig. 6 and Table II",
        "",
        f"Robot `{s['robot']}` ({_motion(s['kinematics'])}); learners trained for"
        f" {rep.episodes} episodes on `{s['train_track']}` with {k} seeds each"
        f" ({', '.join(map(str, rep.seeds))}); every controller evaluated with the"
        f" {s['tries']}-try protocol on `{s['eval_track']}` (evaluation seed {s['eval_seed']}).",
        f"State: {s['encoder']}. Wall time {rep.timings['total_s']:.1f} s (training"
        f" {rep.timings['train_s']:.1f} s, baselines {rep.timings['baselines_s']:.1f} s,"
        f" evaluation {rep.timings['evaluate_s']:.1f} s).",
        "",
        (
            "The learners' settings are the paper's (`--paper-defaults`: Table I's alpha and"
            " our choices where the paper gives none), as docs/learning.md lists them."
            if s.get("defaults") == "paper"
            else "The learners' settings are the ones chosen on paper-train (docs/learning.md,"
            " docs/reproduction.md); `--paper-defaults` runs the paper's instead."
        ),
        "",
        "| learner | actions | exploration | alpha | gamma | initial Q | hold | MIMO update |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for n in LEARNER_ORDER:
        c = s["learners"][n]
        update = c["mimo_update"] if c["actions"].startswith("mimo") else ""
        out.append(
            f"| {n} | {c['actions']} | {c['exploration']} | {c['alpha']:g} |"
            f" {c['gamma']:g} | {c['q_init']:g} | {c['hold']} | {update} |"
        )
    out += [
        "",
        "## Fig. 6: score per episode",
        "",
        f"Mean over seeds, in bins of {max(1, rep.episodes // 72)} episodes (P and PD: one"
        " run each, in random directions). The per-episode data, with the spread over seeds,"
        " is in `fig6.csv`.",
        "",
        *(
            ["![Fig. 6: median over seeds with the interquartile band](fig6.png)", ""]
            if figures
            else []
        ),
        "```",
        chart(rep),
        "```",
        "",
        "Fig. 6(b), the last 100 episodes:",
        "",
        "```",
        chart(rep, max(0, rep.episodes - 100)),
        "```",
        "",
        "The MISO learners with the five modes of the paper's text (f = eps-miso-5,"
        " t = sa-miso-5) against their nine-action versions:",
        "",
        "```",
        chart(rep, names=("eps-miso", "sa-miso", "eps-miso-5", "sa-miso-5")),
        "```",
        "",
        "| controller | first 100 mean | last 100 mean | last 100 sd within a run |"
        " last 100 mean, sd over seeds | last 100 complete | last 100 exploratory actions |"
        " first complete lap (median episode) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for n in NAMES:
        r = f6[n]
        first = (
            "-"
            if r["episodes_to_first_complete"] is None
            else f"{r['episodes_to_first_complete']:.0f}"
        )
        out.append(
            f"| {n} | {r['first100_mean']:.2f} | {r['last100_mean']:.2f} |"
            f" {r['last100_std_within_run']:.2f} | {r['last100_mean_spread_over_seeds']:.2f} |"
            f" {100 * r['last100_complete']:.0f}% | {100 * r['last100_explored']:.1f}% |"
            f" {first} |"
        )
    out += [
        "",
        "## Table II: best score of five tries on the complex path",
        "",
        *(["![Table II: ours beside the paper's](table2.png)", ""] if figures else []),
        "| controller | paper | ours: mean over seeds | sd | min | max | tries completed |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for n in ("p",) + LEARNER_ORDER + ("pd",):
        r = t2[n]
        paper = "-" if r["paper"] is None else f"{r['paper']:.2f}"
        out.append(
            f"| {r['label']} | {paper} | {r['best_of_five_mean']:.2f} |"
            f" {r['best_of_five_std']:.2f} | {r['best_of_five_min']:.2f} |"
            f" {r['best_of_five_max']:.2f} | {r['tries_complete']}/{r['tries']} |"
        )
    five = {"p": "p", "eps-miso": "eps-miso-5", "sa-miso": "sa-miso-5", "sa-mimo": "sa-mimo"}
    ours = {n: t2[n]["best_of_five_mean"] for n in PAPER_TABLE_II}
    ours5 = {n: t2[five[n]]["best_of_five_mean"] for n in PAPER_TABLE_II}
    out += [
        "",
        f"Ranking of Table II's four, best first (mean over seeds; = means equal to"
        f" two decimals): paper {ranking(PAPER_TABLE_II)}; ours {ranking(ours)}; ours with"
        f" the five-mode MISO learners {ranking(ours5)}.",
        "",
        "Our complex path is our own layout (the paper's Fig. 7 is not available), so"
        " absolute scores differ in the time term; see docs/reproduction.md.",
        "",
    ]
    return "\n".join(out)


def as_json(summary: dict) -> str:
    return json.dumps(summary, indent=2)
