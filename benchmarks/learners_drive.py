"""Do the learners drive the physical robot? The evaluation of issue 26.

    .venv/bin/python benchmarks/learners_drive.py [--out runs/learners-drive]

1. `hil sweep docs/selection/evaluate.toml`: the learners at their defaults
   (the settings docs/selection/select.toml chose on paper-train, seeds 0-9),
   trained on paper-train with seeds 100-109 and evaluated with the five-try
   protocol on paper-complex and the four courses of docs/courses/, none of
   which the selection saw; P and PD at their defaults beside them.
2. `hil tune --controller pd` on each course and robot, and `hil eval` of the
   tuned gains (five tries, seed 100): the reference lap.
3. The targets, each with the figure it rests on:
   - SA-MIMO completes its best-of-five on paper-complex for >= 9 of 10 seeds
     on paper-real, with its fastest lap within 10% of the tuned PD's;
   - SA-MIMO completes 10 of 10 seeds on paper;
   - "does MIMO beat P?": the mean over seeds of SA-MIMO's best-of-five
     minus P's, paired by seed, with a 95% bootstrap interval, per robot and
     course; and the same for the MISO learners (the Table III pattern).

It writes OUT/summary.md and OUT/summary.json and prints the summary. A
sweep that was cut short is resumed (`--resume`), so re-running is cheap.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hil.sweep.report import bootstrap_ci  # noqa: E402

HIL = [sys.executable, "-m", "hil"]
SPEC = ROOT / "docs" / "selection" / "evaluate.toml"
LEARNERS = ("eps-miso", "sa-miso", "sa-mimo")


def hil(*args: str) -> str:
    done = subprocess.run([*HIL, *args], capture_output=True, text=True, cwd=ROOT)
    if done.returncode != 0:
        sys.exit(f"hil {' '.join(args)} failed ({done.returncode}):\n{done.stderr}")
    return done.stdout


def sweep(out: Path) -> list[dict]:
    args = ["sweep", str(SPEC), "--out", str(out), "--no-figure"]
    if (out / "points").is_dir():
        args.append("--resume")
    print("running", " ".join(args), file=sys.stderr, flush=True)
    subprocess.run([*HIL, *args], check=True, cwd=ROOT)
    return [json.loads(p.read_text()) for p in sorted((out / "points").glob("*.json"))]


def tuned_pd(track: str, robot: str) -> dict:
    """hil tune's best PD gains on the course, and five tries of them."""
    best = json.loads(
        hil("tune", "--controller", "pd", "--track", track, "--robot", robot, "--json")
    )["best"]
    tries = json.loads(
        hil(
            "eval",
            "--controller",
            "pd",
            "--base",
            str(best["base"]),
            "--kp",
            str(best["kp"]),
            "--kd",
            str(best["kd"]),
            "--tries",
            "5",
            "--track",
            track,
            "--robot",
            robot,
            "--seed",
            "100",
            "--json",
        )
    )
    laps = [t["time_s"] for t in tries["tries"] if t["end"] == "complete"]
    return {
        "gains": {k: best[k] for k in ("base", "kp", "kd")},
        "best_score": tries["best_score"],
        "fastest_lap_s": min(laps) if laps else None,
        "complete": len(laps),
    }


def by_seed(records: list[dict], learner: str, robot: str, track: str) -> dict[int, dict]:
    out = {}
    for r in records:
        k = r["key"]
        if k["learner"] == learner and k["robot"] == robot:
            out[k["seed"]] = r["eval"][track]
    return out


def fastest_lap(e: dict) -> float | None:
    laps = [t for t, end in zip(e["times"], e["ends"]) if end == "complete"]
    return min(laps) if laps else None


def summarise(records: list[dict], tracks: list[str], robots: list[str], reference: dict) -> dict:
    rows = []
    for robot in robots:
        for track in tracks:
            p = by_seed(records, "p", robot, track)
            ref = reference.get((robot, track))
            for learner in (*LEARNERS, "pd", "p"):
                e = by_seed(records, learner, robot, track)
                seeds = sorted(e)
                best = np.array([e[s]["best_score"] for s in seeds])
                lapped = sum(e[s]["completion_rate"] > 0 for s in seeds)
                laps = [fastest_lap(e[s]) for s in seeds]
                laps = [t for t in laps if t is not None]
                diff = np.array([e[s]["best_score"] - p[s]["best_score"] for s in seeds])
                lo, hi = bootstrap_ci(best)
                dlo, dhi = bootstrap_ci(diff)
                row = {
                    "robot": robot,
                    "track": Path(track).stem,
                    "learner": learner,
                    "seeds": len(seeds),
                    "seeds_lapped": lapped,
                    "tries_complete": float(np.mean([e[s]["completion_rate"] for s in seeds])),
                    "mean_best": float(best.mean()),
                    "ci": [lo, hi],
                    "minus_p": float(diff.mean()),
                    "minus_p_ci": [dlo, dhi],
                    "fastest_lap_s": min(laps) if laps else None,
                    "median_fastest_lap_s": float(np.median(laps)) if laps else None,
                }
                if ref and ref["fastest_lap_s"] and laps:
                    row["lap_vs_tuned_pd"] = float(np.median(laps)) / ref["fastest_lap_s"]
                rows.append(row)
    return {"rows": rows, "tuned_pd": {f"{r}:{Path(t).stem}": v for (r, t), v in reference.items()}}


