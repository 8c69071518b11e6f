"""The TUI's calibration: P runs on the connected robot, then the Calibrate
tab fits the profile to their logs, shows the fit's progress and report."""

import asyncio
from pathlib import Path

import pytest
from test_calibration import _profile
from test_tui import wait_for
from textual.widgets import Input

from devices.world.profiles import load_profile, resolve_profile
from devices.world.tracks import resolve_track
from hil.errors import UsageError
from logs.recorder import Recorder
from tui.app import BenchApp
from tui.calibration_panel import CalibrationPanel, typed_logs


def test_the_calibrate_tab_fits_the_robot_to_the_sessions_p_runs(tmp_path):
    robot = _profile(
        tmp_path / "slow.toml", {"motors.max_rpm": 480.0}
    )  # the robot is slower than paper-real
    made = []

    def recorder(what):
        made.append(tmp_path / f"run{len(made) + 1}-{what}.mcap")
        return Recorder(made[-1])

    app = BenchApp(
        resolve_profile("paper-real"),
        resolve_track("paper-train"),
        "p",
        f"mock:blind?robot={robot}",
        tries=3,
        speed=float("inf"),
        recorder_factory=recorder,
        checkpoints=tmp_path / "runs",
    )

    async def session():
        async with app.run_test(size=(100, 34)) as pilot:
            panel = app.query_one(CalibrationPanel)
            await pilot.press("5")
            await pilot.pause(0.2)
            await pilot.click("#run-calibration")  # nothing recorded yet
            assert await wait_for(pilot, lambda: "no logs yet" in panel.status), panel.status
            await pilot.press("escape", "1", "e")
            assert await wait_for(pilot, lambda: app.state == "done", 120), (app.state, app.message)
            assert await wait_for(pilot, lambda: len(panel.logs) == 1)
            assert panel.logs[0] == made[0]
            await pilot.press("5")
            panel.query_one("#calibration-fit", Input).value = "motors.max_rpm"
            await pilot.click("#run-calibration")
            assert await wait_for(pilot, lambda: panel.running)
            assert await wait_for(pilot, lambda: not panel.running, 300)
            assert panel.status == "calibrated from 3 tries", panel.status
            assert "motors.max_rpm" in panel.report and "yes" in panel.report
            fitted = load_profile(panel.written)
            assert abs(fitted.max_rpm - 480.0) <= 0.25 * 480.0
            assert f"use it: hil tui --robot {panel.written}" in panel.report

    asyncio.run(session())


def test_typed_logs_are_paths_or_globs(tmp_path):
    (tmp_path / "a.mcap").write_bytes(b"")
    (tmp_path / "b.mcap").write_bytes(b"")
    assert typed_logs(f"{tmp_path}/*.mcap x.mcap") == [
        tmp_path / "a.mcap",
        tmp_path / "b.mcap",
        Path("x.mcap"),
    ]
    with pytest.raises(UsageError, match=r"nothing\*\.mcap: no log matches"):
        typed_logs(f"{tmp_path}/nothing*.mcap")
