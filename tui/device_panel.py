"""The device panel: which robot to reach (a kind from the table of
transports: the simulator, a serial port pyserial lists or one typed in, a
CAN bus, the emulator, a mock, ...), connect and disconnect buttons, and the
connection's state and link counters (reactive attributes, bound to the
app's: the same lines as under the tabs)."""

from __future__ import annotations

from serial.tools import list_ports
from textual.app import ComposeResult
from textual.containers import Horizontal, VerticalScroll
from textual.reactive import var
from textual.widgets import Button, Input, Label, Select

from tui.connection import device_spec, kind_options, placeholder, split_spec
from tui.readout import Readout


def serial_ports() -> list[tuple[str, str]]:
    """(label, port) for every serial port pyserial finds, as `hil ports` lists them."""
    return [
        (f"{p.device}  {p.description}", p.device)
        for p in sorted(list_ports.comports(), key=lambda p: p.device)
    ]


class DevicePanel(VerticalScroll):
    status: var[str] = var("")  # the device line (tui.device_status)
    link: var[str] = var("")  # the link's counters (tui.readouts.link_lines)

    def __init__(self, spec: str, **kwargs) -> None:
        super().__init__(**kwargs)
        self.initial_kind, self.initial_text = split_spec(spec)

    def compose(self) -> ComposeResult:
        with Horizontal(classes="row"):
            yield Label("device", classes="label")
            yield Select(
                kind_options(),
                value=self.initial_kind,
                allow_blank=False,
                type_to_search=False,
                compact=True,
                id="device-kind",
            )
        with Horizontal(classes="row"):
            yield Label("port", classes="label")
            yield Select(
                [], prompt="no serial ports found", type_to_search=False, compact=True, id="port"
            )
            yield Button("rescan", id="rescan", compact=True)
        with Horizontal(classes="row"):
            yield Label("address", classes="label")
            yield Input(
                self.initial_text,
                placeholder=placeholder(self.initial_kind),
                compact=True,
                id="address",
            )
        with Horizontal(classes="row"):
            yield Button("connect (c)", id="connect", compact=True, variant="primary")
            yield Button("disconnect (d)", id="disconnect", compact=True)
        yield Readout(id="connection-detail", classes="detail").data_bind(text=DevicePanel.status)
        yield Readout(id="link-detail", classes="detail").data_bind(text=DevicePanel.link)

    def on_mount(self) -> None:
        self.rescan()

    def rescan(self) -> None:
        ports = serial_ports()
        select = self.query_one("#port", Select)
        select.set_options(ports)
        select.prompt = f"{len(ports)} serial ports found" if ports else "no serial ports found"

    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "rescan":
            self.rescan()
            event.stop()

    def on_select_changed(self, event: Select.Changed) -> None:
        if event.select.id == "device-kind":
            self.query_one("#address", Input).placeholder = placeholder(str(event.value))

    def spec(self) -> str:
        """The device string chosen (a UsageError names what is missing)."""
        port = self.query_one("#port", Select).value
        return device_spec(
            str(self.query_one("#device-kind", Select).value),
            None if port is Select.NULL else str(port),
            self.query_one("#address", Input).value,
        )
