import asyncio

import pytest
from textual.widgets import DataTable, Static

from devices.world.tracks import resolve_track
from tui.app import BenchApp
from tui.referee_dialog import SegmentsDialog


async def wait_for(pilot, condition, seconds=60.0):
    """Let the app run until condition() holds (or `seconds` pass)."""
    for _ in range(int(seconds / 0.1)):
        if condition():
            return True
        await pilot.pause(0.1)
    return condition()


def test_evaluate_five_tries_from_the_keyboard(profile):
    app = BenchApp(
        profile, resolve_track("paper-train"), "pd", "sim", seed=0, tries=5, speed=float("inf")
    )

    async def session():
        async with app.run_test(size=(100, 30)) as pilot:
            await pilot.press("e")
            assert await wait_for(pilot, lambda: app.state == "done")
            await pilot.pause(0.2)
            table = app.query_one("#results", DataTable)
            assert table.row_count == 5
            rows = [table.get_row_at(i) for i in range(5)]
            assert all(r[5] == "complete" and r[2] == "8" for r in rows)
            best = max(r.score for r in app.results)
            assert f"best score {best:.2f}" in app.message and "★" in app.message
            track_text = str(app.query_one("#track", Static).render())
            assert any(ch in track_text for ch in "↑↖←↙↓↘→↗")  # the robot is drawn

    asyncio.run(session())


def test_stop_ends_the_run_and_leaves_the_app_usable(profile):
    app = BenchApp(profile, resolve_track("paper-complex"), "pd", "sim", tries=5, speed=1.0)

    async def session():
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.press("e")
            assert await wait_for(pilot, lambda: app.latest.t > 0.5)
            await pilot.press("space")
            assert await wait_for(pilot, lambda: app.state == "stopped")
            assert "EMERGENCY STOP" in app.message
            await pilot.press("e")  # and it runs again
            assert await wait_for(pilot, lambda: app.state == "running" or app.state == "done")
            await pilot.press("s")
            assert await wait_for(pilot, lambda: app.state in ("stopped", "done"))

    asyncio.run(session())


def test_a_failing_device_shows_a_message(profile):
    app = BenchApp(profile, resolve_track("paper-train"), "pd", "serial:/dev/ttyNOPE7", tries=1)

    async def session():
        async with app.run_test() as pilot:
            await pilot.press("e")
            assert await wait_for(pilot, lambda: app.state == "error")
            assert "cannot open the port" in app.message

    asyncio.run(session())


def test_train_then_evaluate_the_trained_agent(profile):
    app = BenchApp(
        profile,
        resolve_track("paper-train"),
        "pd",
        "sim",
        tries=2,
        speed=float("inf"),
        learner="sa-miso",
        episodes=300,
    )

    async def session():
        async with app.run_test(size=(100, 34)) as pilot:
            await pilot.press("t")
            assert await wait_for(pilot, lambda: app.state == "trained", 120)
            await pilot.pause(0.3)
            assert len(app.curve) == 300 and app.train_progress.episodes_done == 300
            assert "300/300 episodes" in str(app.query_one("#training", Static).render())
            await pilot.press("e")
            assert await wait_for(pilot, lambda: app.state == "done")
            assert [r.end for r in app.results] == ["complete", "complete"]

    asyncio.run(session())


def test_replay_a_log_with_pause_step_seek_and_speed(profile, tmp_path, capsys):
    from hil.cli import main
    from tui.app import ReplayApp
    from tui.playback import Timeline

    path = tmp_path / "run.mcap"
    assert (
        main(["eval", "--track", "paper-train", "--tries", "2", "--log", str(path), "--json"]) == 0
    )
    capsys.readouterr()
    app = ReplayApp(profile, resolve_track("paper-train"), Timeline(path))

    async def session():
        async with app.run_test(size=(100, 30)) as pilot:
            await pilot.pause(0.3)
            assert app.query_one("#results", DataTable).row_count == 2
            await pilot.press("p")  # pause
            at = app.player.position
            await pilot.press("full_stop")
            assert app.player.position == at + 1 and app.player.paused
            await pilot.press("right_square_bracket")  # +5 s = 500 frames
            assert app.player.position == at + 501
            await pilot.press("left_square_bracket")
            assert app.player.position == at + 1
            await pilot.press("plus")
            assert app.player.speed == 2.0
            await pilot.press("p")  # resume: it moves on
            await pilot.pause(0.5)
            assert app.player.position > at + 1
            assert app.latest.frame is not None and "frame" in app.message

    asyncio.run(session())


def test_the_operator_judge_asks_after_each_try_in_a_dialog(profile):
    app = BenchApp(
        profile,
        resolve_track("paper-train"),
        "pd",
        "sim",
        seed=0,
        tries=2,
        speed=float("inf"),
        judge="operator",
    )

    async def session():
        async with app.run_test(size=(100, 30)) as pilot:
            await pilot.press("e")
            assert await wait_for(pilot, lambda: isinstance(app.screen, SegmentsDialog))
            await pilot.press("9", "enter")  # paper-train has 8: refused
            await pilot.pause(0.1)
            assert isinstance(app.screen, SegmentsDialog)
            assert "'9' is not a count" in str(app.screen.query_one("#problem").render())
            await pilot.press("backspace", "5", "enter")
            assert await wait_for(
                pilot, lambda: isinstance(app.screen, SegmentsDialog) and app.screen.k == 2
            )
            await pilot.press("enter")  # the markers' count
            assert await wait_for(pilot, lambda: app.state == "done")
            first, second = app.results
            assert (first.judge, first.segments) == ("operator", 5)
            assert first.score == pytest.approx(10 * 5 - first.time_s / 5)
            assert second.segments == min(second.marker_segments, 8)

    asyncio.run(session())
