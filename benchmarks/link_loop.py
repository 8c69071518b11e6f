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

Beside each figure, the same exchange between two bare Python processes on a
pty (no protocol, no simulator; the robot's side waits for its deadlines the
way the emulator does) in the same run: what this machine allows. The ratio
to it is the honest figure on a shared machine. Each case runs --repeat times,
alternating with its baseline; medians are printed.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import tty
from pathlib import Path

from devices.device import MotorCommand
from devices.protocol import messages as m
from devices.protocol.framing import frame
from devices.robots.deadline import wait_readable
from devices.transports.protocol_device import LoopStats
from devices.transports.serial import SerialDevice
from devices.world.profiles import builtin_profile_path, resolve_profile
from devices.world.tracks import resolve_track
from hil.controllers.pd import make_pd
from hil.eval.episode import run_episode
from hil.judge import warm_up
from hil.rules import ArrayGeometry, EpisodeRules

BITS_PER_BYTE = 10
SENSOR_BYTES = len(frame(m.Sensor(1, 1, 1, 1, 1, 1, (1.0, 1.0, 1.0, 1.0, 1.0))))
COMMAND_BYTES = len(frame(m.Command(1, 1, 1, 1)))


def profile_with_ts(folder: Path, ts_ms: float) -> Path:
    text = builtin_profile_path().read_text().replace("ts_ms = 10.0", f"ts_ms = {ts_ms}")
    path = folder / f"robot-{ts_ms:g}ms.toml"
    path.write_text(text)
    return path


def run(robot: Path, mode: str, baud: int | None = None) -> dict:
    """One measured episode of PD on paper-complex against `hil emulate`."""
    cmd = [
        sys.executable,
        "-m",
        "hil",
        "emulate",
        "--mode",
        mode,
        "--robot",
        str(robot),
        "--track",
        "paper-complex",
    ] + (["--baud", str(baud)] if baud else [])
    emu = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        device = emu.stdout.readline().strip()
        profile = resolve_profile(str(robot))
        track = resolve_track("paper-complex")
        dev = SerialDevice(device[len("serial:") :])
        dev.open()
        rules = EpisodeRules.for_run(track, profile)
        # a short first episode loads the compiled kernels on the robot's side,
        # warm_up the bench's (as run_episode does before every first frame);
        # the robot starts its loop figures afresh at every episode start
        controller, geometry = make_pd(profile.ts_s), ArrayGeometry.of(profile)
        warm_up(rules, geometry, controller)
        dev.start_episode(False, 0)
        for k in range(200):
            dev.exchange(MotorCommand(k, 0.0, 0.0))
        dev.stop()
        dev.loop = LoopStats()
        t0 = time.perf_counter()
        res = run_episode(dev, controller, rules, geometry, False, 0, "")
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


# -- the bare baseline: two Python processes on a pty, nothing else -----------
def _peer(tty_name: str, hold_s: float) -> None:
    """The far end: answer every frame (bytes up to a zero) with a frame of the
    other size. With hold_s > 0 it is a paced robot: it sees a command
    hold_s after its bytes reached it, and answers a sensor frame's line
    time later. With hold_s == 0 it is the bench of a real-time loop."""
    fd = os.open(tty_name, os.O_RDWR | os.O_NOCTTY)
    tty.setraw(fd)
    answer = bytes(SENSOR_BYTES - 1 if hold_s else COMMAND_BYTES - 1).replace(b"\0", b"\1") + b"\0"
    byte_s = hold_s / COMMAND_BYTES if hold_s else 0.0
    while True:
        wait_readable(fd, time.monotonic() + 1.0)
        data = os.read(fd, 4096)
        if not data:
            return
        if data.endswith(b"\0"):
            if hold_s:
                t = time.monotonic() + hold_s
                while time.monotonic() < t:
                    wait_readable(fd, t)  # nothing else comes: just the wait
                t += len(answer) * byte_s
                while time.monotonic() < t:
                    wait_readable(fd, t)
            os.write(fd, answer)


def _with_peer(hold_s: float):
    master, slave = os.openpty()
    tty.setraw(slave)
    peer = subprocess.Popen([sys.executable, __file__, "--peer", os.ttyname(slave), str(hold_s)])
    time.sleep(0.5)
    return master, slave, peer


