"""What `hil train` writes when its training ends, however it ends: the
agents first, then their curves, the best episodes' frames in the log, the
figures and the log's close, in that order of worth. A line says so as it
starts; a Ctrl-C or SIGTERM from then on is said (what is written, what is
being written) and the writing goes on (hil.interrupts), so a signal can no
longer leave a training without its agent."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from hil import interrupts, plots
from hil.learning.agent_file import save_agent
from hil.learning.curves import write_curve
from hil.learning.trainer import BatchTrainer
from hil.options.log import close_log
from hil.train import run as training_run


@dataclass
class Saved:
    rows: list[dict]  # per agent: its files, seed and summary
    interrupted: bool  # a signal came while they were written


def size_text(size_bytes: int) -> str:
    """39 MB, 4.2 MB, 44 kB: a log's size in a sentence."""
    if size_bytes >= 10e6:
        return f"{size_bytes / 1e6:.0f} MB"
    if size_bytes >= 1e6:
        return f"{size_bytes / 1e6:.1f} MB"
    return f"{max(size_bytes, 1e3) / 1e3:.0f} kB"


def _log_size(recorder) -> str:
    """What the file holds now: its last chunk (up to 1 MiB) is still to come."""
    try:
        return f"{size_text(recorder.size)} so far"
    except OSError:  # not made yet by the recorder process
        return "not begun"


def _parts(agents: int, figure: bool, recorder) -> list[str]:
    many = agents > 1
    parts = [f"the {agents} agents" if many else "the agent", "the curves" if many else "the curve"]
    if figure:
        parts.append("the figures")
    if recorder is not None and recorder.path is not None:  # not the live view alone
        parts.append(f"the log ({_log_size(recorder)})")
    return parts


def listed(parts: list[str]) -> str:
    """'a', 'a and b', 'a, b and c'."""
    return parts[0] if len(parts) == 1 else f"{', '.join(parts[:-1])} and {parts[-1]}"


def save_training(
    trainer: BatchTrainer,
    outcome: training_run.Outcome,
    recorder,
    paths: list[Path],
    meta: dict,
    title: Callable[[int], str],
    figure: bool,
    say: Callable[[str], None],
) -> Saved:
    """Write agent i to paths[i] and its curve beside it (.csv; .png and .svg
    when `figure`, titled title(i)), log the best episodes and close the log,
    saying first what is written (`say`: one line)."""
    parts = _parts(len(paths), figure, recorder)
    steps = list(parts)
    if recorder is not None:  # the best episodes go into the log before it closes
        steps.insert(-1, "the best episodes' frames")

    def describe(now: str) -> str:
        at = steps.index(now) if now in steps else 0
        done, rest = steps[:at], steps[at + 1 :]
        text = f"written: {listed(done)}; " if done else ""
        text += f"writing {steps[at]}" + (f", then {listed(rest)}" if rest else "")
        return text + "; stopping once they are written"

    labels = (trainer.track.direction_label(False), trainer.track.direction_label(True))
    rows = []
    with interrupts.saving(describe) as progress:
        # said once a signal can no longer stop it
        head = "interrupted; " if outcome.interrupted else "training done; "
        say(f"{head}saving {listed(parts)}…")
        progress.step(steps[0])
        for i, path in enumerate(paths):
            save_agent(trainer.agent(i, meta), path)
        progress.step(steps[1])
        for i, path in enumerate(paths):
            log = trainer.curve(i)
            csv_path = path.with_suffix(".csv")
            write_curve(log, csv_path, labels)
            rows.append(
                {
                    "file": str(path),
                    "curve": str(csv_path),
                    "seed": trainer.seeds[i],
                    "log": log,
                    **log.summary(),
                }
            )
        if recorder is not None:
            progress.step("the best episodes' frames")
            training_run.log_best(trainer, outcome, say)
        if figure:
            progress.step("the figures")
            for i, row in enumerate(rows):
                log = row["log"]
                if len(log):
                    row["figures"] = [
                        str(f)
                        for f in plots.save(plots.learning_curve(log.score, title(i)), paths[i])
                    ]
        if recorder is not None:
            progress.step(steps[-1])
            for path in paths:
                recorder.attach(path.name, path.read_bytes())
            close_log(recorder)
    for row in rows:
        del row["log"]
    return Saved(rows, progress.interrupted)
