"""`hil sweep`: learners x parameters x seeds x tracks x robots, trained and
evaluated in batches, on this machine or a Ray cluster (docs/sweep.md)."""

from __future__ import annotations

import json
from pathlib import Path

from hil.options.arguments import count, positive_int
from hil.progress import ProgressDisplay
from hil.sweep.engines import ENGINES, cores, run_sweep
from hil.sweep.report import summary, write_report
from hil.sweep.spec import load_spec

MAX_WORKERS = 4096


def sweep_command(args) -> int:
    spec = load_spec(args.spec)
    out = Path(args.out) if args.out else Path("sweeps") / Path(args.spec).stem
    with ProgressDisplay("sweep", None, "points", quiet=args.json) as display:

        def progress(done: int, total: int, elapsed_s: float) -> None:
            display.update(done, total, force=done == total)

        run = run_sweep(
            spec,
            out,
            args.engine,
            args.workers,
            args.address,
            args.batch_size,
            args.resume,
            args.save_agents,
            progress,
        )
    report, drawn = write_report(out, run.rows, Path(args.spec).name, draw=args.figure)
    files = [*run.files, report, *drawn]
    if args.json:
        print(
            json.dumps(
                {
                    "spec": args.spec,
                    "out": str(out),
                    "engine": args.engine,
                    "points": len(run.points),
                    "computed": run.computed,
                    "reused": run.reused,
                    "batches": run.batches,
                    "rows": len(run.rows),
                    "elapsed_s": round(run.elapsed_s, 3),
                    "files": [str(f) for f in files],
                    "results": summary(run.rows),
                },
                indent=2,
            )
        )
        return 0
    print(report.read_text())
    print(
        f"{len(run.points)} points: {run.computed} run in {run.batches} batches on"
        f" {args.engine}, {run.reused} found in {out}; {run.elapsed_s:.1f} s"
    )
    print(
        "written: "
        + ", ".join(str(f) for f in files)
        + (f", {out / 'agents'}/" if args.save_agents else "")
    )
    return 0


def register(sub) -> None:
    """The `hil sweep` subcommand: options, help and run function."""
    p = sub.add_parser(
        "sweep",
        help="train and evaluate learners over parameters and seeds",
        description="Expand a sweep spec (TOML: learners, parameter values or"
        " ranges, seeds, tracks, robots; docs/sweep.md) into points, train them"
        " in batches on the batched simulator, evaluate each agent with the"
        " five-try protocol, and write one table (CSV, JSON), a report and"
        " figures. The same spec gives the same table on either engine, for any"
        " number of workers.",
    )
    p.add_argument(
        "spec", metavar="SPEC.toml", help="the sweep spec (docs/examples/sweep-small.toml)"
    )
    p.add_argument(
        "--engine",
        choices=ENGINES,
        default="local",
        help="local: worker processes on this machine; ray: Ray tasks, on this"
        " machine or the cluster at --address (pip install 'hil[ray]')"
        " (default: local)",
    )
    p.add_argument(
        "--address",
        metavar="ADDR",
        help="join this Ray cluster (e.g. 10.0.0.5:6379, or auto) instead of starting"
        " Ray here; needs --engine ray",
    )
    p.add_argument(
        "--workers",
        type=count(MAX_WORKERS),
        metavar="N",
        help=f"batches run at once (local default: 1, this process, the trainer"
        f" on all {cores()} cores; ray default: the CPU count, or with --address"
        f" the cluster's CPUs)",
    )
    p.add_argument(
        "--batch-size",
        type=positive_int,
        default=0,
        metavar="N",
        help="agents per training batch (default: enough batches for every worker,"
        " at most 64 agents each); the table does not depend on it",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        help="folder for points/, table.csv, table.json, report.md and the figures"
        " (default: sweeps/SPEC-NAME)",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="keep the points DIR already holds and run only the others",
    )
    p.add_argument(
        "--save-agents",
        action="store_true",
        help="also write each trained agent to DIR/agents/POINT.npz",
    )
    p.add_argument(
        "--no-figure",
        dest="figure",
        action="store_false",
        help="write the report without its figures (PNG, SVG)",
    )
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.epilog = (
        "examples:\n  hil sweep docs/examples/sweep-small.toml --out runs/small\n"
        "  hil sweep big.toml --engine ray --address auto --out runs/big --resume"
    )
    p.set_defaults(run=sweep_command, check=check_sweep)


def check_sweep(args) -> None:
    from hil.errors import UsageError

    if args.address is not None and args.engine != "ray":
        raise UsageError("--address: only the ray engine joins a cluster (add --engine ray)")
