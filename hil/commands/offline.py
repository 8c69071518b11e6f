"""`hil retrain` and `hil export`: learning from logs, and logs as a dataset."""

from __future__ import annotations

import base64
import itertools
import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from hil import __version__
from hil.errors import UsageError
from hil.files import atomic_write, check_writable
from hil.learning.agent_file import save_agent
from hil.learning.encoding import StateEncoder
from hil.learning.learners import LEARNERS, learner
from hil.offline.can_export import can_log_formats, write_can_log
from hil.offline.npz_columns import NpzColumns
from hil.offline.replay import MALFORMED, malformed
from hil.offline.retrain import encoded, retrained_agent
from hil.offline.transitions import LogEpisodes, log_paths
from hil.options.arguments import MAX_BUCKETS, MAX_SWEEPS, count
from hil.progress import ProgressDisplay
from logs.reader import LogError, LogStream


def logs_of(
    given: list[str], quiet: bool, telemetry: bool = False, strict: bool = False
) -> LogEpisodes:
    return LogEpisodes(log_paths(given), quiet, telemetry, strict)


def exit_status(source: LogEpisodes) -> int:
    """1 when a log could not be used (named in the report), else 0."""
    return 1 if source.bad() else 0


@contextmanager
def reading(given: list[str]) -> Iterator[None]:
    """The log errors of the reading inside as the user's: a log that cannot
    be read, or whose messages are not hil's (a UsageError passes as it is)."""
    try:
        yield
    except UsageError:
        raise
    except LogError as exc:
        raise UsageError(str(exc)) from None
    except MALFORMED as exc:
        raise UsageError(malformed(", ".join(given), exc)) from None


def print_logs(source: LogEpisodes) -> None:
    """Which episodes came from which log, what each lost, and which could
    not be used."""
    for s in source.logs:
        if s.bad and not s.episodes:
            print(f"  NOT USED: {s.bad}")
            continue
        print(
            f"  {s.path}: {s.episodes} episodes, {s.transitions} transitions"
            + (f"; note: {s.problem}; what could be read was used" if s.problem else "")
            + (f"; BROKE OFF: {s.bad}" if s.bad else "")
        )
        for line in s.lost:
            print(f"    {line}; left out")
    bad = source.bad()
    if bad:
        print(
            f"{len(bad)} of {len(source.logs)} logs could not be used whole (named above);"
            f" --strict refuses them instead"
        )


def logs_json(source: LogEpisodes) -> list[dict]:
    return [
        {
            "log": str(s.path),
            "episodes": s.episodes,
            "transitions": s.transitions,
            "problem": s.problem,
            "lost": s.lost,
            "bad": s.bad,
        }
        for s in source.logs
    ]


