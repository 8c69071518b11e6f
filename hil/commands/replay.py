"""`hil replay LOG...`: the runs and episodes in a log, each recomputed from its
frames and checked against what was recorded; several logs (or a folder of
them) one after the other, a log that cannot be read named and the others
replayed."""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
from pathlib import Path
from typing import IO

from hil.errors import UsageError
from hil.offline.json_stream import Streamed, write_document
from hil.offline.replay import MALFORMED, EpisodeReader, check_episode, malformed
from hil.offline.transitions import log_paths
from hil.offline.wire_check import check_wire
from hil.progress import ReadingProgress
from logs.reader import LogError, LogStream


def replay_command(args) -> int:
    paths = log_paths(args.logs)
    if len(args.logs) == 1 and not Path(args.logs[0]).is_dir():
        return replay_one(paths[0], args, sys.stdout)
    return replay_several(paths, args)


def replay_one(path: Path, args, out: IO[str]) -> int:
    """One log's report on `out`; a log that cannot be read as a UsageError."""
    try:
        if args.wire:  # the raw bytes alone: also an emulator's log, which has no rules
            return wire_report(LogStream(path), args.json, out)
        return episodes_report(LogStream(path), args.json, out)
    except LogError as exc:
        raise UsageError(str(exc)) from None
    except MALFORMED as exc:
        raise UsageError(malformed(path, exc)) from None


def replay_several(paths: list[Path], args) -> int:
    """Each log's report in turn; one that cannot be read is named and the
    next one replayed (exit status 1), or with --strict refused (2).
    --json: {"logs": [each report], "bad_logs": {log: why}}, written whole."""
    codes, bad = [], {}
    with tempfile.TemporaryFile("w+", encoding="utf-8") as spool:
        if args.json:
            spool.write('{"logs": [')
        for path in paths:
            try:
                with tempfile.TemporaryFile("w+", encoding="utf-8") as one:
                    codes.append(replay_one(path, args, one if args.json else sys.stdout))
                    if args.json:  # a report is added whole or not at all
                        spool.write(",\n" if len(codes) > 1 else "")
                        one.seek(0)
                        shutil.copyfileobj(one, spool)
            except UsageError as exc:
                if args.strict:
                    raise
                bad[str(path)] = str(exc)
                if not args.json:
                    print(f"NOT USED: {exc}")
            if not args.json:
                print()
        if args.json:
            spool.write(f'],\n"bad_logs": {json.dumps(bad, indent=2)}}}\n')
            spool.seek(0)
            shutil.copyfileobj(spool, sys.stdout)
    differ = sum(code == 1 for code in codes)
    if not args.json:
        print(
            f"hil replay: {len(paths)} logs: {len(codes)} replayed"
            + (f", {differ} with differences" if differ else "")
            + (
                f", {len(bad)} could not be read (named above; --strict refuses them)"
                if bad
                else ""
            )
        )
    return 1 if differ or bad else 0


def read_checks(log: LogStream, quiet: bool, keep_events: bool):
    """Every episode of the log checked, streamed, with progress on stderr."""
    reader = EpisodeReader(log, keep_events)
    checks = []
    with ReadingProgress(log.size, quiet) as progress:
        for episode in reader:
            checks.append(check_episode(episode))
            progress.show(log.path.name, log.position, sum(log.counts.values()), len(checks))
    return checks, reader


def lost_json(log: LogStream, reader: EpisodeReader) -> list[dict]:
    return [
        {
            "run": e.run,
            "episode": e.episode,
            "what": e.what,
            "chunks": [
                {"start_ns": c.start_ns, "end_ns": c.end_ns, "at": log.span(c.start_ns, c.end_ns)}
                for c in e.chunks
            ],
        }
        for e in reader.lost
    ]


