"""The firmware in the loop: five tries over a pty against the simulator's
scores (at the default 1.6 kHz PWM and at 20 kHz), the firmware's timing in
simulated cycles, how fast the loop runs, and flash/RAM use.

    .venv/bin/python benchmarks/firmware_loop.py [--track paper-complex] [--robot paper]

The robot defaults to `paper` (the figures in docs/firmware.md), named to both
`hil eval` runs and the firmware's world, since `hil eval`'s own default is
`paper-real`. The simulator's tries are judged by the markers, as the
firmware's must be.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import tempfile
import time
from pathlib import Path

from devices.robots.fil.build import build, memory_use
from devices.robots.fil.loop import FirmwareLoop
from hil.cli import main
from hil.options import setup


def run_json(argv: list[str]) -> dict:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(argv) == 0
    return json.loads(out.getvalue())


def five_tries_on_firmware(
    pwm_top: int | None, track: str, controller: str, robot: str
) -> tuple[dict, dict, float]:
    profile, the_track = setup.robot(robot, None), setup.track(track)
    loop = FirmwareLoop(build(pwm_top=pwm_top), profile, the_track)
    device = loop.start()
    t0 = time.perf_counter()
    try:
        result = run_json(
            [
                "eval",
                "--device",
                device,
                "--track",
                track,
                "--robot",
                robot,
                "--controller",
                controller,
                "--json",
                "--no-log",
            ]
        )
    finally:
        wall = time.perf_counter() - t0
        loop.stop()
        report = loop.report()
    return result, report, wall


def main_() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--track", default="paper-complex")
    ap.add_argument("--controller", default="pd")
    ap.add_argument("--robot", default="paper", help="robot profile (default: paper)")
    args = ap.parse_args()
    # the firmware sends no ground truth, so its tries are judged by the markers:
    # the simulator's tries are judged the same way, to compare like with like
    sim = run_json(
        [
            "eval",
            "--track",
            args.track,
            "--robot",
            args.robot,
            "--controller",
            args.controller,
            "--judge",
            "markers",
            "--json",
            "--no-log",
        ]
    )
    print(
        f"five tries, {args.controller} on {args.track}, robot {args.robot}, seed 0,"
        f" judged by the markers"
    )
    print(f"{'device':<28} {'scores':<48} {'max |diff|':>10} {'wall':>7} {'sim s / wall s':>14}")
    sim_scores = " ".join(f"{t['score']:.3f}" for t in sim["tries"])
    print(f"{'sim':<28} {sim_scores:<48}")
    for label, top in (("firmware, PWM 1.6 kHz (9999)", None), ("firmware, PWM 20 kHz (799)", 799)):
        fw, report, wall = five_tries_on_firmware(top, args.track, args.controller, args.robot)
        diff = max(abs(a["score"] - b["score"]) for a, b in zip(fw["tries"], sim["tries"]))
        scores = " ".join(f"{t['score']:.3f}" for t in fw["tries"])
        print(
            f"{label:<28} {scores:<48} {diff:>10.4f} {wall:>6.1f}s"
            f" {report['simulated_s'] / wall:>13.1f}x"
        )
        if top is None:
            timing = report
    print("\nfirmware timing (simulated cycles at 16 MHz, every sample of the run above):")
    for key in (
        "samples",
        "sample_to_queued_us_p50",
        "sample_to_queued_us_max",
        "sample_to_sent_us_p50",
        "sample_to_sent_us_max",
        "cpu_busy_p50",
        "cpu_busy_max",
    ):
        print(f"  {key:<26} {timing[key]}")
    print("\nmemory (avr-size; ATmega64: 65536 bytes flash, 4096 bytes RAM):")
    with tempfile.TemporaryDirectory() as tmp:
        rows = [("protocol only", build().elf)]
        agent, header = Path(tmp) / "mimo.npz", Path(tmp) / "mimo.h"
        run_json(
            [
                "train",
                "--controller",
                "sa-mimo",
                "--previous",
                "--out",
                str(agent),
                "--no-log",
                "--json",
            ]
        )
        run_json(["export-policy", str(agent), "--out", str(header), "--json"])
        rows.append(("+ sa-mimo --previous (169 states)", build(header).elf))
        pd_header = Path(tmp) / "pd.h"
        run_json(["export-policy", "pd", "--out", str(pd_header), "--json"])
        rows.append(("+ PD (float, atan2f)", build(pd_header).elf))
        for label, elf in rows:
            m = memory_use(elf)
            print(
                f"  {label:<36} flash {m['flash_bytes']:>6} ({m['flash_bytes'] / 655.36:.1f}%)"
                f"   RAM {m['ram_bytes']:>5} ({m['ram_bytes'] / 40.96:.1f}%)"
            )


if __name__ == "__main__":
    main_()
