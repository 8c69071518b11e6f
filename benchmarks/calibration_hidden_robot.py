"""hil calibrate on a robot it cannot see: the figures of docs/calibration.md.

A robot profile unlike paper-real in six fields (top speed, current limit,
dead band, gain mismatch, tyre grip, the loop's latency) drives paper-train blind through the
mock's protocol stack: P at base 0.45, 0.6 and 0.75 and PD at 0.6, 6 or 4
tries each. `hil calibrate` then fits, from paper-real, first the default
fields, then all six; each report is printed beside the hidden values.
Then the use of it, on another course (paper-complex):
- prediction: PD's tries there on the hidden robot (blind, not used in the
  fit) against the calibrated profile's and paper-real's simulation of them:
  the median segment-time error and the share of outcomes predicted;
- tuning: `hil tune --controller pd` on the calibrated profile, on
  paper-real and on the hidden profile itself, each tuned PD then scored on
  the hidden robot (best of five): the first two as a share of the third.

    .venv/bin/python benchmarks/calibration_hidden_robot.py [--out DIR]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import tomlkit

from devices.world.profiles import builtin_profile_path, load_profile, resolve_profile
from hil.calibration.fit import Objective
from hil.calibration.holdout import prediction_errors
from hil.calibration.session import prepare
from hil.cli import main

HIDDEN = {
    "motors.max_rpm": 520.0,
    "motors.current_limit_a": 0.8,
    "motors.dead_band": 0.07,
    "motors.gain_mismatch": -0.03,
    "tyres.mu": 0.7,
    "timing.latency_ms": 20.0,
}
RUNS = (("p", 0.6, 6), ("pd", 0.6, 6), ("p", 0.45, 4), ("p", 0.75, 4))
ALL_SIX = ",".join(HIDDEN)


def hidden_profile(path: Path) -> Path:
    doc = tomlkit.parse(builtin_profile_path("paper-real").read_text())
    doc["name"] = "hidden"
    for field, v in HIDDEN.items():
        section, key = field.split(".")
        doc[section][key] = v
    path.write_text(tomlkit.dumps(doc))
    return path


def quiet(argv: list[str]) -> tuple[int, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(argv)
    return code, out.getvalue()


def tuned_on_hidden(robot: str, hidden: Path) -> tuple[dict, float, float]:
    """PD tuned on `robot` for paper-complex, and its best of five on the
    hidden robot: the score, and the fastest complete lap (s)."""
    code, text = quiet(
        ["tune", "--controller", "pd", "--track", "paper-complex", "--robot", robot, "--json"]
    )
    assert code == 0
    best = json.loads(text)["best"]
    code, text = quiet(
        [
            "eval",
            "--device",
            "sim",
            "--robot",
            str(hidden),
            "--track",
            "paper-complex",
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
            "--no-log",
            "--json",
        ]
    )
    assert code == 0
    tries = json.loads(text)["tries"]
    laps = [t["time_s"] for t in tries if t["end"] == "complete"]
    return best, max(t["score"] for t in tries), min(laps) if laps else float("nan")


def at_hidden(logs: list[str]) -> None:
    """The fit's residual at the hidden values themselves: how well the best
    the logs can tell would do (the calibrator's default --replicas)."""
    prepared = prepare("paper-real", [Path(p) for p in logs], ALL_SIX)
    objective = Objective(prepared.base, prepared.runs, 8, None)
    fields = list(prepared.fields)
    x = np.array([f.to_x(HIDDEN[f.name], prepared.base.value(f)) for f in fields])
    r = objective(fields, x)
    print(
        f"\nat the hidden values themselves: residual RMS {np.sqrt(np.mean(r**2)):.2f},"
        f" median segment-time error {100 * objective.segment_error(r):.2f}%"
    )


def main_(folder: Path) -> None:
    hidden = hidden_profile(folder / "hidden.toml")
    device = f"mock:blind?robot={hidden}"
    logs = []
    for controller, base, tries in RUNS:
        log = folder / f"{controller}{base}.mcap"
        code, _ = quiet(
            [
                "eval",
                "--device",
                device,
                "--robot",
                "paper-real",
                "--track",
                "paper-train",
                "--controller",
                controller,
                "--base",
                str(base),
                "--tries",
                str(tries),
                "--log",
                str(log),
                "--json",
            ]
        )
        assert code == 0
        logs.append(str(log))
    profiles = {}
    for label, fit in (("default fields", []), ("all six", ["--fit", ALL_SIX])):
        started = time.monotonic()
        out = folder / f"cal-{len(fit)}.toml"
        code, text = quiet(
            [
                "calibrate",
                *logs,
                "--robot",
                "paper-real",
                *fit,
                "--out",
                str(out),
                "--force",
                "--json",
            ]
        )
        assert code == 0
        profiles[label] = out
        report = json.loads(text)
        print(
            f"\n{label}: {report['tries']} tries, residual RMS {report['rms_base']:.2f} ->"
            f" {report['rms_fit']:.2f}, median segment-time error"
            f" {100 * report['segment_error_base']:.1f}% -> {100 * report['segment_error_fit']:.2f}%,"
            f" {report['evaluations']} simulations, {time.monotonic() - started:.0f} s"
        )
        print(f"{'field':<24} {'hidden':>7} {'fitted':>8} {'95% interval':>18}  identified")
        for f in report["fields"]:
            lo, hi = f["interval"]
            print(
                f"{f['field']:<24} {HIDDEN[f['field']]:>7.3g} {f['value']:>8.4g}"
                f" {lo:>8.4g} to {hi:<8.4g}  {'yes' if f['identified'] else 'no'}"
            )
    at_hidden(logs)
    held_out = folder / "pd-complex.mcap"
    code, _ = quiet(
        [
            "eval",
            "--device",
            device,
            "--robot",
            "paper-real",
            "--track",
            "paper-complex",
            "--controller",
            "pd",
            "--tries",
            "5",
            "--seed",
            "9",
            "--log",
            str(held_out),
            "--json",
        ]
    )
    assert code == 0
    print("\npaper-complex, PD's 5 tries on the hidden robot (not in the fit):")
    print(f"{'profile':<28} {'segment-time error':>18} {'outcomes predicted':>19}")
    for label, profile in (
        ("calibrated, default fields", load_profile(profiles["default fields"])),
        ("calibrated, all six", load_profile(profiles["all six"])),
        ("paper-real", resolve_profile("paper-real")),
    ):
        error, agree = prediction_errors(profile, [held_out])
        print(f"{label:<28} {100 * error:>17.2f}% {100 * agree:>18.0f}%")
    print("\nPD tuned for paper-complex on each profile, best of five on the hidden robot:")
    reference = None
    for label, robot in (
        ("the hidden profile", str(hidden)),
        ("calibrated, default fields", str(profiles["default fields"])),
        ("calibrated, all six", str(profiles["all six"])),
        ("paper-real", "paper-real"),
    ):
        best, score, lap = tuned_on_hidden(robot, hidden)
        reference = reference or (score, lap)
        print(
            f"{label:<28} score {score:>7.2f} = {100 * score / reference[0]:6.2f}%, fastest lap"
            f" {lap:5.2f} s = {100 * lap / reference[1]:6.1f}% of the hidden's"
            f" (base {best['base']}, kp {best['kp']}, kd {best['kd']})"
        )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="keep the logs and profiles here")
    args = parser.parse_args()
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        main_(args.out)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            main_(Path(tmp))
