"""Where numba keeps the compiled kernels: one folder per state of our source.

numba checks a cached function against the time stamp of its own file only. A
kernel that has a function of another file compiled into it (the trainer's
kernel calls the physics and the rules) is not recompiled when that other
file changes, so stale code would run; and an index written by older code can
fail to load at all (an AttributeError from pickle, not a cache miss). So the
cache goes in a folder named by the source of all our packages (each .py
file's path, size and modification time, with numba's and Python's
versions): any change starts a fresh folder, and the last few are kept.
A NUMBA_CACHE_DIR set by the user is left alone.

The folders of all checkouts and installs share one home (~/.cache/hil/numba),
so each folder's name starts with a hash of where its source is
(`location_key`): a checkout prunes its own folders only, keeping its newest
KEEP, and never evicts another's kernels; a folder of another location (or of
an older naming) goes only once unused for STALE_S, a checkout since deleted."""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
import time
from pathlib import Path

PACKAGES = ("devices", "hil", "logs", "tui")
KEEP = 4  # folders of this location's earlier sources kept (branches switched)
STALE_S = 30 * 24 * 3600  # another location's folder unused this long is removed


def source_key(root: Path, packages: tuple[str, ...] = PACKAGES) -> str:
    """A short hash of every .py file of `packages` under `root`."""
    digest = hashlib.sha256(f"{sys.version_info[:3]}".encode())
    try:
        import importlib.metadata as md

        digest.update(md.version("numba").encode())
    except Exception:  # numba's version unknown: the source still keys it
        pass
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            st = path.stat()
            digest.update(f"{path.relative_to(root)}:{st.st_size}:{st.st_mtime_ns};".encode())
    return digest.hexdigest()[:16]


def location_key(root: Path) -> str:
    """A short hash of where the source is (its folder, resolved)."""
    return hashlib.sha256(str(root.resolve()).encode()).hexdigest()[:8]


def folder_name(root: Path) -> str:
    return f"{location_key(root)}-{source_key(root)}"


def cache_home() -> Path:
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "hil" / "numba"


def configure(root: Path | None = None, home: Path | None = None) -> Path | None:
    """Point numba at this source's folder (made if need be, older ones
    pruned); the folder, or None when the user chose one or none can be made."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    root = root or Path(__file__).resolve().parents[1]
    home = home or cache_home()
    folder = home / folder_name(root)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        os.utime(folder)  # the newest in use, for pruning
    except OSError:
        return None  # numba's own default (beside the source)
    prune(home, folder)
    os.environ["NUMBA_CACHE_DIR"] = str(folder)
    numba = sys.modules.get("numba")
    if numba is not None:  # imported already: tell its config too
        numba.config.CACHE_DIR = str(folder)
    return folder


def prune(home: Path, current: Path, now: float | None = None) -> None:
    """Of `current`'s location, all but the newest KEEP folders besides
    `current`; of other locations, the folders unused for STALE_S."""
    now = time.time() if now is None else now
    mine = current.name.partition("-")[0] + "-"
    try:
        others = sorted(
            ((p.stat().st_mtime, p) for p in home.iterdir() if p.is_dir() and p != current),
            reverse=True,
        )
    except OSError:
        return
    own = [p for _, p in others if p.name.startswith(mine)]
    stale = [p for t, p in others if not p.name.startswith(mine) and now - t > STALE_S]
    for old in own[KEEP:] + stale:
        shutil.rmtree(old, ignore_errors=True)
