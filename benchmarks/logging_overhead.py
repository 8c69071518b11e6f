"""What recording costs.

    .venv/bin/python benchmarks/logging_overhead.py [--repeats 5]

1. The one-robot loop (PD on paper-complex, the in-process simulator, five
   tries as hil eval runs them): steps per second with the MCAP recorder on
   and off; and how long closing the file then waits for the recorder
   process to finish its backlog (once per run, timed apart).
2. The recorder's message rate against the mcap library's bare Writer, the
   same JSON payload encoded the same way (orjson), the same process.
3. Batched training (10 agents, 2000 episodes): throughput with the training
   log (every episode's events; the frames of every 100th and the best, the
   best run again at the end as hil train does, and closing the file) on and
   off.
Every repeat runs on and off back to back, in alternating order, in one
process; the figures are medians of --repeats, the ratio the median of the
repeats' ratios (the machine's load moves the rates more than the ratio).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import orjson
from mcap.writer import CompressionType, Writer

from devices.world.profiles import default_profile
from devices.world.sim_device import SimDevice
from devices.world.tracks import resolve_track
from hil.controllers.pd import make_pd
from hil.eval.tries import evaluate, on_device
from hil.learning.encoding import StateEncoder
from hil.learning.learners import learner
from hil.learning.trainer import BatchTrainer
from hil.rules import ArrayGeometry, EpisodeRules
from hil.run_log import RunLog, TrainingLog
from logs.recorder import Recorder


def eval_rate(folder: Path, log: bool) -> float:
    profile, track = default_profile(), resolve_track("paper-complex")
    dev = SimDevice(profile, track)
    dev.open()
    rules, geometry = EpisodeRules.for_run(track, profile), ArrayGeometry.of(profile)
    rec = Recorder(folder / f"eval-{time.time_ns()}.mcap") if log else None
    run_log = RunLog(rec) if rec else None
    if run_log:
        run_log.begin(profile, track, rules, geometry, {"controller": "pd"}, "sim", 0)
    t0 = time.perf_counter()
    results = evaluate(
        on_device(dev, make_pd(profile.ts_s), rules, geometry),
        track,
        rules,
        TRIES,
        0,
        run_log=run_log,
    )
    wall = time.perf_counter() - t0
    if rec:  # the recorder process's backlog, once at the end: timed apart
        t1 = time.perf_counter()
        rec.close()
        CLOSE_S.append(time.perf_counter() - t1)
    return sum(r.steps for r in results) / wall


CLOSE_S: list[float] = []  # eval_rate's waits at close
TRIES = 25  # five-try runs back to back: about 25,000 steps, a second or two

EPISODES = 2000  # the paper's training length: sampling cost is per 100 episodes

PAYLOAD = {
    "run": 1,
    "episode": 3,
    "seq": 1234,
    "t_s": 12.34,
    "sensors": 245760,
    "markers": 0,
    "truth": {"x": 1.0, "y": 2.0, "heading": 0.3, "progress_m": 4.5, "off_track_m": 0.001},
}


def recorder_rate(folder: Path, n: int) -> float:
    rec = Recorder(folder / f"rate-{time.time_ns()}.mcap")
    t0 = time.perf_counter()
    for _ in range(n):
        rec.write("/sensor", PAYLOAD)
    rec.close()
    return n / (time.perf_counter() - t0)


def bare_rate(folder: Path, n: int) -> float:
    with open(folder / f"bare-{time.time_ns()}.mcap", "wb") as f:
        w = Writer(f, chunk_size=256 * 1024, compression=CompressionType.ZSTD)
        w.start()
        sid = w.register_schema("s", "jsonschema", b"{}")
        cid = w.register_channel("/sensor", "json", sid)
        t0 = time.perf_counter()
        for k in range(n):
            t = time.time_ns()
            w.add_message(cid, log_time=t, publish_time=t, data=orjson.dumps(PAYLOAD), sequence=k)
        w.finish()
    return n / (time.perf_counter() - t0)


def train_rate(folder: Path, log: bool) -> float:
    profile, track = default_profile(), resolve_track("paper-train")
    configs = [learner("sa-mimo")] * 10
    trainer = BatchTrainer(
        profile,
        track,
        configs,
        list(range(10)),
        EPISODES,
        StateEncoder.for_profile(profile),
        capture_every=100 if log else 0,
        capture_best=log,
    )
    on = frames = None
    rec = Recorder(folder / f"train-{time.time_ns()}.mcap") if log else None
    if rec:
        tlog = TrainingLog(rec)
        tlog.begin(
            profile,
            track,
            trainer.rules,
            ArrayGeometry.of(profile),
            [{}] * 10,
            list(range(10)),
            EPISODES,
        )
        on = lambda i, a, b: tlog.episodes(i, i, trainer.curve(i), a, b, ("ccw", "cw"))
        frames = lambda i, ep, rows: tlog.frames(i, i, ep, rows, False, "ccw", "sample")
    t0 = time.perf_counter()
    trainer.run(on_episodes=on, on_frames=frames)
    if rec:  # as hil train does: each agent's best, run again and logged
        for i in range(10):
            best = trainer.best_frames(i)
            if best is not None and best[0] % 100:
                tlog.frames(i, i, best[0], best[1], False, "ccw", "best")
        rec.close()
    wall = time.perf_counter() - t0
    return trainer.steps.sum() / wall


def paired(repeats: int, off, on) -> tuple[float, float, float]:
    """Medians of off(), on() and their ratio, the order alternating."""
    offs, ons, ratios = [], [], []
    for k in range(repeats):
        pair = (off(), on()) if k % 2 == 0 else tuple(reversed((on(), off())))
        offs.append(pair[0])
        ons.append(pair[1])
        ratios.append(pair[1] / pair[0])
    med = statistics.median
    return med(offs), med(ons), med(ratios)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    n = args.repeats
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        eval_rate(folder, True), train_rate(folder, True)  # warm up
        off, on, ratio = paired(
            n, lambda: eval_rate(folder, False), lambda: eval_rate(folder, True)
        )
        print(
            f"one-robot loop: {off:,.0f} steps/s without the recorder, {on:,.0f} with"
            f" ({ratio:.2f}x); each step records 4 messages; closing the log then waits"
            f" {statistics.median(CLOSE_S) * 1e3:.0f} ms (median)"
        )
        bare, ours, ratio = paired(
            n, lambda: bare_rate(folder, 20000), lambda: recorder_rate(folder, 20000)
        )
        print(f"recorder: {ours:,.0f} messages/s; bare mcap Writer: {bare:,.0f}/s ({ratio:.2f}x)")
        off, on, ratio = paired(
            n, lambda: train_rate(folder, False), lambda: train_rate(folder, True)
        )
        print(
            f"batched training (10 agents): {off:,.0f} agent-steps/s without the episode log,"
            f" {on:,.0f} with ({ratio:.2f}x)"
        )


if __name__ == "__main__":
    main()