def episodes_report(log: LogStream, as_json: bool, out: IO[str]) -> int:
    checks, reader = read_checks(log, as_json, keep_events=as_json)
    events_only = reader.events_only
    counts = dict(sorted(log.counts.items()))
    mismatched = [c for c in checks if c.matches is False]
    if as_json:
        # written whole to a spool first: stdout gets the whole document or nothing
        with tempfile.TemporaryFile("w+", encoding="utf-8") as spool:
            write_document(
                [
                    ("log", str(log.path)),
                    ("complete", log.complete),
                    ("problem", log.problem),
                    ("messages", counts),
                    ("metadata", log.metadata),
                    ("attachments", sorted(log.attachment_names)),
                    ("episodes", Streamed(c.as_dict() for c in checks)),
                    ("episodes_without_frames", Streamed(events_only.all())),
                    ("lost_episodes", lost_json(log, reader)),
                    ("damage", reader.damage()),
                    ("all_match", not mismatched),
                ],
                spool,
            )
            spool.seek(0)
            shutil.copyfileobj(spool, out)
        return 1 if mismatched else 0
    damage = (
        ""
        if not log.problem
        else f"; DAMAGED: {log.problem}"
        if log.complete
        else f"; INCOMPLETE: {log.problem}"
    )
    print(f"{log.path}: {sum(counts.values())} messages{damage}")
    print("  " + ", ".join(f"{t} {n}" for t, n in counts.items()))
    if log.attachment_names:
        print(f"  attachments: {', '.join(sorted(log.attachment_names))}")
    print(
        f"{'run':>3} {'ep':>3} {'try':>3}  {'direction':<9} {'frames':>6} {'segments':>8}"
        f" {'time [s]':>8} {'score':>8}  {'end':<10} recorded"
    )
    for c in checks:
        verdict = (
            "frames lost in a damaged chunk"
            if c.damaged
            else "aborted (no end recorded: the run was stopped in it): not compared"
            if c.aborted and c.recorded is None
            else "log breaks off first"
            if c.recorded is None
            else f"aborted ({c.recorded.get('detail') or 'stopped'}): not compared"
            if c.aborted
            else "matches"
            if c.matches
            else f"DIFFERS: recorded {c.recorded['score']:.4f} {c.recorded['end']}"
        )
        print(
            f"{c.run:>3} {c.episode:>3} {c.try_no if c.try_no is not None else '-':>3}"
            f"  {c.direction:<9} {c.frames:>6} {c.segments:>8} {c.time_s:>8.2f}"
            f" {c.score:>8.2f}  {c.end:<10} {verdict}"
        )
    if events_only.count:
        print(f"{events_only.count} episodes recorded as events only (training; no frames):")
        for e in events_only.shown():
            print(
                f"{e['run']:>3} {e['episode']:>5}  {e['direction']:<9} {e['segments']:>8}"
                f" {e['time_s']:>8.2f} {e['score']:>8.2f}  {e['end']:<10} {e['detail']}"
            )
        if events_only.count > len(events_only.shown()):
            print(
                f"  ... {events_only.count - len(events_only.shown())} more in the log"
                f" (--json lists all)"
            )
    damage = reader.damage()
    if damage:
        print("lost to damage:")
        for line in damage:
            print(f"  {line}")
    if mismatched:
        print(f"hil replay: {len(mismatched)} episodes differ from their recorded result")
        return 1
    return 0


def wire_report(log, as_json: bool, out: IO[str]) -> int:
    try:
        w = check_wire(log)
    except LogError as exc:
        raise UsageError(str(exc)) from None
    if as_json:
        print(json.dumps({"log": str(log.path), **w.as_dict()}, indent=2), file=out)
    else:
        print(
            f"{log.path}: {w.rx_bytes} bytes received, {w.tx_bytes} sent; re-decoded"
            f" {w.rx_messages} and {w.tx_messages} messages ({w.damaged_frames} damaged frames)"
        )
        print(
            f"  sensor frames: {w.sensor_frames_on_wire} on the wire, {w.sensor_frames_logged}"
            f" logged; commands: {w.commands_on_wire} on the wire, {w.commands_logged} logged"
        )
        for line in w.left_out:
            print(f"  DAMAGED: {line}")
        where = " outside the damaged chunks" if w.left_out else ""
        print(
            f"  the raw bytes agree with the decoded channels{where}"
            if w.matches
            else "  MISMATCH:\n    " + "\n    ".join(w.mismatches)
        )
    return 0 if w.matches else 1


def register(sub) -> None:
    """The `hil replay` subcommand: options, help and run function."""
    p = sub.add_parser(
        "replay",
        help="list and re-check the episodes of an MCAP log",
        description="List the runs and episodes in a log (also one cut short by a"
        " crash: everything that was flushed), recompute every episode's reward"
        " and score from the logged frames and commands alone, and check them"
        " against what was recorded. Exit 1 if any differ.",
    )
    p.add_argument(
        "logs",
        nargs="+",
        metavar="LOG.mcap|FOLDER",
        help="a log written by hil eval, train, emulate or tui; or several, or folders"
        " of them (their .mcap files, in name order), replayed one after the other",
    )
    p.add_argument(
        "--wire",
        action="store_true",
        help="re-decode the raw bytes on the wire and check them against the decoded"
        " sensor and command channels",
    )
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument(
        "--strict",
        action="store_true",
        help="with several logs: refuse (exit status 2) one that cannot be read,"
        " instead of naming it, replaying the others and exiting with status 1",
    )
    p.epilog = "examples:\n  hil replay runs/eval.mcap --wire\n  hil replay runs/"
    p.set_defaults(run=replay_command)
