"""How soon the bench's first COMMAND of each episode follows the robot's first SENSOR.

    .venv/bin/python benchmarks/first_command_latency.py [--controller pd|AGENT.npz] [--tries 5]

The reference firmware's watchdog stops the motors 200 ms after the last
command, counting from the episode's start, so the first COMMAND must follow
the first SENSOR within one Ts (10 ms) in every episode, the first one too:
whatever is compiled or loaded on first use has to be ready before it.
Measured on `--device emulator` (the emulator's robot served by a thread of
this process, over its real serial link code) with a fresh process, from the
moment the bench receives the sample-0 SENSOR to the moment it sends the
COMMAND for it.
"""

from __future__ import annotations

import argparse
import time

from devices.protocol import messages as m
from hil.eval.tries import evaluate_on_device
from hil.options import setup


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="pd", help="p, pd or an agent file (default: pd)")
    ap.add_argument("--tries", type=int, default=5)
    ap.add_argument("--robot", default="paper-real")
    args = ap.parse_args()
    profile, track = setup.robot(args.robot, None), setup.track("paper-complex")
    controller = setup.controller(args.controller, profile, None, None, None)
    device = setup.device("emulator", profile, track)
    gaps, first = [], [None]
    with device:
        send, receive = device.link.send, device.link.receive

        def timed_receive(timeout: float):
            got = receive(timeout)
            if any(isinstance(x, m.Sensor) and x.sample == 0 for x in got):
                first[0] = time.perf_counter()
            return got

        def timed_send(msg) -> None:
            if isinstance(msg, m.Command) and msg.sample == 0 and first[0] is not None:
                gaps.append(time.perf_counter() - first[0])
                first[0] = None
            send(msg)

        device.link.receive, device.link.send = timed_receive, timed_send
        evaluate_on_device(device, controller, profile, track, args.tries, 0)
    print(
        f"first COMMAND after the first SENSOR, controller {args.controller}, robot"
        f" {args.robot}, Ts {profile.ts_s * 1e3:g} ms"
    )
    for k, gap in enumerate(gaps, 1):
        print(f"  episode {k}: {gap * 1e3:.2f} ms")


if __name__ == "__main__":
    main()
