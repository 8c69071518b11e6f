"""The main screen's device line: which device is selected and its state,
e.g. 'sim — ready', 'serial:/dev/ttyUSB0 — disconnected', 'emulator —
connecting…', 'firmware on serial:/dev/pts/4 — connected: hil-robot atmega64
firmware 1.0', 'serial:/dev/ttyUSB0 — link lost: ...'. A pure function of its
inputs (tested alone); colours are theme variables, as in tui/readouts.py."""

from __future__ import annotations

from tui.connection import CONNECTED, CONNECTING, FAILED
from tui.readouts import escape

# the simulator runs in this process: there is nothing to connect, e and t just use it
IN_PROCESS = "sim"
LINK_LOST = "link lost"


def device_status(
    selected: str | None,
    unselected_why: str,
    state: str,
    spec: str | None,
    where: str | None,
    identity: str | None,
    message: str,
) -> str:
    """`selected`: the device string the device panel makes (None when its
    fields make none, `unselected_why` says why: no port typed, ...);
    `state`, `spec`, `where`, `identity`, `message`: the connection's
    (tui.connection.Connection). The connection's device is named while it is
    connecting, connected or has failed; else the panel's choice."""
    if state == CONNECTED:
        who = f": {escape(identity)}" if identity else ""
        return f"[$success]●[/] {escape(where or spec or '')} — [$success]connected[/]{who}"
    if state == CONNECTING:
        doing = f" {escape(message)}" if message else ""  # the first run's compile
        return f"[$warning]●[/] {escape(spec or '')} — [$warning]connecting…[/]{doing}"
    if state == FAILED and (spec == selected or selected is None):
        lost = message.startswith(LINK_LOST)
        text = escape(message if lost else f"failed: {message}")
        return f"[$error]●[/] {escape(spec or '')} — [$error]{text}[/]"
    if selected is None:
        return f"[$warning]●[/] no device — {escape(unselected_why)}"
    if selected == IN_PROCESS:
        return f"[$success]●[/] {IN_PROCESS} — [$success]ready[/] (in-process simulator)"
    return f"[$text-muted]●[/] {escape(selected)} — disconnected (c connects)"