def bare_realtime(ts_s: float, seconds: float = 10.0) -> dict:
    """The robot's side here, on its own clock: a sensor-sized frame every ts_s;
    the peer answers each with a command-sized frame at once."""
    master, slave, peer = _with_peer(0.0)
    rtt, missed, ticks, answered = [], 0, 0, True
    try:
        tick = time.monotonic() + ts_s
        end = tick + seconds
        probe = bytes(SENSOR_BYTES - 1).replace(b"\0", b"\2") + b"\0"
        sent = time.monotonic()
        while tick < end:
            while wait_readable(master, tick):
                if os.read(master, 4096).endswith(b"\0"):
                    rtt.append(time.monotonic() - sent)
                    answered = True
            now = time.monotonic()
            while tick <= now:  # a late wake-up: the ticks it slept through
                missed += 0 if answered else 1
                answered = False
                ticks += 1
                tick += ts_s
            sent = time.monotonic()
            os.write(master, probe)
    finally:
        peer.kill()
        peer.wait()
        os.close(master)
        os.close(slave)
    rtt.sort()
    return {
        "rate_hz": len(rtt) / seconds,
        "rtt_p50_ms": 1e3 * rtt[len(rtt) // 2],
        "rtt_p99_ms": 1e3 * rtt[int(0.99 * len(rtt))],
        "missed": missed,
        "ticks": ticks,
    }


def bare_lockstep(baud: int, steps: int = 1500) -> float:
    """Steps per second of a command-sized frame out and a sensor-sized frame
    back through a peer that holds each for its line time at `baud`."""
    byte_s = BITS_PER_BYTE / baud
    master, slave, peer = _with_peer(COMMAND_BYTES * byte_s)
    probe = bytes(COMMAND_BYTES - 1).replace(b"\0", b"\2") + b"\0"
    try:
        t0 = time.perf_counter()
        for _ in range(steps):
            os.write(master, probe)
            while not os.read(master, 4096).endswith(b"\0"):
                pass
        return steps / (time.perf_counter() - t0)
    finally:
        peer.kill()
        peer.wait()
        os.close(master)
        os.close(slave)


def median(runs: list[dict], *keys: str) -> float:
    values = []
    for r in runs:
        for k in keys:
            r = r[k]
        values.append(r)
    return statistics.median(values)


CASES = ("realtime-1ms", "realtime-10ms", "lockstep")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs of each case (default 3)")
    ap.add_argument(
        "--case",
        action="append",
        choices=CASES,
        help="run only this case (repeatable; default: all three)",
    )
    args = ap.parse_args()
    cases = args.case or CASES
    with tempfile.TemporaryDirectory() as tmp:
        fast = profile_with_ts(Path(tmp), 1.0)
        paper = builtin_profile_path()
        print(f"real-time mode over a pty (the robot on its own clock); medians of {args.repeat}")
        print(
            f"{'Ts':>6} {'target':>8} {'achieved':>9} {'loop rtt p50/p99':>18}"
            f" {'cmd->frame p50/p99':>20} {'missed':>14}   bare pty: rate, rtt p50/p99, missed"
        )
        for ts, path in ((1.0, fast), (10.0, paper)):
            if f"realtime-{ts:g}ms" not in cases:
                continue
            ours, bare = [], []
            for _ in range(args.repeat):
                bare.append(bare_realtime(ts / 1000))
                ours.append(run(path, "realtime"))
            print(
                f"{ts:>4g}ms {1000 / ts:>6.0f}Hz {median(ours, 'host', 'rate_hz'):>7.1f}Hz"
                f" {median(ours, 'robot', 'loop_rtt_p50_ms'):>8.3f}"
                f"/{median(ours, 'robot', 'loop_rtt_p99_ms'):.3f}ms"
                f" {median(ours, 'host', 'rtt_p50_ms'):>9.3f}/{median(ours, 'host', 'rtt_p99_ms'):.3f}ms"
                f" {median(ours, 'robot', 'missed_ticks'):>6.0f}/{median(ours, 'robot', 'sensor_frames'):<7.0f}"
                f"   {median(bare, 'rate_hz'):.1f}Hz, {median(bare, 'rtt_p50_ms'):.3f}"
                f"/{median(bare, 'rtt_p99_ms'):.3f}ms, {median(bare, 'missed'):.0f}"
                f"/{median(bare, 'ticks'):.0f}"
            )
        if "lockstep" not in cases:
            return
        limit = 115200 / (BITS_PER_BYTE * (SENSOR_BYTES + COMMAND_BYTES))
        ours, bare = [], []
        for _ in range(args.repeat):
            bare.append(bare_lockstep(115200))
            ours.append(run(paper, "lockstep", baud=115200)["steps_per_s"])
        ratios = [o / b for o, b in zip(ours, bare)]
        print(
            f"lockstep at 115200 baud: {statistics.median(ours):.1f} control steps/s; the frames"
            f" ({SENSOR_BYTES} bytes up, {COMMAND_BYTES} down, {BITS_PER_BYTE} bits a byte) allow"
            f" {limit:.1f}/s: {100 * statistics.median(ours) / limit:.1f}%; bare pty"
            f" {statistics.median(bare):.1f}/s ({100 * statistics.median(bare) / limit:.1f}%);"
            f" ours / bare {statistics.median(ratios):.3f}"
        )


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--peer":
        _peer(sys.argv[2], float(sys.argv[3]))
    else:
        main()
