"""The paper's Section V on the emulated robot: fine-tuning on the robot in
real time (Fig. 9), then the best of five tries on the complex path (Table III).

    .venv/bin/python benchmarks/section_v.py [--episodes 30] [--out section-v]

Each step is a `hil` command, run as a user would run it, its output and its
MCAP log kept in --out:
1. each learner trained for 2000 episodes in the batched simulator on
   paper-real, paper-train (seed 0), as the paper trains before Section V;
2. each fine-tuned on `emulator:realtime` (paper-real, Ts = 10 ms, its own
   process, real time) for --episodes episodes on paper-train, from the
   simulation's tables, its temperature going on from episode 2000
   (`--init ... --schedule-from 2000`): Fig. 9's score per episode;
   P, which does not learn, drives the same number of episodes there as the
   reference line;
3. P and the three fine-tuned agents evaluated with five tries each on
   paper-complex on the emulated robot in real time: Table III.
Writes fig9.csv (episode, controller, score, segments, time, end), table3.csv,
and report.md (both tables, Table III beside the paper's, and a text chart
of Fig. 9).

    .venv/bin/python benchmarks/section_v.py --hidden ROBOT.toml [--learners sa-miso]
        [--mode realtime|lockstep] [--episodes 30] [--out section-v-hidden]

The variant that calibrates first (docs/calibration.md): the robot is `hil
emulate --robot ROBOT.toml` in its own process, a body the bench does not
know (its hello names it paper-real, as the bench's guess). Each learner goes
through the steps above twice, and is scored on that robot both times:
- guess: trained in simulation on paper-real, fine-tuned and evaluated
  with --robot paper-real;
- calibrated: P at base 0.45 and 0.75 and PD, four tries each, logged on the
  robot, `hil calibrate` from paper-real, then trained in simulation on the
  calibrated profile and fine-tuned and evaluated with it.
Writes report.md: per learner and variant, fine-tuning's complete laps and
its first and last five scores, and the best of five on paper-complex.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import time
from pathlib import Path

LEARNERS = ("eps-miso", "sa-miso", "sa-mimo")
ROBOT, TRAIN, EVAL = "paper-real", "paper-train", "paper-complex"
DEVICE = "emulator:realtime"
# The paper's Table III: the best of five tries on its real robot's complex
# path (not Table II, 317.72/314.36/314.53/318.26, which is its simulation).
PAPER_TABLE_III = {"p": 516.32, "eps-miso": 432.93, "sa-miso": 433.34, "sa-mimo": 518.95}


def hil(out: Path, name: str, *args: str) -> str:
    """Run `hil ARGS`, keep what it printed in out/NAME.txt, return stdout."""
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "hil", *args], capture_output=True, text=True)
    took = time.perf_counter() - t0
    (out / f"{name}.txt").write_text(
        f"$ hil {' '.join(args)}\n{done.stdout}{done.stderr}"
        f"[exit {done.returncode}, {took:.1f} s]\n"
    )
    if done.returncode != 0:
        raise SystemExit(f"hil {' '.join(args)} failed ({done.returncode}):\n{done.stderr}")
    print(f"  {name}: {took:.1f} s", flush=True)
    return done.stdout


def curve_rows(path: Path, name: str) -> list[dict]:
    with path.open() as f:
        return [
            {
                "episode": int(r["episode"]),
                "controller": name,
                "score": float(r["score"]),
                "segments": int(r["segments"]),
                "time_s": float(r["time_s"]),
                "end": r["end"],
            }
            for r in csv.DictReader(f)
        ]


def chart(rows: list[dict], names: list[str], height: int = 12) -> str:
    """Score per episode, one letter per controller."""
    marks = {"p": "P", "eps-miso": "e", "sa-miso": "s", "sa-mimo": "m"}
    episodes = max(r["episode"] for r in rows)
    lo, hi = min(r["score"] for r in rows), max(r["score"] for r in rows)
    hi = hi if hi - lo > 1e-9 else lo + 1.0
    grid = [[" "] * episodes for _ in range(height)]
    for r in rows:
        row = height - 1 - round((r["score"] - lo) / (hi - lo) * (height - 1))
        cell = grid[row][r["episode"] - 1]
        grid[row][r["episode"] - 1] = marks[r["controller"]] if cell == " " else "*"
    lines = [f"{hi - (hi - lo) * k / (height - 1):8.2f} |" + "".join(g) for k, g in enumerate(grid)]
    lines.append(" " * 9 + "+" + "-" * episodes)
    lines.append(
        " " * 10 + "1".ljust(max(episodes - len(str(episodes)), 2)) + f"{episodes} (episode)"
    )
    lines.append(" " * 10 + ", ".join(f"{marks[n]} = {n}" for n in names) + ", * = several")
    return "\n".join(lines)


class HiddenRobot:
    """`hil emulate --robot PROFILE` in its own process on a pty, for one
    track; its body's file is named paper-real, so that its hello matches the
    bench's guess while its fields are PROFILE's."""

    def __init__(self, out: Path, profile: Path, track: str, mode: str) -> None:
        import tomllib

        body = out / "hidden-body.toml"
        text = profile.read_text()
        name = tomllib.loads(text).get("name", profile.stem)
        body.write_text(
            text.replace(f'name = "{name}"', 'name = "paper-real"', 1)
            if f'name = "{name}"' in text
            else f'name = "paper-real"\n{text}'
        )
        self.process = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "hil",
                "emulate",
                "--robot",
                str(body),
                "--track",
                track,
                "--mode",
                mode,
                "--no-log",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        self.device = self.process.stdout.readline().strip()
        if not self.device.startswith("serial:"):
            raise SystemExit(f"hil emulate did not start: {self.device!r}")

    def close(self) -> None:
        self.process.terminate()
        self.process.wait(10)


def laps(rows: list[dict]) -> str:
    scores = [r["score"] for r in rows]
    done = sum(r["end"] == "complete" for r in rows)
    return f"{done}/{len(rows)} | {sum(scores[:5]) / 5:.2f} | {sum(scores[-5:]) / 5:.2f}"


def hidden_variant(args) -> None:
    out, n = args.out, str(args.episodes)
    out.mkdir(parents=True, exist_ok=True)
    learners = args.learners.split(",")
    train_robot = HiddenRobot(out, args.hidden, TRAIN, args.mode)
    eval_robot = HiddenRobot(out, args.hidden, EVAL, args.mode)
    try:
        print("0. P and PD logged on the hidden robot, then hil calibrate", flush=True)
        logs = []
        for controller, base in (("p", "0.45"), ("p", "0.75"), ("pd", "0.6")):
            log = out / f"0-{controller}{base}.mcap"
            hil(
                out,
                f"0-{controller}{base}",
                "eval",
                "--controller",
                controller,
                "--base",
                base,
                "--device",
                train_robot.device,
                "--robot",
                ROBOT,
                "--track",
                TRAIN,
                "--tries",
                "4",
                "--judge",
                "markers",
                "--log",
                str(log),
            )
            logs.append(str(log))
        calibrated = out / "calibrated.toml"
        hil(
            out,
            "0-calibrate",
            "calibrate",
            *logs,
            "--robot",
            ROBOT,
            "--name",
            ROBOT,
            "--out",
            str(calibrated),
            "--force",
        )
        rows = []
        for variant, robot in (("guess", ROBOT), ("calibrated", str(calibrated))):
            for name in learners:
                tag = f"{variant}-{name}"
                print(f"{variant}: {name}", flush=True)
                hil(
                    out,
                    f"1-sim-{tag}",
                    "train",
                    "--controller",
                    name,
                    "--robot",
                    robot,
                    "--track",
                    TRAIN,
                    "--episodes",
                    "2000",
                    "--seed",
                    "0",
                    "--out",
                    str(out / f"sim-{tag}.npz"),
                    "--no-log",
                )
                agent = out / f"robot-{tag}.npz"
                hil(
                    out,
                    f"2-robot-{tag}",
                    "train",
                    "--controller",
                    name,
                    "--device",
                    train_robot.device,
                    "--robot",
                    robot,
                    "--track",
                    TRAIN,
                    "--episodes",
                    n,
                    "--seed",
                    "0",
                    "--judge",
                    "markers",
                    "--init",
                    str(out / f"sim-{tag}.npz"),
                    "--schedule-from",
                    "2000",
                    "--out",
                    str(agent),
                    "--log",
                    str(out / f"2-robot-{tag}.mcap"),
                )
                run = json.loads(
                    hil(
                        out,
                        f"3-eval-{tag}",
                        "eval",
                        "--controller",
                        str(agent),
                        "--device",
                        eval_robot.device,
                        "--robot",
                        robot,
                        "--track",
                        EVAL,
                        "--tries",
                        "5",
                        "--judge",
                        "markers",
                        "--json",
                        "--no-log",
                    )
                )
                tries = run["tries"]
                rows.append(
                    (
                        variant,
                        name,
                        laps(curve_rows(agent.with_suffix(".csv"), name)),
                        run["best_score"],
                        sum(t["end"] == "complete" for t in tries),
                    )
                )
    finally:
        train_robot.close()
        eval_robot.close()
    lines = [
        f"# Section V on a hidden robot ({args.hidden.name}, {args.mode})",
        "",
        f"Fine-tuning: {n} episodes on `{TRAIN}` from 2000 in simulation; then the best of"
        f" five on `{EVAL}`, judged by the markers. guess: everything on {ROBOT};"
        " calibrated: on `hil calibrate`'s profile from 12 P/PD tries on the robot.",
        "",
        "| learner | variant | fine-tuning laps complete | first 5 mean | last 5 mean"
        " | best of five | tries complete |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    lines += [
        f"| {name} | {variant} | {fine} | {best:.2f} | {done}/5 |"
        for variant, name, fine, best, done in sorted(rows, key=lambda r: (r[1], r[0]))
    ]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    print((out / "report.md").read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=30, help="fine-tuning episodes (default 30)")
    ap.add_argument("--out", type=Path, default=Path("section-v"))
    ap.add_argument(
        "--hidden",
        type=Path,
        metavar="ROBOT.toml",
        help="the variant that calibrates first, on an emulated robot of this profile",
    )
    ap.add_argument("--learners", default=",".join(LEARNERS), help="(the variant) which learners")
    ap.add_argument(
        "--mode",
        default="realtime",
        choices=("realtime", "lockstep"),
        help="(the variant) the emulated robot's mode (default: realtime)",
    )
    args = ap.parse_args()
    if args.hidden:
        return hidden_variant(args)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    n = str(args.episodes)
    fig9, table3 = [], []
    print("1. training in the batched simulator", flush=True)
    for name in LEARNERS:
        hil(
            out,
            f"1-sim-{name}",
            "train",
            "--controller",
            name,
            "--robot",
            ROBOT,
            "--track",
            TRAIN,
            "--episodes",
            "2000",
            "--seed",
            "0",
            "--out",
            str(out / f"sim-{name}.npz"),
            "--log",
            str(out / f"1-sim-{name}.mcap"),
        )
    print(f"2. fine-tuning on {DEVICE}, {n} episodes each", flush=True)
    for name in LEARNERS:
        agent = out / f"robot-{name}.npz"
        hil(
            out,
            f"2-robot-{name}",
            "train",
            "--controller",
            name,
            "--device",
            DEVICE,
            "--robot",
            ROBOT,
            "--track",
            TRAIN,
            "--episodes",
            n,
            "--seed",
            "0",
            "--init",
            str(out / f"sim-{name}.npz"),
            "--schedule-from",
            "2000",
            "--out",
            str(agent),
            "--log",
            str(out / f"2-robot-{name}.mcap"),
        )
        fig9 += curve_rows(agent.with_suffix(".csv"), name)
    p_run = json.loads(
        hil(
            out,
            "2-robot-p",
            "eval",
            "--controller",
            "p",
            "--device",
            DEVICE,
            "--robot",
            ROBOT,
            "--track",
            TRAIN,
            "--tries",
            n,
            "--json",
            "--log",
            str(out / "2-robot-p.mcap"),
        )
    )
    fig9 += [
        {
            "episode": t["try"],
            "controller": "p",
            "score": t["score"],
            "segments": t["segments"],
            "time_s": t["time_s"],
            "end": t["end"],
        }
        for t in p_run["tries"]
    ]
    print(f"3. five tries each on {EVAL}, {DEVICE}", flush=True)
    for name, controller in [("p", "p")] + [(x, str(out / f"robot-{x}.npz")) for x in LEARNERS]:
        run = json.loads(
            hil(
                out,
                f"3-eval-{name}",
                "eval",
                "--controller",
                controller,
                "--device",
                DEVICE,
                "--robot",
                ROBOT,
                "--track",
                EVAL,
                "--tries",
                "5",
                "--json",
                "--log",
                str(out / f"3-eval-{name}.mcap"),
            )
        )
        tries = run["tries"]
        table3.append(
            {
                "controller": name,
                "best_score": run["best_score"],
                "complete": sum(t["end"] == "complete" for t in tries),
                "ends": " ".join(t["end"] for t in tries),
                "scores": " ".join(f"{t['score']:.2f}" for t in tries),
            }
        )
    keys = ["episode", "controller", "score", "segments", "time_s", "end"]
    with (out / "fig9.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, keys, lineterminator="\n")
        w.writeheader()
        w.writerows(fig9)
    with (out / "table3.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, list(table3[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(table3)
    names = ["p", *LEARNERS]
    lines = [
        f"# Section V on `{DEVICE}` ({ROBOT}, real time)",
        "",
        f"Fig. 9: score per fine-tuning episode on `{TRAIN}` ({n} episodes, from 2000"
        " episodes in simulation; P drives the same episodes as the reference)",
        "",
        "| controller | first 5 mean | last 5 mean | best | complete laps |",
        "| --- | --- | --- | --- | --- |",
    ]
    for name in names:
        s = [r["score"] for r in fig9 if r["controller"] == name]
        done = sum(r["end"] == "complete" for r in fig9 if r["controller"] == name)
        lines.append(
            f"| {name} | {sum(s[:5]) / 5:.2f} | {sum(s[-5:]) / 5:.2f} | {max(s):.2f}"
            f" | {done}/{len(s)} |"
        )
    lines += [
        "",
        "```",
        chart(fig9, names),
        "```",
        "",
        f"Table III: best of five tries on `{EVAL}`",
        "",
        "| controller | paper (its robot and track) | ours: best of five | tries complete"
        " | each try's end | scores |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    lines += [
        f"| {t['controller']} | {PAPER_TABLE_III[t['controller']]:.2f} | {t['best_score']:.2f}"
        f" | {t['complete']}/5 | {t['ends']} | {t['scores']} |"
        for t in table3
    ]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    print((out / "report.md").read_text())


if __name__ == "__main__":
    main()
