"""The main screen names the device selected and its state (issue 15):
tui.device_status alone, then on the screen with Textual's pilot as a person
chooses, connects, fails and loses a link."""

import asyncio
import os
import pty

from test_tui import wait_for  # tests/ is on sys.path under pytest
from test_tui_session import _text, _type
from textual.content import Content
from textual.widgets import Select

from devices.world.tracks import resolve_track
from tui.app import BenchApp
from tui.connection import CONNECTED, CONNECTING, DISCONNECTED, FAILED
from tui.device_status import device_status


def plain(line: str) -> str:
    """The line as shown, without its colour markup."""
    return Content.from_markup(line).plain


def test_each_state_names_the_device():
    assert (
        plain(device_status("sim", "", DISCONNECTED, None, None, None, ""))
        == "● sim — ready (in-process simulator)"
    )
    assert (
        plain(device_status("serial:/dev/ttyUSB0", "", DISCONNECTED, None, None, None, ""))
        == "● serial:/dev/ttyUSB0 — disconnected (c connects)"
    )
    assert (
        plain(
            device_status(
                None, "type the address: can:INTERFACE:CHANNEL", DISCONNECTED, None, None, None, ""
            )
        )
        == "● no device — type the address: can:INTERFACE:CHANNEL"
    )
    assert (
        plain(device_status("emulator", "", CONNECTING, "emulator", None, None, ""))
        == "● emulator — connecting…"
    )
    # what the connecting does, when it says (the first run's compile: hil.first_run)
    assert (
        plain(device_status("sim", "", CONNECTING, "sim", None, None, "compiling [x]"))
        == "● sim — connecting… compiling [x]"
    )
    assert (
        plain(
            device_status(
                "emulator",
                "",
                CONNECTED,
                "emulator",
                "emulator on serial:/dev/pts/4",
                "hil emulator [lockstep]",
                "",
            )
        )
        == "● emulator on serial:/dev/pts/4 — connected: hil emulator [lockstep]"
    )
    assert (
        plain(
            device_status(
                "serial:/dev/ttyUSB0",
                "",
                FAILED,
                "serial:/dev/ttyUSB0",
                None,
                None,
                "link lost: no frame for 250 ms",
            )
        )
        == "● serial:/dev/ttyUSB0 — link lost: no frame for 250 ms"
    )
    assert (
        plain(
            device_status(
                "serial:/dev/x", "", FAILED, "serial:/dev/x", None, None, "cannot open the port"
            )
        )
        == "● serial:/dev/x — failed: cannot open the port"
    )
    # a failure is the failed device's; once another device is chosen, that one is shown
    assert (
        plain(device_status("sim", "", FAILED, "serial:/dev/x", None, None, "cannot open"))
        == "● sim — ready (in-process simulator)"
    )


def test_the_main_screen_follows_the_choice_and_the_connection(profile):
    app = BenchApp(profile, resolve_track("paper-train"), "pd", "sim", tries=1, speed=float("inf"))

    def line() -> str:
        return _text(app, "#connection")

    async def session():
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.pause(0.2)
            assert line() == "● sim — ready (in-process simulator)"
            await pilot.press("3")
            await pilot.pause(0.2)
            # the Device tab says what the main screen says, never 'disconnected' for sim
            assert _text(app, "#connection-detail") == "● sim — ready (in-process simulator)"
            app.query_one("#device-kind", Select).value = "serial"
            await _type(pilot, "#address", "/dev/ttyNOPE7")
            assert await wait_for(
                pilot, lambda: line() == "● serial:/dev/ttyNOPE7 — disconnected (c connects)"
            )
            await pilot.press("c")
            assert await wait_for(pilot, lambda: app.connection.state == "failed")
            assert await wait_for(
                pilot,
                lambda: (
                    line().startswith("● serial:/dev/ttyNOPE7 — failed: ")
                    and "cannot open the port" in line()
                ),
            )
            # a port where nothing answers the hello: connecting for the hello's 1.5 s, then failed
            quiet, port = pty.openpty()
            try:
                await _type(pilot, "#address", os.ttyname(port))
                await pilot.press("c")
                assert await wait_for(
                    pilot, lambda: line() == f"● serial:{os.ttyname(port)} — connecting…"
                )
                assert await wait_for(pilot, lambda: "no answer to hello" in line(), 30)
                assert line().startswith(f"● serial:{os.ttyname(port)} — failed: ")
            finally:
                os.close(quiet)
                os.close(port)
            app.query_one("#device-kind", Select).value = "mock"
            await _type(pilot, "#address", "noisy")
            await pilot.press("c")
            assert await wait_for(pilot, lambda: app.connection.connected, 30)
            identity = app.connection.info.identity
            assert await wait_for(pilot, lambda: line() == f"● mock:noisy — connected: {identity}")
            await pilot.press("d")
            assert await wait_for(
                pilot, lambda: line() == "● mock:noisy — disconnected (c connects)"
            )
            # a robot that vanishes during the run: the link is lost, and the line says so
            await _type(pilot, "#address", "vanish:50")
            await pilot.press("e")
            assert await wait_for(pilot, lambda: app.connection.state == "failed", 60)
            assert await wait_for(
                pilot, lambda: line().startswith("● mock:vanish:50 — link lost: ")
            )

    asyncio.run(session())
