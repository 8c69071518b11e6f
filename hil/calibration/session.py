"""One calibration from start to file, for the command line and the TUI
alike: the checks on what it is given, the fit, the report and the profile."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from devices.world.config import ConfigError
from devices.world.tracks import Track
from hil.calibration.candidate import BaseProfile
from hil.calibration.fields import DEFAULT_FIT, FIELDS, Field, parse_fields
from hil.calibration.fit import Calibration, calibrate
from hil.calibration.logged import LoggedRuns, read_tries
from hil.calibration.profile_file import calibrated_text
from hil.errors import UsageError
from hil.files import atomic_write


@dataclass(frozen=True)
class Prepared:
    base: BaseProfile
    fields: tuple[Field, ...]
    runs: LoggedRuns
    logs: list[Path]


def prepare(
    robot: str, logs: list[Path], fit: str | None = None, track: Track | None = None
) -> Prepared:
    """Everything checked before the fit starts: the fields, the base
    profile has each, the logs' tries and their robot's sensors. UsageError
    or LogError (logs.reader) name what is wrong."""
    try:
        fields = parse_fields(fit) if fit else tuple(FIELDS[n] for n in DEFAULT_FIT)
        base = BaseProfile.load(robot)
        for f in fields:
            base.value(f)
    except ConfigError:
        raise  # the profile file's own message, as every loader's
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    runs = read_tries(list(logs), track)
    count = runs.geometry.lateral_m.size
    if count != base.profile.sensor_count:
        raise UsageError(
            f"the logs' robot has {count} sensors and the base profile"
            f" {base.profile.name} {base.profile.sensor_count}: give --robot the"
            f" profile the runs were logged with"
        )
    return Prepared(base, fields, runs, list(logs))


def fit_and_write(
    prepared: Prepared,
    out: Path,
    name: str | None = None,
    replicas: int = 8,
    starts: int = 2,
    search: int = 32,
    seed: int = 1,
    progress: Callable[[int, float], None] | None = None,
) -> Calibration:
    """The fit, and the profile written to `out` (atomically: a stopped
    calibration leaves no half file)."""
    cal = calibrate(
        prepared.base,
        prepared.runs,
        prepared.fields,
        replicas=replicas,
        starts=starts,
        search=search,
        progress=progress,
        seed=seed,
    )
    with atomic_write(out, "w") as f:
        f.write(calibrated_text(prepared.base, cal, prepared.logs, name or out.stem))
    return cal


def report_text(cal: Calibration) -> str:
    """The report's table and its summary lines."""
    rows = [f"{'field':<24} {'base':>7} {'fitted':>8} {'95% interval':>19}  identified"]
    for f in cal.fields:
        interval = f"{f.low:.4g} to {f.high:.4g}" if f.identified else "-"
        rows.append(
            f"{f.field.name:<24} {f.base:>7.4g} {f.value:>8.4g} {interval:>19}  "
            + ("yes" if f.identified else "no: left at the base's value")
        )
    rows.append(
        f"residual RMS {cal.rms_base:.2f} -> {cal.rms_fit:.2f} (in the logs' own scatter);"
        f" median segment-time error {100 * cal.segment_error_base:.1f}% ->"
        f" {100 * cal.segment_error_fit:.1f}%; {cal.tries} tries, {cal.evaluations}"
        f" simulations"
    )
    if not cal.replicated:
        rows.append(
            "warning: no try repeats another (one controller, one direction), so the"
            " logs' scatter is a guess (two frames, 5 mrad) and the intervals with it"
        )
    return "\n".join(rows)
