import math
from pathlib import Path

import pytest

from devices.world.profiles import default_profile
from devices.world.tracks.geometry import Pose, Segment, Track


@pytest.fixture(scope="session")
def profile():
    return default_profile()


def straight_track(length: float = 2.0, closed: bool = False) -> Track:
    return Track("straight", "", (Segment("straight", length),), Pose(0.0, 0.0, 0.0), closed,
                 time_limit_s=20.0)


def oval_track() -> Track:
    """1 m straights joined by half circles of 0.4 m: a closed loop of 4 segments."""
    arc = Segment("arc", 0.4 * math.pi, 0.4, math.pi)
    return Track("oval", "", (Segment("straight", 1.0), arc, Segment("straight", 1.0), arc),
                 Pose(0.0, 0.0, 0.0), True, time_limit_s=30.0)


@pytest.fixture
def write(tmp_path: Path):
    def _write(name: str, text: str) -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path
    return _write


@pytest.fixture(autouse=True)
def _run_in_a_scratch_folder(tmp_path, monkeypatch):
    """Commands record logs into ./runs by default: keep them out of the repo.
    And read no user's config file (hil/config.py): the defaults are the
    built-in ones unless a test writes a config of its own."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("HIL_CONFIG", raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg-config"))


def eventually(condition, timeout_s: float = 30.0, every_s: float = 0.02) -> bool:
    """Poll until `condition()` is true. The deadline is generous on purpose: a
    test asserts on the state reached, never on how fast a loaded machine got there."""
    import time
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(every_s)
    return True
