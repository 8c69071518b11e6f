"""What the live view (--foxglove) costs.

    .venv/bin/python benchmarks/live_overhead.py [--repeats 5]

The live view runs in the recorder's process (logs/live.py), so the bench's
loop does no more work for it; what it adds is work for that process, which
the loop feels only when the process falls behind (the pipe fills) or shares
its core. Measured three ways, each against the file alone, in one process,
the order alternating (medians; the ratio the median of the repeats' ratios):
1. the recorder's message rate (20,000 /sensor messages, until all are written
   and handed to the SDK);
2. the one-robot loop (PD on paper-complex, 25 tries on the in-process
   simulator, as logging_overhead.py runs it) in steps per second;
each with the live view and no client, and with a client subscribed to every
channel in a process of its own (it reads all it is sent).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from logging_overhead import PAYLOAD, TRIES, paired

from devices.world.profiles import default_profile
from devices.world.sim_device import SimDevice
from devices.world.tracks import resolve_track
from hil.controllers.pd import make_pd
from hil.eval.tries import evaluate, on_device
from hil.rules import ArrayGeometry, EpisodeRules
from hil.run_log import RunLog
from logs.recorder import Recorder

MESSAGES = 20000


def client(port: int) -> None:
    """A Foxglove client: subscribe to every channel, read until the server closes."""
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    received = 0
    with connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"]) as ws:
        channels = []
        while not channels:
            msg = json.loads(ws.recv())
            channels = msg.get("channels", []) if msg["op"] == "advertise" else []
        ws.send(
            json.dumps(
                {
                    "op": "subscribe",
                    "subscriptions": [
                        {"id": k, "channelId": c["id"]} for k, c in enumerate(channels, 1)
                    ],
                }
            )
        )
        print("subscribed", flush=True)
        try:
            for frame in ws:
                received += isinstance(frame, bytes)
        except ConnectionClosed:
            pass
    print(received, flush=True)


class Run:
    """A recorder for one measurement: the file, the live view or not, a client or not."""

    def __init__(self, folder: Path, live: bool, with_client: bool) -> None:
        self.rec = Recorder(
            folder / f"live-{time.time_ns()}.mcap", live=("127.0.0.1", 0) if live else None
        )
        self.client = None
        if with_client:
            self.client = subprocess.Popen(
                [sys.executable, __file__, "--client", str(self.rec.live_port)],
                stdout=subprocess.PIPE,
                text=True,
            )
            assert self.client.stdout.readline().strip() == "subscribed"
            time.sleep(0.2)  # the server takes the subscription on its own thread

    def close(self) -> int | None:
        """Close the recorder; the messages the client read."""
        self.rec.close()
        if self.client is None:
            return None
        got = int(self.client.stdout.readline())
        self.client.wait()
        return got


RECEIVED: list[float] = []  # the share of the messages a client read


def message_rate(folder: Path, live: bool, with_client: bool) -> float:
    run = Run(folder, live, with_client)
    t0 = time.perf_counter()
    for _ in range(MESSAGES):
        run.rec.write("/sensor", PAYLOAD)
    run.rec.flush()  # all written and sent; closing (and its linger) apart
    rate = MESSAGES / (time.perf_counter() - t0)
    got = run.close()
    if got is not None:
        RECEIVED.append(got / MESSAGES)
    return rate


def loop_rate(folder: Path, live: bool, with_client: bool) -> float:
    profile, track = default_profile(), resolve_track("paper-complex")
    dev = SimDevice(profile, track)
    dev.open()
    rules, geometry = EpisodeRules.for_run(track, profile), ArrayGeometry.of(profile)
    run = Run(folder, live, with_client)
    run_log = RunLog(run.rec)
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
    run.close()
    return sum(r.steps for r in results) / wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--client", type=int, metavar="PORT", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.client is not None:
        return client(args.client)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        loop_rate(folder, True, True)  # warm up
        for what, rate, unit in (
            ("recorder", message_rate, "messages/s"),
            ("one-robot loop", loop_rate, "steps/s"),
        ):
            for live, with_client, label in (
                (True, False, "live view, no client"),
                (True, True, "live view, a client"),
            ):
                RECEIVED.clear()
                off, on, ratio = paired(
                    args.repeats,
                    lambda rate=rate: rate(folder, False, False),
                    lambda rate=rate, live=live, with_client=with_client: rate(
                        folder, live, with_client
                    ),
                )
                read = (
                    f"; the client read {100 * statistics.median(RECEIVED):.0f}% (median)"
                    if RECEIVED
                    else ""
                )
                print(
                    f"{what}: file only {off:,.0f} {unit}, {label} {on:,.0f} ({ratio:.2f}x){read}"
                )


if __name__ == "__main__":
    main()
