"""The calibrated profile: the base profile's file, comments and all, with
the identified fields' values replaced and a header that says where they
came from (tomlkit keeps the file as a person wrote it)."""

from __future__ import annotations

from pathlib import Path

import tomlkit

from hil.calibration.candidate import BaseProfile
from hil.calibration.fit import Calibration


def _significant(value: float, digits: int = 4) -> float:
    return float(f"{value:.{digits}g}")


def calibrated_text(base: BaseProfile, cal: Calibration, logs: list[Path], name: str) -> str:
    doc = tomlkit.parse(base.path.read_text(encoding="utf-8"))
    doc["name"] = name
    doc["description"] = f"{base.profile.name} calibrated by hil calibrate from {len(logs)} log(s)"
    for f in cal.fields:
        if f.identified:
            if f.field.section not in doc:  # a field the base leaves at its default
                doc[f.field.section] = tomlkit.table()
            table = doc[f.field.section]
            table[f.field.key] = _significant(f.value)
            table[f.field.key].comment(
                f"calibrated: 95% {_significant(f.low)} to {_significant(f.high)} (base {f.base:g})"
            )
    kept = [f.field.name for f in cal.fields if not f.identified]
    header = [
        f"# Calibrated by hil calibrate from {base.profile.name} ({base.path.name}), {cal.tries} tries of:",
        *[f"#   {p}" for p in logs],
        f"# Residual RMS (in the logs' own scatter) {cal.rms_base:.2f} at the base, {cal.rms_fit:.2f}"
        f" fitted; median segment-time error {100 * cal.segment_error_base:.1f}% ->"
        f" {100 * cal.segment_error_fit:.1f}%.",
        f"# Fitted and identified: {', '.join(f.field.name for f in cal.fields if f.identified) or 'none'}.",
        f"# Left at the base's values (the logs do not pin them down): {', '.join(kept) or 'none'}.",
        "# docs/calibration.md explains the fit and the intervals.",
        "",
    ]
    return "\n".join(header) + tomlkit.dumps(doc)
