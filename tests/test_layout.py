"""The rooms of docs/architecture.md import only what the table there allows:
the dependencies point one way."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# room -> the rooms of ours it may import (besides itself)
MAY_IMPORT = {
    "devices": set(),  # the package's face
    "devices.device": set(),
    "devices.protocol": {"devices.device"},
    "devices.world": {"devices.device"},
    "devices.robots": {"devices.device", "devices.protocol", "devices.world"},
    "devices.transports": {"devices.device", "devices.protocol", "devices.world", "devices.robots"},
    "logs": set(),
    "hil": {"devices", "logs"},
    "tui": {"devices", "hil", "logs"},
    # the command line is the top floor: `hil tui` opens the UI
    "hil.commands": {"devices", "hil", "logs", "tui"},
    "hil.cli": {"devices", "hil", "logs", "tui"},
}
OURS = ("devices", "hil", "logs", "tui")


def room_of(module: str) -> str:
    return max((r for r in MAY_IMPORT if module == r or module.startswith(r + ".")), key=len)


def imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
    return {m for m in found if m.split(".")[0] in OURS}


MODULES = sorted(p for top in OURS for p in (ROOT / top).rglob("*.py"))


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(ROOT)))
def test_a_module_imports_only_the_rooms_below_its_own(path):
    parts = path.relative_to(ROOT).with_suffix("").parts
    module = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
    room = room_of(module)
    allowed = MAY_IMPORT[room] | {room}
    wrong = [m for m in imports(path) if not any(m == a or m.startswith(a + ".") for a in allowed)]
    assert not wrong, f"{module} (room {room}) imports {wrong}"
