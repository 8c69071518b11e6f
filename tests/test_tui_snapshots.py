"""Snapshot tests of the terminal UI (pytest-textual-snapshot). After a
deliberate change to the screens, refresh them with
`pytest tests/test_tui_snapshots.py --snapshot-update` and review the SVGs."""

from devices.world.profiles import default_profile
from devices.world.tracks import resolve_track
from tui.app import BenchApp


def test_main_screen(snap_compare):
    app = BenchApp(default_profile(), resolve_track("paper-complex"), "pd", "sim")
    assert snap_compare(app, terminal_size=(100, 30))


def test_main_screen_at_80x24(snap_compare):
    app = BenchApp(default_profile(), resolve_track("paper-complex"), "pd", "sim")
    assert snap_compare(app, terminal_size=(80, 24))


def test_controller_tab_at_80x24(snap_compare):
    app = BenchApp(default_profile(), resolve_track("paper-complex"), "pd", "sim")
    assert snap_compare(app, terminal_size=(80, 24), press=["4"])


def test_main_screen_after_five_tries(snap_compare):
    app = BenchApp(
        default_profile(), resolve_track("paper-train"), "pd", "sim", tries=5, speed=float("inf")
    )

    async def run_five(pilot):
        await pilot.press("e")
        for _ in range(600):
            if app.state == "done":
                break
            await pilot.pause(0.1)
        await pilot.pause(0.3)

    assert snap_compare(app, terminal_size=(100, 30), run_before=run_five)


def test_replay_screen(snap_compare, tmp_path, capsys):
    from hil.cli import main
    from tui.app import ReplayApp
    from tui.playback import Timeline

    path = tmp_path / "run.mcap"
    assert (
        main(["eval", "--track", "paper-train", "--tries", "2", "--log", str(path), "--json"]) == 0
    )
    capsys.readouterr()
    app = ReplayApp(default_profile(), resolve_track("paper-train"), Timeline(path))

    async def hold_at_frame_250(pilot):
        app.player.paused = True
        app.player.position = 250
        await pilot.pause(0.3)

    assert snap_compare(app, terminal_size=(100, 30), run_before=hold_at_frame_250)
