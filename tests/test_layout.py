"""The rooms of docs/architecture.md import only what its table allows, and the
table itself points one way: a room may import only rooms in rows below its
own. The table is read from the doc, so the doc and this test cannot drift.

A room is written as a folder (`hil/eval/`: every file under it), a folder's
own files (`hil/*.py`: the ground floor, not its sub-folders) or one file
(`hil/cli.py`); a file belongs to the most particular room that names it."""

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "architecture.md"
OURS = ("devices", "hil", "logs", "tui")
EVERY_ROOM_BELOW = "every room below"


def read_table(text: str) -> list[tuple[list[str], list[str] | None]]:
    """The rooms table under "## The rooms": each row's rooms and what they may
    import (None: every room below)."""
    section = text.split("\n## The rooms\n", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if not line.startswith("|") or len(cells) != 3 or cells[0] in ("room", "---"):
            continue
        rooms = re.findall(r"`([^`]+)`", cells[0])
        allowed = None if EVERY_ROOM_BELOW in cells[2] else re.findall(r"`([^`]+)`", cells[2])
        rows.append((rooms, allowed))
    return rows


def covers(room: str, path: str) -> bool:
    """Whether the file `path` (relative, with '/') is in `room`."""
    if room.endswith("/*.py"):
        return path.rpartition("/")[0] == room[: -len("/*.py")]
    if room.endswith("/"):
        return path.startswith(room)
    return path == room


def particularity(room: str) -> tuple[int, int]:
    # one file, then a folder's own files, then a folder; deeper first
    kind = 2 if room.endswith(".py") and "*" not in room else 1 if "*" in room else 0
    return kind, room.count("/")


ROWS = read_table(DOC.read_text())
ROOMS = [room for rooms, _ in ROWS for room in rooms]


def row_of(path: str) -> int:
    found = [
        (particularity(r), i) for i, (rooms, _) in enumerate(ROWS) for r in rooms if covers(r, path)
    ]
    assert found, f"{path} is in no room of docs/architecture.md's table"
    return max(found)[1]


def module_file(module: str, root: Path = ROOT) -> str | None:
    """The file of ours a dotted module name is, or None (a name inside a module)."""
    base = root.joinpath(*module.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate.relative_to(root).as_posix()
    return None


def imported_files(source: str, name: str, root: Path = ROOT) -> set[str]:
    """Every file of ours the source imports, at any depth (TYPE_CHECKING and
    function-level imports included: an arrow is an arrow)."""
    found = set()
    for node in ast.walk(ast.parse(source, name)):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        for module in names:
            if module.split(".")[0] not in OURS:
                continue
            # `from hil.eval import tries` imports a module; `from hil.judge import Judge`, a name
            target = module_file(module, root) or module_file(module.rpartition(".")[0], root)
            assert target, f"{name}: {module} is no file of ours"
            found.add(target)
    return found


def violations(path: str, source: str) -> list[str]:
    """The imports of `path` that its row does not allow."""
    own = row_of(path)
    _, allowed = ROWS[own]
    wrong = []
    for target in sorted(imported_files(source, path)):
        row = row_of(target)
        if row == own:
            continue
        if allowed is None:
            ok = row > own
        else:
            ok = any(covers(room, target) for room in allowed) and row > own
        if not ok:
            wrong.append(target)
    return wrong


MODULES = sorted(p.relative_to(ROOT).as_posix() for top in OURS for p in (ROOT / top).rglob("*.py"))


@pytest.mark.parametrize("path", MODULES)
def test_a_module_imports_only_the_rooms_its_row_allows(path):
    wrong = violations(path, (ROOT / path).read_text())
    assert not wrong, f"{path} (room {ROWS[row_of(path)][0]}) imports {wrong}"


def test_a_room_may_import_only_rooms_below_it():
    for i, (rooms, allowed) in enumerate(ROWS):
        for entry in allowed or []:
            named = [j for j, (others, _) in enumerate(ROWS) for o in others if o == entry]
            inside = [
                j for j, (others, _) in enumerate(ROWS) for o in others if o.startswith(entry)
            ]
            assert named or inside, f"{rooms} may import {entry}, which is no room of the table"
            assert all(j > i for j in named + inside), (
                f"{rooms} may import {entry}, a room above it"
            )


def test_every_room_named_exists_and_every_package_is_a_room():
    for room in ROOMS:
        folder = room[: -len("*.py")] if room.endswith("*.py") else room
        assert (ROOT / folder).exists(), f"the table names {room}, which is not in the tree"
    # a new folder of code is a new room: it needs a row of its own, rules and all
    for top in OURS:
        for init in (ROOT / top).rglob("__init__.py"):
            folder = init.parent.relative_to(ROOT).as_posix()
            inside = any(r.endswith("/") and (folder + "/").startswith(r) for r in ROOMS)
            assert inside or f"{folder}/*.py" in ROOMS, f"{folder}/ is in no room of the table"


def test_the_check_fails_on_an_upward_arrow():
    # the learning core importing the log-replay machinery, the knot of issue 30
    assert violations("hil/learning/trainer.py", "from hil.offline.transitions import LogEpisodes")
    # the ground floor importing a controller
    assert violations("hil/judge.py", "from hil.controllers.base import Controller")
    # a room below the command line importing a command
    assert violations("hil/eval/tries.py", "from hil.commands import evaluate")
    assert not violations("hil/eval/tries.py", "from hil.judge import Judge")


def test_no_arrow_of_hil_runs_back_up():
    rooms, floors, arrows, back_up = hil_rooms(ROOT)
    assert back_up == 0 and floors <= rooms and arrows >= rooms - 1


def hil_rooms(root: Path) -> tuple[int, int, int, int]:
    """(rooms, floors, arrows, arrows back up) of `hil/` under `root`, a
    sub-folder counted as one room and the package's face (`hil/__init__.py`)
    as none. A floor is the longest chain of imports below a room, plus one;
    an arrow back up is one that closes a loop of rooms (found depth first, in
    the rooms' sorted order). `python tests/test_layout.py [ROOT]` prints them,
    for any checkout."""
    bench = root / "hil"
    files = [p for p in bench.rglob("*.py") if p != bench / "__init__.py"]

    def room(path: Path) -> str:
        rel = path.relative_to(bench)
        return rel.parts[0] if len(rel.parts) > 1 else rel.stem

    arrows = set()
    for path in files:
        for target in imported_files(path.read_text(), str(path), root):
            parts = Path(target).parts
            if parts[0] == "hil" and target != "hil/__init__.py":
                to = parts[1] if len(parts) > 2 else Path(parts[1]).stem
                if to != room(path):
                    arrows.add((room(path), to))
    rooms = sorted({room(p) for p in files})
    floors: dict[str, int] = {}
    on_stack: set[str] = set()
    back_up = set()

    def floor(r: str) -> int:
        if r not in floors:
            on_stack.add(r)
            below = []
            for s, t in sorted(arrows):
                if s != r:
                    continue
                if t in on_stack:
                    back_up.add((s, t))
                else:
                    below.append(floor(t))
            on_stack.discard(r)
            floors[r] = 1 + max(below, default=0)
        return floors[r]

    return len(rooms), max(floor(r) for r in rooms), len(arrows), len(back_up)


if __name__ == "__main__":
    import sys

    counts = hil_rooms(Path(sys.argv[1]).resolve() if sys.argv[1:] else ROOT)
    print("hil/: {} rooms, {} floors, {} arrows, {} back up".format(*counts))
