"""Validated reading of TOML configuration files.

Every error names the file, the field and what was expected, so that a user
can fix a robot profile or a track without reading our source.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any


class ConfigError(ValueError):
    """A configuration file (robot profile, track) is missing or malformed."""


# the largest TOML file read: the biggest track we know is a few KiB
MAX_TOML_BYTES = 16 << 20


def builtin_file(folder: str, spec: str, what: str) -> Path:
    """`spec` as a built-in name from devices/FOLDER/*.toml, or as a path."""
    names = builtin_names(folder)
    if spec in names:
        return Path(str(resources.files("devices") / folder / f"{spec}.toml"))
    path = Path(spec)
    try:
        exists = path.exists()
    except OSError:  # a name too long for the OS: read_toml says so
        exists = True
    if path.suffix == ".toml" or exists or "/" in spec:
        return path
    raise ConfigError(
        f"unknown {what} '{printable(spec)}': expected a built-in name"
        f" ({', '.join(names)}) or a path to a .toml {what} file"
    )


def builtin_names(folder: str) -> list[str]:
    found = resources.files("devices") / folder
    return sorted(p.name[:-5] for p in found.iterdir() if p.name.endswith(".toml"))


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """Parse a TOML file, turning every failure into a ConfigError naming it."""
    shown = printable(str(path), 400)  # as the messages name it (a name from input data)
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_TOML_BYTES + 1)  # /dev/zero, a 5 GB file: never whole
        if len(data) > MAX_TOML_BYTES:
            raise ConfigError(f"{shown}: larger than {MAX_TOML_BYTES >> 20} MiB; no {what} is")
        # editors on Windows save UTF-8 with a byte-order mark, which TOML forbids
        return tomllib.loads(data.removeprefix(b"\xef\xbb\xbf").decode("utf-8"))
    except ConfigError:  # the size's, above (a ValueError too)
        raise
    except FileNotFoundError:
        raise ConfigError(f"{shown}: no such {what} file") from None
    except IsADirectoryError:
        raise ConfigError(f"{shown}: is a directory, expected a {what} file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{shown}: not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{shown}: not a text file, expected a {what} in TOML") from None
    except RecursionError:  # tomllib recurses once per array or inline table
        raise ConfigError(
            f"{shown}: arrays or tables nested too deeply to read"
            f" (no {what} needs more than a few levels)"
        ) from None
    except OSError as exc:  # EACCES, EIO, ENAMETOOLONG, a FIFO that fails, ...
        raise ConfigError(f"{shown}: cannot read the {what} file: {exc.strerror or exc}") from None
    except ValueError:  # open()'s, for a NUL in the name (TOML's are above)
        raise ConfigError(f"{shown}: not a file name (it holds a NUL character)") from None


SHOWN_CHARS = 120  # of a bad value in a message: a field may hold megabytes


def printable(text: str, limit: int = SHOWN_CHARS) -> str:
    """A name from input data (a key, a track's name) as a message shows it:
    on one line, with a newline or a NUL escaped, cut to `limit` characters."""
    if not text.isprintable():
        text = text.encode("unicode_escape").decode("ascii")
    return text if len(text) <= limit else text[: limit - 3] + "..."


def quoted(value: Any) -> str:
    """`value` as an error message quotes it: repr (one line, escaped), cut short."""
    try:
        text = repr(value)
    except RecursionError:  # a list nested deeper than repr goes
        text = f"a {type(value).__name__} nested too deeply to show"
    return text if len(text) <= SHOWN_CHARS else text[: SHOWN_CHARS - 3] + "..."


class Section:
    """A table of a TOML document that hands out validated fields.

    Fields read are remembered so that `finish()` can reject unknown keys,
    which are nearly always typos ("lenght_m").
    """

    def __init__(self, source: str, table: Any, where: str = "") -> None:
        self.source = source
        self.where = where
        if not isinstance(table, dict):
            raise ConfigError(f"{source}: {where or 'document'}: expected a table")
        self.table = table
        self._seen: set[str] = set()

    def _name(self, key: str) -> str:
        key = printable(key)  # a key from the file: any string TOML can quote
        return f"{self.where}.{key}" if self.where else key

    def fail(self, key: str, expected: str, got: Any = None) -> ConfigError:
        tail = "" if got is None else f", got {quoted(got)}"
        return ConfigError(f"{self.source}: field '{self._name(key)}': expected {expected}{tail}")

    def _typo_hint(self, key: str) -> str:
        """A missing field is often a misspelt one: name the look-alike if any."""
        stray = [k for k in self.table if k not in self._seen]
        close = difflib.get_close_matches(key, stray, n=1)
        return f"; found '{printable(close[0])}' instead" if close else ""

    def has(self, key: str) -> bool:
        return key in self.table

    def number(
        self,
        key: str,
        default: float | None = None,
        *,
        low: float | None = None,
        high: float | None = None,
        low_open: bool = False,
    ) -> float:
        self._seen.add(key)
        if key not in self.table:
            if default is None:
                raise self.fail(key, f"a number (field is missing{self._typo_hint(key)})")
            return float(default)
        value = self.table[key]
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
        ):
            raise self.fail(key, "a finite number", value)
        bounds = _bounds_text(low, high, low_open)
        if low is not None and (value < low or (low_open and value == low)):
            raise self.fail(key, f"a number {bounds}", value)
        if high is not None and value > high:
            raise self.fail(key, f"a number {bounds}", value)
        return float(value)

    def integer(
        self,
        key: str,
        default: int | None = None,
        *,
        low: int | None = None,
        high: int | None = None,
    ) -> int:
        self._seen.add(key)
        if key not in self.table:
            if default is None:
                raise self.fail(key, f"an integer (field is missing{self._typo_hint(key)})")
            return default
        value = self.table[key]
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, "an integer", value)
        if (low is not None and value < low) or (high is not None and value > high):
            raise self.fail(key, f"an integer {_bounds_text(low, high, False)}", value)
        return value

    def string(self, key: str, default: str | None = None, *, choices: tuple[str, ...] = ()) -> str:
        self._seen.add(key)
        if key not in self.table:
            if default is None:
                raise self.fail(key, f"a string (field is missing{self._typo_hint(key)})")
            return default
        value = self.table[key]
        if not isinstance(value, str):
            raise self.fail(key, "a string", value)
        if choices and value not in choices:
            raise self.fail(key, "one of " + ", ".join(repr(c) for c in choices), value)
        return value

    def boolean(self, key: str, default: bool) -> bool:
        self._seen.add(key)
        value = self.table.get(key, default)
        if not isinstance(value, bool):
            raise self.fail(key, "true or false", value)
        return value

    def section(self, key: str, required: bool = False) -> Section:
        self._seen.add(key)
        if key not in self.table:
            if required:
                raise self.fail(key, "a table (it is missing)")
            return Section(self.source, {}, self._name(key))
        return Section(self.source, self.table[key], self._name(key))

    def tables(self, key: str) -> list[Section]:
        """An array of tables ([[key]] in TOML)."""
        self._seen.add(key)
        items = self.table.get(key)
        if not isinstance(items, list) or not items:
            raise self.fail(key, f"one or more [[{self._name(key)}]] tables")
        return [
            Section(self.source, item, f"{self._name(key)}[{i}]") for i, item in enumerate(items)
        ]

    def finish(self) -> None:
        unknown = sorted(set(self.table) - self._seen)
        if unknown:
            raise ConfigError(
                f"{self.source}: unknown field '{self._name(unknown[0])}'"
                f" (known here: {', '.join(sorted(self._seen)) or 'none'})"
            )


def _bounds_text(low: float | None, high: float | None, low_open: bool) -> str:
    parts = []
    if low is not None:
        parts.append(f"{'>' if low_open else '>='} {low:g}")
    if high is not None:
        parts.append(f"<= {high:g}")
    return " and ".join(parts)