def markdown(summary: dict) -> str:
    out = [
        "| robot | course | controller | seeds lapped | tries complete | mean best of five"
        " (95% CI) | minus P (95% CI) | median fastest lap | vs tuned PD's lap |",
        "|---|---|---|---:|---:|---|---|---:|---:|",
    ]
    for r in summary["rows"]:
        lap = f"{r['median_fastest_lap_s']:.2f} s" if r["median_fastest_lap_s"] else "-"
        ratio = f"{r['lap_vs_tuned_pd']:.2f}x" if "lap_vs_tuned_pd" in r else "-"
        out.append(
            f"| {r['robot']} | {r['track']} | {r['learner']} | {r['seeds_lapped']}/"
            f"{r['seeds']} | {r['tries_complete']:.0%} | {r['mean_best']:.2f}"
            f" ({r['ci'][0]:.2f} to {r['ci'][1]:.2f}) | {r['minus_p']:+.2f}"
            f" ({r['minus_p_ci'][0]:+.2f} to {r['minus_p_ci'][1]:+.2f}) | {lap} | {ratio} |"
        )
    out += [
        "",
        "Tuned PD (`hil tune --controller pd`, then five tries at seed 100):",
        "",
        "| robot:course | base | kp | kd | best of five | complete | fastest lap |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name, v in summary["tuned_pd"].items():
        g = v["gains"]
        lap = f"{v['fastest_lap_s']:.2f} s" if v["fastest_lap_s"] else "-"
        out.append(
            f"| {name} | {g['base']:g} | {g['kp']:g} | {g['kd']:g} |"
            f" {v['best_score']:.2f} | {v['complete']}/5 | {lap} |"
        )
    return "\n".join(out)


def targets(summary: dict) -> list[str]:
    def row(robot, track, learner):
        return next(
            r
            for r in summary["rows"]
            if (r["robot"], r["track"], r["learner"]) == (robot, track, learner)
        )

    real, ideal = (
        row("paper-real", "paper-complex", "sa-mimo"),
        row("paper", "paper-complex", "sa-mimo"),
    )
    ratio = real.get("lap_vs_tuned_pd")
    lines = [
        f"SA-MIMO on paper-real, paper-complex: {real['seeds_lapped']}/{real['seeds']} seeds"
        f" complete their best of five (target >= 9): "
        f"{'met' if real['seeds_lapped'] >= 9 else 'MISSED'}",
        "SA-MIMO's median fastest lap against the tuned PD's: "
        + (
            f"{ratio:.2f}x (target <= 1.10): {'met' if ratio <= 1.10 else 'MISSED'}"
            if ratio
            else "no lap to compare: MISSED"
        ),
        f"SA-MIMO on paper, paper-complex: {ideal['seeds_lapped']}/{ideal['seeds']} seeds"
        f" (target 10): {'met' if ideal['seeds_lapped'] == ideal['seeds'] else 'MISSED'}",
    ]
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="runs/learners-drive", type=Path)
    args = ap.parse_args()
    out = args.out if args.out.is_absolute() else ROOT / args.out
    records = sweep(out / "evaluate")
    import tomllib

    spec = tomllib.loads(SPEC.read_text())
    tracks = [
        t if not t.endswith(".toml") else str((SPEC.parent / t).resolve())
        for t in spec["eval_tracks"]
    ]
    robots = spec["robots"]
    # the sweep's point files name the tracks as the spec resolved them
    names = sorted({t for r in records for t in r["eval"]})
    tracks = [next(n for n in names if Path(n).stem == Path(t).stem) for t in tracks]
    reference = {}
    for robot in robots:
        for track in tracks:
            print(f"tuning PD on {Path(track).stem} ({robot})", file=sys.stderr, flush=True)
            reference[(robot, track)] = tuned_pd(track, robot)
    summary = summarise(records, tracks, robots, reference)
    summary["targets"] = targets(summary)
    text = markdown(summary) + "\n\n" + "\n".join(f"- {t}" for t in summary["targets"]) + "\n"
    (out / "summary.md").write_text(text)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
