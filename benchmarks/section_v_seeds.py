"""Calibrate first, or not: Section V's fine-tuning on a robot the bench does
not know, over ten seeds, with intervals (docs/calibration.md).

The robot is `mock:blind?robot=HIDDEN` (default docs/section-v-hidden/
hidden.toml): a body unlike paper-real, sending no ground truth, as a real
robot. Once:
- P at base 0.45 and 0.75 and PD, four tries each, logged on it on
  paper-train, and `hil calibrate` from paper-real on those logs.
Then for each learner and each profile the bench may model the robot with
(the guess, paper-real; the calibrated one; and, as a control no user has,
the hidden profile itself), over seeds 0..9:
1. trained 2000 episodes in the batched simulator on that profile
   (`hil train --seeds 10`);
2. each seed's agent fine-tuned on the robot for --episodes episodes
   (`--device mock:blind?robot=HIDDEN --init ... --schedule-from 2000`);
3. each fine-tuned agent's best of five on paper-complex on the robot.
The report gives, per learner and profile, the means over seeds with 95%
bootstrap intervals: complete laps in fine-tuning, the first episode that
lapped, the last five episodes' mean score and the best of five on
paper-complex; and each variant minus the guess, paired by seed.

    .venv/bin/python benchmarks/section_v_seeds.py [--hidden FILE] [--seeds 10]
        [--episodes 30] [--learners sa-miso,sa-mimo] [--variants guess,calibrated,hidden]
        [--results DIR/results.json] [--out DIR]
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from hil.sweep.report import bootstrap_ci  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TRAIN, EVAL = "paper-train", "paper-complex"
CALIBRATION_RUNS = (("p", 0.45), ("p", 0.75), ("pd", 0.6))


def hil(*args: str) -> str:
    done = subprocess.run([sys.executable, "-m", "hil", *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"hil {' '.join(args)} failed ({done.returncode}):\n{done.stderr}")
    return done.stdout


def calibrated(out: Path, device: str) -> Path:
    logs = []
    for controller, base in CALIBRATION_RUNS:
        log = out / f"calibration-{controller}{base}.mcap"
        log.unlink(missing_ok=True)  # this script's own, from an earlier run (hil never overwrites)
        hil(
            "eval",
            "--device",
            device,
            "--robot",
            "paper-real",
            "--track",
            TRAIN,
            "--controller",
            controller,
            "--base",
            str(base),
            "--tries",
            "4",
            "--log",
            str(log),
        )
        logs.append(str(log))
    profile = out / "calibrated.toml"
    report = hil("calibrate", *logs, "--robot", "paper-real", "--out", str(profile), "--force")
    (out / "calibrate.txt").write_text(report)
    print(report)
    return profile


def fine_tuned(
    out: Path,
    device: str,
    learner: str,
    label: str,
    robot: str,
    seeds: int,
    episodes: int,
    sim_episodes: int,
) -> list[dict]:
    stem = out / f"{learner}-{label}"
    hil(
        "train",
        "--controller",
        learner,
        "--robot",
        robot,
        "--track",
        TRAIN,
        "--seeds",
        str(seeds),
        "--episodes",
        str(sim_episodes),
        "--out",
        f"{stem}.npz",
        "--no-figure",
        "--force",
    )
    rows = []
    for seed in range(seeds):
        sim_agent, tuned = Path(f"{stem}-s{seed}.npz"), Path(f"{stem}-s{seed}-robot.npz")
        with sim_agent.with_suffix(".csv").open() as f:
            sim_laps = sum(r["end"] == "complete" for r in list(csv.DictReader(f))[-100:])
        hil(
            "train",
            "--controller",
            learner,
            "--device",
            device,
            "--robot",
            robot,
            "--track",
            TRAIN,
            "--init",
            str(sim_agent),
            "--schedule-from",
            str(sim_episodes),
            "--episodes",
            str(episodes),
            "--seed",
            str(seed),
            "--out",
            str(tuned),
            "--no-figure",
            "--force",
            "--no-log",
        )
        with tuned.with_suffix(".csv").open() as f:
            curve = list(csv.DictReader(f))[-episodes:]
        laps = [int(r["end"] == "complete") for r in curve]
        tries = json.loads(
            hil(
                "eval",
                "--device",
                device,
                "--robot",
                robot,
                "--track",
                EVAL,
                "--controller",
                str(tuned),
                "--tries",
                "5",
                "--seed",
                str(seed),
                "--no-log",
                "--json",
            )
        )["tries"]
        rows.append(
            {
                "seed": seed,
                "sim_laps_last100": sim_laps,
                "laps": sum(laps),
                "first_lap": laps.index(1) + 1 if any(laps) else episodes + 1,
                "last5": float(np.mean([float(r["score"]) for r in curve[-5:]])),
                "best_of_five": max(t["score"] for t in tries),
                "complex_laps": sum(t["end"] == "complete" for t in tries),
            }
        )
        print(f"{learner} {label} seed {seed}: {rows[-1]}", flush=True)
    return rows


MEASURES = (
    ("laps", "complete laps in fine-tuning"),
    ("first_lap", "first lapping episode"),
    ("last5", "last five episodes' mean score"),
    ("best_of_five", "paper-complex best of five"),
)


def report(results: dict, episodes: int) -> str:
    """Per learner and measure: each variant's mean over seeds, and each
    other variant minus the guess, paired by seed (95% bootstrap intervals)."""
    labels = list(next(iter(results.values())))
    others = [v for v in labels if v != "guess"]
    head = [f"{v} (95% CI)" for v in labels] + [f"{v} - guess (95% CI)" for v in others]
    lines = [
        f"| learner | measure | {' | '.join(head)} |",
        "| --- | --- |" + " ---: |" * len(head),
    ]
    for learner, by in results.items():
        for key, name in MEASURES:
            values = {v: np.array([r[key] for r in by[v]], float) for v in labels}
            columns = [values[v] for v in labels] + [values[v] - values["guess"] for v in others]
            cells = []
            for x in columns:
                lo, hi = bootstrap_ci(x)
                cells.append(f"{x.mean():.2f} ({lo:.2f} to {hi:.2f})")
            lines.append(f"| {learner} | {name} | {' | '.join(cells)} |")
        laps = [f"{v} {sum(r['complex_laps'] for r in by[v])}/{5 * len(by[v])}" for v in labels]
        lines.append(f"| {learner} | paper-complex tries complete | {', '.join(laps)} |")
    lines.append(f"\nFirst lapping episode: {episodes + 1} where a seed never lapped.")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--hidden", type=Path, default=ROOT / "docs/section-v-hidden/hidden.toml")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--episodes", type=int, default=30, help="fine-tuning episodes (default 30)")
    ap.add_argument("--learners", default="sa-miso,sa-mimo")
    ap.add_argument(
        "--variants",
        default="guess,calibrated,hidden",
        help="the profiles the bench models the robot with: guess (paper-real), calibrated"
        " (hil calibrate's), hidden (the robot's own, an oracle no user has)",
    )
    ap.add_argument(
        "--profile",
        action="append",
        default=[],
        metavar="NAME=FILE",
        help="one more variant: the bench models the robot with FILE (e.g. to test one field)",
    )
    ap.add_argument(
        "--results", type=Path, help="an earlier run's results.json: variants it has are kept"
    )
    ap.add_argument("--sim-episodes", type=int, default=2000, help="in simulation (default 2000)")
    ap.add_argument("--out", type=Path, default=Path("section-v-seeds"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    device = f"mock:blind?robot={args.hidden.resolve()}"
    started = time.monotonic()
    profile = calibrated(args.out, device)
    results = json.loads(args.results.read_text()) if args.results else {}
    robots = {"guess": "paper-real", "calibrated": str(profile), "hidden": str(args.hidden)}
    robots.update(dict(spec.split("=", 1) for spec in args.profile))
    for learner in args.learners.split(","):
        by = results.setdefault(learner, {})
        for label in args.variants.split(","):
            if label not in by:
                by[label] = fine_tuned(
                    args.out,
                    device,
                    learner,
                    label,
                    robots[label],
                    args.seeds,
                    args.episodes,
                    args.sim_episodes,
                )
    (args.out / "results.json").write_text(json.dumps(results, indent=1))
    text = report(results, args.episodes)
    (args.out / "report.md").write_text(text + "\n")
    print(text)
    print(f"\n{time.monotonic() - started:.0f} s")


if __name__ == "__main__":
    main()