def retrain_command(args) -> int:
    out = Path(args.out)
    if out.suffix != ".npz":
        raise UsageError(f"--out {out}: agent files end in .npz")
    check_writable(out, args.force)
    try:
        config = learner(args.controller)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    source = logs_of(args.logs, args.json, strict=args.strict)
    encoders: list[StateEncoder] = []

    def encoder() -> StateEncoder:
        if not encoders:
            encoders.append(StateEncoder(args.buckets, args.previous, source.e_max))
        return encoders[0]

    with reading(args.logs):
        t = encoded(source, config, encoder)
    episodes = sum(s.episodes for s in source.logs)
    meta = {
        "retrained_from": [str(s.path) for s in source.logs],
        "sweeps": args.sweeps,
        "transitions": len(t),
        "episodes_in_logs": episodes,
        "hil_version": __version__,
        "encoder": encoder().describe(),
    }
    with ProgressDisplay("retraining", args.sweeps, "sweeps", quiet=args.json) as display:
        agent = retrained_agent(
            t, config, encoder(), args.sweeps, meta, lambda k, n: display.update(k, n)
        )
    save_agent(agent, out)
    problems = source.problems()
    summary = {
        "out": str(out),
        "controller": config.name,
        "transitions": len(t),
        "episodes": episodes,
        "sweeps": args.sweeps,
        "log_problems": problems,
        "logs": logs_json(source),
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(
            f"retrained {config.name} from {len(t)} transitions ({episodes} episodes in"
            f" {len(source.logs)} logs), {args.sweeps} sweeps: {out}"
        )
        print_logs(source)
    return exit_status(source)


EXPORT_FORMATS = ("npz", "minari", *can_log_formats())


def export_format(args) -> str:
    """--format, or the one --out's suffix names."""
    if args.format is not None:
        return args.format
    suffix = Path(args.out).suffix
    by_suffix = {".npz": "npz", **{ext: fmt for fmt, ext in can_log_formats().items()}}
    if suffix not in by_suffix:
        raise UsageError(
            f"--out {args.out}: no format for '{suffix or 'no suffix'}'; give"
            f" --format ({', '.join(EXPORT_FORMATS)}) or end --out in"
            f" {', '.join(by_suffix)}"
        )
    return by_suffix[suffix]


def export_command(args) -> int:
    fmt = export_format(args)
    if fmt in can_log_formats():
        return export_can(args, fmt)
    if fmt == "minari":
        return export_minari(args)
    out = Path(args.out)
    if out.suffix != ".npz":
        raise UsageError(f"--out {out}: the dataset is written as .npz")
    check_writable(out, args.force)
    source = logs_of(args.logs, args.json, strict=args.strict)
    columns = NpzColumns()
    sources, ends, lengths = [], [], []
    try:
        with reading(args.logs):
            for k, t in enumerate(source):
                for name in (
                    "observations",
                    "next_observations",
                    "actions",
                    "rewards",
                    "terminations",
                    "truncations",
                ):
                    columns.append(name, getattr(t, name))
                columns.append("episode", np.full(len(t), k, np.int32))
                sources.append(t.source)
                ends.append(t.end)
                lengths.append(len(t))
        names = [f"sensor{i}" for i in range(source.count)] + [
            "marker_left",
            "marker_right",
            "error",
            "seen",
        ]
        with atomic_write(out) as f:
            columns.write(
                f,
                {
                    "episode_lengths": np.array(lengths, np.int32),
                    "episode_source": np.array(sources),
                    "episode_end": np.array(ends),
                    "observation_names": np.array(names),
                    "format": np.array("hil-transitions"),
                    "version": np.array(1),
                },
            )
    finally:
        columns.close()
    return export_report(args, source, out, sum(lengths), len(lengths))


def export_report(args, source: LogEpisodes, out, transitions: int, episodes: int) -> int:
    if args.json:
        print(
            json.dumps(
                {
                    "out": str(out),
                    "transitions": transitions,
                    "episodes": episodes,
                    "log_problems": source.problems(),
                    "logs": logs_json(source),
                }
            )
        )
    else:
        print(
            f"exported {transitions} transitions in {episodes} episodes from"
            f" {len(source.logs)} logs: {out}"
        )
        print_logs(source)
    return exit_status(source)


def replay_options(start: dict) -> dict:
    """The reset options that start an episode of a log again on the simulator
    (docs/gym.md, "Minari datasets"): its direction and its device seed. An
    evaluation's or a device training's episode records its device seed; a
    batched training's records its agent's seed and its episode number, from
    which the trainer drew the device seed (episode_seeds). No device_seed
    where the log records no seed."""
    options = {"reverse": bool(start.get("reverse"))}
    seed, episode = start.get("seed"), start.get("episode")
    if seed is not None and start.get("try") is None and episode:
        from hil.learning.trainer import episode_seeds

        seed = episode_seeds(int(seed), int(episode))[-1]
    if seed is not None:
        options["device_seed"] = int(seed)
    return options


def replay_env_kwargs(source: LogEpisodes) -> dict:
    """hil.gym's keywords for the environment the logs' episodes replay on: the
    simulator (a dataset must rebuild its environment without the hardware),
    with the logs' robot, track and judge."""
    return {
        "device": "sim",
        "robot": source.robot,
        "track": source.track,
        "judge": source.judge if source.judge != "operator" else None,
    }


def export_minari(args) -> int:
    from hil.gym.minari_dataset import EpisodeError, episode_from_frames, write_dataset

    source = logs_of(args.logs, args.json, telemetry=True, strict=args.strict)
    counted = {"episodes": 0, "transitions": 0}

    def episodes():
        with reading(args.logs):
            for t in source:
                ep, n = t.episode, len(t)
                counted["episodes"] += 1
                counted["transitions"] += n
                try:
                    duties = np.stack(
                        [ep.arrays.left[:n], ep.arrays.right[:n]], axis=1
                    )  # as logged
                    yield episode_from_frames(
                        ep.arrays.sensors[: n + 1],
                        ep.arrays.markers[: n + 1],
                        duties,
                        t.rewards,
                        t.end,
                        t.action_index,
                        options=replay_options(ep.start),
                        metadata={"source": t.source, "score": ep.verdict().score},
                    )
                except EpisodeError as exc:
                    raise UsageError(f"{t.source}: {exc}") from None

    stream = episodes()
    with reading(args.logs):
        first = next(stream)  # the robot (sensors, Ts) is known from here on
        if source.ts_s is None:
            raise LogError(
                f"{source.paths[0]}: no robot metadata, so no period Ts for the"
                f" dataset: not a log of a bench run"
            )
    try:
        path = write_dataset(
            args.out,
            itertools.chain([first], stream),
            sensor_count=source.count,
            ts_s=source.ts_s,
            datasets_path=args.datasets_path,
            metadata={
                "source_logs": [str(p) for p in source.paths],
                "robot": source.robot,
                "track": source.track,
            },
            env_kwargs=replay_env_kwargs(source),
        )
    except UsageError:
        raise  # a log's, said by reading()
    except (FileExistsError, ValueError) as exc:
        raise UsageError(f"--out {args.out}: {exc}") from None
    return export_report(args, source, path, counted["transitions"], counted["episodes"])


def wire_records(
    paths: list[Path],
    strict: bool = True,
    bad: dict[str, str] | None = None,
    problems: dict[str, str] | None = None,
):
    """The CAN frames of the logs' /wire channels, in order: (t_ns, direction,
    can_id, data). Unless `strict`, a log that cannot be read is named in
    `bad` and the next one read; what a damaged log lost goes in `problems`."""
    found = False
    for path in paths:
        try:
            stream = LogStream(path)
            for chunk in stream.chunks({"/wire"}):
                times, wire = stream.decode_timed("/wire", chunk["/wire"])
                for t, w in zip(times, wire):
                    if w["can_id"] is None:
                        raise LogError(
                            f"{path}: its /wire traffic is serial bytes, not CAN"
                            f" frames; CAN log formats hold the traffic of a can:"
                            f" device"
                        )
                    found = True
                    yield t, w["direction"], w["can_id"], base64.b64decode(w["data_b64"])
            if stream.problem and problems is not None:
                problems[str(path)] = stream.problem
        except (LogError, *MALFORMED) as exc:
            if strict or bad is None:
                raise
            bad[str(path)] = str(exc) if isinstance(exc, LogError) else malformed(path, exc)
    if not found:
        if bad:
            raise LogError("no CAN frames: " + "; ".join(bad.values()))
        raise LogError(
            f"{', '.join(map(str, paths))}: no raw traffic (/wire) in these logs;"
            f" a run on the in-process simulator has no wire"
        )


def export_can(args, fmt: str) -> int:
    """A CAN run's traffic (/wire) in a format python-can and can-utils read."""
    out = Path(args.out)
    paths = logs_of(args.logs, args.json).paths
    check_writable(out, args.force)
    bad: dict[str, str] = {}
    problems: dict[str, str] = {}
    try:
        frames = write_can_log(
            wire_records(paths, args.strict, bad, problems), out, fmt, overwrite=args.force
        )
    except LogError as exc:
        raise UsageError(str(exc)) from None
    except MALFORMED as exc:
        raise UsageError(malformed(", ".join(args.logs), exc)) from None
    if args.json:
        print(
            json.dumps(
                {
                    "out": str(out),
                    "format": fmt,
                    "frames": frames,
                    "logs": [str(p) for p in paths],
                    "log_problems": problems,
                    "bad_logs": bad,
                }
            )
        )
    else:
        print(f"exported {frames} CAN frames from {len(paths) - len(bad)} logs as {fmt}: {out}")
        for path, problem in problems.items():
            print(f"  {path}: note: {problem}; what could be read was used")
        for why in bad.values():
            print(f"  NOT USED: {why}")
    return 1 if bad else 0


def strict_option(p) -> None:
    p.add_argument(
        "--strict",
        action="store_true",
        help="refuse (exit status 2) a log that cannot be read, instead of naming it,"
        " using the others and exiting with status 1",
    )


def register(sub) -> None:
    """The `hil retrain` and `hil export` subcommands: options, help and run function."""
    p = sub.add_parser(
        "retrain",
        help="offline Q-learning from the transitions in MCAP logs",
        description="Rebuild state, action, reward and next state from the frames"
        " and commands of one or more logs, and sweep eq (22) over them K times."
        " Logged duties map to the learner's nearest action.",
    )
    p.add_argument(
        "logs",
        nargs="+",
        metavar="LOG.mcap|FOLDER",
        help="logs whose transitions the agent learns from, in order, or folders of"
        " them (their .mcap files, in name order)",
    )
    p.add_argument(
        "--controller",
        required=True,
        choices=tuple(LEARNERS),
        help="the learner whose action set and update are used",
    )
    p.add_argument(
        "--sweeps",
        type=count(MAX_SWEEPS),
        default=50,
        help=f"passes over the data (default: 50, at most {MAX_SWEEPS:,})",
    )
    p.add_argument("--out", required=True, metavar="FILE.npz", help="the agent file to write")
    p.add_argument("--force", action="store_true", help="overwrite --out")
    p.add_argument(
        "--buckets",
        type=count(MAX_BUCKETS),
        default=11,
        help=f"error buckets (default: 11, at most {MAX_BUCKETS})",
    )
    p.add_argument("--previous", action="store_true", help="add the previous frame's bucket")
    p.add_argument("--json", action="store_true", help="print JSON")
    strict_option(p)
    p.epilog = (
        "example:\n  hil retrain runs/a.mcap runs/b.mcap --controller sa-mimo --out offline.npz"
    )
    p.set_defaults(run=retrain_command)

    p = sub.add_parser(
        "export",
        help="MCAP logs as an offline-RL dataset (.npz, Minari) or a CAN log (ASC, BLF, candump)",
        description="Write the transitions of the logs as flat arrays in an .npz"
        " (observations, actions, rewards, terminations, truncations,"
        " next_observations, with an episode index) or as a Minari dataset; or"
        " the CAN frames of a can: run's logs in a format python-can's can.player"
        " and can-utils read. Logs are read one by one, episode by episode"
        " (docs/logs.md).",
    )
    p.add_argument(
        "logs",
        nargs="+",
        metavar="LOG.mcap|FOLDER",
        help="logs to turn into a dataset, or folders of them (their .mcap files, in name order)",
    )
    p.add_argument(
        "--out",
        required=True,
        metavar="FILE|DATASET_ID",
        help="the file to write (.npz; .asc, .blf or .log for CAN), or with"
        " --format minari the dataset's id, e.g. hil/pd-eval-v0",
    )
    p.add_argument(
        "--format",
        choices=EXPORT_FORMATS,
        default=None,
        help="npz: hil's arrays (docs/logs.md); minari: a Minari dataset"
        " (docs/gym.md); asc, blf, candump: CAN frames (default: by --out's"
        " suffix)",
    )
    p.add_argument(
        "--datasets-path",
        metavar="FOLDER",
        default=None,
        help="with --format minari: where the dataset goes (default: Minari's,"
        " $MINARI_DATASETS_PATH or ~/.minari/datasets)",
    )
    p.add_argument("--force", action="store_true", help="overwrite --out (not a Minari dataset)")
    p.add_argument("--json", action="store_true", help="print JSON")
    strict_option(p)
    p.epilog = (
        "examples:\n  hil export runs/ --out dataset.npz\n"
        "  hil export runs/a.mcap --format minari --out hil/pd-eval-v0\n"
        "  hil export runs/can.mcap --out can.asc"
    )
    p.set_defaults(run=export_command)
