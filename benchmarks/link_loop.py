"""The closed loop over a real pty: real-time at 1 kHz and at Ts = 10 ms, and
lockstep paced to 115200 baud against the limit the frame sizes imply.

    .venv/bin/python benchmarks/link_loop.py

The emulator runs as its own process (`hil emulate`), the bench loop here, so
the two do not share an interpreter. Figures:
- achieved rate: sensor frames the bench received per second;
- loop round trip, p50/p99: from the robot sending a sample to the command
  answering it arriving back, on the robot's clock (what firmware would see);
- command-to-frame latency, p50/p99: from the bench sending a command to the
  first frame carrying it, which includes waiting for the robot's next tick;
- missed deadlines: ticks at which the answer to the previous sample had not
  arrived (counted by the robot).
Each figure is over one lap of paper-complex (about 10 s of robot time),
after a short warm-up episode that loads the compiled kernels.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from devices.protocol import messages as m
from devices.protocol.framing import frame
from devices.robot import builtin_profile_path, resolve_profile
from devices.device import MotorCommand
from devices.protocol_device import LoopStats
from devices.serial_device import SerialDevice
from devices.tracks import resolve_track
from hil.controllers.pd import make_pd
from hil.episode import run_episode
from hil.rules import ArrayGeometry, EpisodeRules


def profile_with_ts(folder: Path, ts_ms: float) -> Path:
    text = builtin_profile_path().read_text().replace("ts_ms = 10.0", f"ts_ms = {ts_ms}")
    path = folder / f"robot-{ts_ms:g}ms.toml"
    path.write_text(text)
    return path


def run(robot: Path, mode: str, baud: int | None = None) -> dict:
    """One measured episode of PD on paper-complex against `hil emulate`."""
    cmd = [sys.executable, "-m", "hil", "emulate", "--mode", mode, "--robot", str(robot),
           "--track", "paper-complex"] + (["--baud", str(baud)] if baud else [])
    emu = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        device = emu.stdout.readline().strip()
        profile = resolve_profile(str(robot))
        track = resolve_track("paper-complex")
        dev = SerialDevice(device[len("serial:"):])
        dev.open()
        rules = EpisodeRules.for_run(track, profile)
        # a short first episode loads the compiled kernels on both sides; the
        # robot starts its loop figures afresh at every episode start
        dev.start_episode(False, 0)
        for k in range(200):
            dev.exchange(MotorCommand(k, 0.0, 0.0))
        dev.stop()
        dev.loop = LoopStats()
        t0 = time.perf_counter()
        res = run_episode(dev, make_pd(profile.ts_s), rules, ArrayGeometry.of(profile), False, 0, "")
        wall = time.perf_counter() - t0
        if res.end == "link-lost":
            raise RuntimeError(res.detail)
        steps = res.steps
        host = dev.loop.summary()
        dev.close()
    finally:
        emu.terminate()
        _, err = emu.communicate(timeout=10)
    robot_side = json.loads(err.strip().splitlines()[-1].split("hil emulate: ", 1)[1])
    return {"steps_per_s": steps / wall, "host": host, "robot": robot_side}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        fast = profile_with_ts(Path(tmp), 1.0)
        paper = builtin_profile_path()
        print("real-time mode over a pty (the robot on its own clock)")
        print(f"{'Ts':>6} {'target':>8} {'achieved':>9} {'loop rtt p50/p99':>18}"
              f" {'cmd->frame p50/p99':>20} {'missed':>14}")
        for ts, path in ((1.0, fast), (10.0, paper)):
            r = run(path, "realtime")
            h, rb = r["host"], r["robot"]
            print(f"{ts:>4g}ms {1000 / ts:>6.0f}Hz {h['rate_hz']:>7.1f}Hz"
                  f" {rb['loop_rtt_p50_ms']:>8.3f}/{rb['loop_rtt_p99_ms']:.3f}ms"
                  f" {h['rtt_p50_ms']:>9.3f}/{h['rtt_p99_ms']:.3f}ms"
                  f" {rb['missed_ticks']:>6}/{rb['sensor_frames']:<7}")
        sensor = len(frame(m.Sensor(1, 1, 1, 1, 1, 1, (1.0, 1.0, 1.0, 1.0, 1.0))))
        command = len(frame(m.Command(1, 1, 1, 1)))
        limit = 115200 / (10 * (sensor + command))
        r = run(paper, "lockstep", baud=115200)
        print(f"lockstep at 115200 baud: {r['steps_per_s']:.1f} control steps/s; the frames"
              f" ({sensor} bytes up, {command} down, 10 bits a byte) allow {limit:.1f}/s:"
              f" {100 * r['steps_per_s'] / limit:.1f}%")


if __name__ == "__main__":
    main()
