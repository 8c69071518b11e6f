"""`hil eval`: the five-try protocol on any device."""
from __future__ import annotations

import json
import sys

from hil import setup
from hil.episode import EpisodeResult, five_tries
from hil.rules import ArrayGeometry, EpisodeRules


def eval_command(args) -> int:
    profile = setup.robot(args.robot, args.model)
    track = setup.track(args.track)
    controller = setup.controller(args.controller, profile)
    device = setup.device(args.device, profile, track)
    rules = EpisodeRules.for_run(track, profile)
    header = (f"controller {describe(controller)} | track {track.name} ({len(track.segments)}"
              f" segments, {track.length_m:.2f} m) | robot {profile.name}"
              f" ({profile.kinematics} kinematics) | device {args.device} | seed {args.seed}")
    on_try = None if args.json else (lambda k, r: print(table_row(k, r, rules.segments), flush=True))
    with device:
        if not args.json:
            print(header)
            print(TABLE_HEAD)
        results = five_tries(device, controller, rules, ArrayGeometry.of(profile), track,
                             args.tries, args.seed, on_try)
    best = max(range(len(results)), key=lambda i: results[i].score)
    if args.json:
        print(json.dumps({
            "controller": controller.config(), "track": track.name, "robot": profile.name,
            "kinematics": profile.kinematics, "device": args.device, "seed": args.seed,
            "segments_total": rules.segments,
            "tries": [{"try": k, **r.as_dict()} for k, r in enumerate(results, start=1)],
            "best_score": results[best].score, "best_try": best + 1}, indent=2))
    else:
        print(f"best score {results[best].score:.2f} (try {best + 1} of {len(results)})")
    failed = [r for r in results if r.end == "link-lost"]
    if failed:
        print(f"hil eval: {len(failed)} tries lost the link: {failed[0].detail}", file=sys.stderr)
        return 1
    return 0


TABLE_HEAD = f"{'try':>3}  {'direction':<9}  {'segments':>8}  {'time [s]':>8}  {'score':>8}  end"


def table_row(k: int, r: EpisodeResult, total: int) -> str:
    return (f"{k:>3}  {r.direction:<9}  {f'{r.segments}/{total}':>8}  {r.time_s:>8.2f}"
            f"  {r.score:>8.2f}  {r.end}")


def describe(controller) -> str:
    cfg = controller.config()
    params = ", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}"
                       for k, v in cfg.items() if k != "controller")
    return f"{cfg['controller']} ({params})"
