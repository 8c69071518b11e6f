"""hil calibrate on a robot it cannot see: the figures of docs/calibration.md.

A robot profile unlike paper-real in five fields (top speed, current limit,
dead band, gain mismatch, tyre grip) drives paper-train blind through the
mock's protocol stack: P at base 0.45, 0.6 and 0.75 and PD at 0.6, 6 or 4
tries each. `hil calibrate` then fits, from paper-real, first the default
fields, then all five; each report is printed beside the hidden values.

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

import tomlkit

from devices.world.profiles import builtin_profile_path
from hil.cli import main

HIDDEN = {"motors.max_rpm": 520.0, "motors.current_limit_a": 0.8, "motors.dead_band": 0.07,
          "motors.gain_mismatch": -0.03, "tyres.mu": 0.7}
RUNS = (("p", 0.6, 6), ("pd", 0.6, 6), ("p", 0.45, 4), ("p", 0.75, 4))
ALL_FIVE = ",".join(HIDDEN)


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


def main_(folder: Path) -> None:
    device = f"mock:blind?robot={hidden_profile(folder / 'hidden.toml')}"
    logs = []
    for controller, base, tries in RUNS:
        log = folder / f"{controller}{base}.mcap"
        code, _ = quiet(["eval", "--device", device, "--robot", "paper-real", "--track",
                         "paper-train", "--controller", controller, "--base", str(base),
                         "--tries", str(tries), "--log", str(log), "--json"])
        assert code == 0
        logs.append(str(log))
    for label, fit in (("default fields", []), ("all five", ["--fit", ALL_FIVE])):
        started = time.monotonic()
        code, text = quiet(["calibrate", *logs, "--robot", "paper-real", *fit, "--out",
                            str(folder / f"cal-{len(fit)}.toml"), "--force", "--json"])
        assert code == 0
        report = json.loads(text)
        print(f"\n{label}: {report['tries']} tries, residual RMS {report['rms_base']:.2f} ->"
              f" {report['rms_fit']:.2f}, median segment-time error"
              f" {100 * report['segment_error_base']:.1f}% -> {100 * report['segment_error_fit']:.2f}%,"
              f" {report['evaluations']} simulations, {time.monotonic() - started:.0f} s")
        print(f"{'field':<24} {'hidden':>7} {'fitted':>8} {'95% interval':>18}  identified")
        for f in report["fields"]:
            lo, hi = f["interval"]
            print(f"{f['field']:<24} {HIDDEN[f['field']]:>7.3g} {f['value']:>8.4g}"
                  f" {lo:>8.4g} to {hi:<8.4g}  {'yes' if f['identified'] else 'no'}")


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
