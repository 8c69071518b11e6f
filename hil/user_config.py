"""The user's config file: the defaults a lab sets once (the device, the
robot, the track, the log folder, the judge), in TOML, overridden by the
command line.

    device = "serial:/dev/ttyUSB0"     # every command that takes --device
    robot = "lab-robot.toml"           # relative paths: from this file's folder
    [eval]
    judge = "markers"                  # only hil eval

Top-level keys apply to every command that has the option; a table named
after a command applies to it alone and wins. The file is found at
$HIL_CONFIG, else the platform's config folder (config_path). Each value is
checked by the option's own declaration (its type and choices), so the file
is refused exactly where the command line would refuse the value, with one
line naming the file, the key and what was expected (docs/config.md).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

from devices.world.config import ConfigError, printable, quoted, read_toml
from devices.world.profiles import builtin_profile_names
from devices.world.tracks import builtin_names

ENV = "HIL_CONFIG"
# the options a config file may set, as the command line spells them (less "--")
KEYS = ("device", "robot", "track", "log-dir", "judge")
# keys whose value may be a file or folder: read relative to the config file's folder
_PATHS = {
    "robot": ("robot profile", builtin_profile_names),
    "track": ("track", builtin_names),
    "log-dir": ("folder", lambda: []),
}
# where a top-level key would change what a command is rather than set a lab's
# default; a table named after the command still sets it
NOT_FROM_TOP_LEVEL = {
    ("train", "device"): "hil train trains on the batched simulator unless told to drive a robot",
    ("reproduce", "robot"): "hil reproduce reproduces the paper's equations (robot paper)",
}


def config_path(env: dict[str, str] | None = None, platform: str = sys.platform) -> Path:
    """$HIL_CONFIG, else the platform's user config folder + hil/config.toml:
    $XDG_CONFIG_HOME or ~/.config (Linux and the rest), %APPDATA% (Windows),
    ~/Library/Application Support (macOS)."""
    env = os.environ if env is None else env
    if env.get(ENV):
        return Path(env[ENV]).expanduser()
    if platform == "win32" and env.get("APPDATA"):
        base = Path(env["APPDATA"])
    elif platform == "darwin":
        base = Path.home() / "Library" / "Application Support"
    else:
        xdg = env.get("XDG_CONFIG_HOME", "")
        # the XDG spec: a relative XDG_CONFIG_HOME is invalid and ignored
        base = Path(xdg) if xdg and Path(xdg).is_absolute() else Path.home() / ".config"
    return base / "hil" / "config.toml"


def shown(path: Path) -> str:
    """`path` with the home folder as ~, as --help shows it."""
    try:
        return "~/" + Path(path).relative_to(Path.home()).as_posix()
    except ValueError:
        return str(path)


@dataclass
class Config:
    path: Path | None  # None: no file
    top: dict[str, str] = field(default_factory=dict)
    tables: dict[str, dict[str, str]] = field(default_factory=dict)

    def where(self, table: str | None, key: str) -> str:
        key = printable(key)
        return f"{self.path}: " + (f"[{printable(table)}] {key}" if table else key)


def load(env: dict[str, str] | None = None) -> Config:
    """The config file, checked for its shape (known keys, strings) and its
    paths made absolute; an absent default file is no config, an absent
    $HIL_CONFIG file an error."""
    env = os.environ if env is None else env
    path = config_path(env)
    if not path.exists() and not env.get(ENV):
        return Config(None)
    doc = read_toml(path, "hil config")
    config = Config(path)
    for key, value in doc.items():
        if isinstance(value, dict):
            config.tables[key] = {k: _value(config, key, k, v) for k, v in value.items()}
        else:
            config.top[key] = _value(config, None, key, value)
    return config


def _value(config: Config, table: str | None, key: str, value) -> str:
    if key not in KEYS:
        raise ConfigError(
            f"{config.where(table, key)}: unknown key, expected one of {', '.join(KEYS)}"
        )
    if not isinstance(value, str) or not value:
        raise ConfigError(
            f"{config.where(table, key)}: expected a non-empty string, got {quoted(value)}"
        )
    if key not in _PATHS:
        return value
    what, builtins = _PATHS[key]
    if value in builtins():
        return value
    path = Path(value).expanduser()
    path = path if path.is_absolute() else config.path.parent / path
    try:
        found = key == "log-dir" or path.is_file()
    except OSError as exc:  # a name too long for the OS, a loop of links
        raise ConfigError(
            f"{config.where(table, key)}: {printable(value)}: {exc.strerror or exc}"
        ) from None
    if not found:
        raise ConfigError(
            f"{config.where(table, key)}: expected a built-in {what}"
            f" ({', '.join(builtins())}) or a {what} file, got"
            f" '{printable(value)}' (no file {printable(str(path), 400)})"
        )
    return str(path)


def apply(commands: dict[str, argparse.ArgumentParser], config: Config) -> None:
    """Set each command's defaults from `config`, each value checked by the
    option's own type and choices, and say in --help where it came from."""
    if config.path is None:
        return
    for table in config.tables:
        if table not in commands:
            raise ConfigError(
                f"{config.path}: [{table}]: unknown table, expected a command"
                f" ({', '.join(commands)})"
            )
    for name, parser in commands.items():
        table = config.tables.get(name, {})
        options = {
            a.option_strings[0][2:]: a
            for a in parser._actions
            if a.option_strings and a.option_strings[0][2:] in KEYS
        }
        for key in table:
            if key not in options:
                raise ConfigError(f"{config.where(name, key)}: hil {name} has no --{key}")
        for key, action in options.items():
            if key in table:
                _set(action, config, name, key, table[key])
            elif (
                key in config.top and (name, key) not in NOT_FROM_TOP_LEVEL and not action.required
            ):
                _set(action, config, None, key, config.top[key])


def _set(action: argparse.Action, config: Config, table: str | None, key: str, value: str) -> None:
    if action.required:
        raise ConfigError(
            f"{config.where(table, key)}: hil {table}'s --{key} is required on the"
            f" command line, a config file cannot set it"
        )
    try:
        checked = action.type(value) if action.type is not None else value
    except argparse.ArgumentTypeError as exc:  # its words quote the value: kept short
        raise ConfigError(f"{config.where(table, key)}: {printable(str(exc), 400)}") from None
    if action.choices is not None and checked not in action.choices:
        raise ConfigError(
            f"{config.where(table, key)}: expected one of"
            f" {', '.join(map(str, action.choices))}, got '{printable(value)}'"
        )
    action.default = checked
    note = f"{value}, from {shown(config.path)}".replace("%", "%%")
    help_text = action.help or ""
    # the declarations say "(default: X" or "Default: X" up to a ';' or ')': the
    # value and its source replace X; a help that names no default gets one
    for pattern, head in ((r"\(default: [^;)]*", "(default: "), (r"Default: [^;)]*", "Default: ")):
        help_text, found = re.subn(pattern, lambda _, head=head: head + note, help_text, count=1)
        if found:
            break
    else:
        help_text += f" (default: {note})"
    action.help = help_text
