"""The table of transports: every --device kind comes from it, a new kind is
one module that registers itself (tests/pair_transport.py), and installed
packages add kinds through the hil.transports entry-point group."""

import json
import re
import threading

import can
import pair_transport
import pytest
from cli_output import error_lines

from devices.transports import registry
from devices.transports.can_link import CanLink
from devices.transports.link import Link
from devices.transports.registry import DeviceSpecError
from devices.transports.serial_link import SerialLink
from devices.world.tracks import resolve_track
from hil.cli import build_parser, main
from hil.errors import UsageError
from hil.options import setup
from tui.connection import Connection, device_spec, kind_options, split_spec


def eval_json(capsys, device: str) -> dict:
    code = main(
        [
            "eval",
            "--device",
            device,
            "--tries",
            "3",
            "--track",
            "paper-train",
            "--seed",
            "4",
            "--json",
            "--no-log",
        ]
    )
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


def test_a_transport_in_one_module_is_reached_by_device(capsys):
    # lockstep: the robot steps on each command, so the tries equal the in-process simulator's
    over_pair, in_process = eval_json(capsys, "pair:lockstep"), eval_json(capsys, "sim")
    assert over_pair["device"] == "pair:lockstep"
    strip = lambda doc: [{k: v for k, v in t.items() if k != "link"} for t in doc["tries"]]  # noqa: E731
    assert strip(over_pair) == strip(in_process)
    assert [t["end"] for t in over_pair["tries"]] == ["complete"] * 3


def test_the_new_kind_is_in_the_help_the_errors_and_the_device_panel(capsys):
    with pytest.raises(SystemExit):
        main(["eval", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert "pair:MODE (the emulator's robot on a socketpair (tests only))" in help_text
    assert registry.expected().endswith("mock:SCENARIO or pair:MODE")
    assert ("serial port", "serial") in kind_options()
    assert ("the emulator's robot on a socketpair (tests only)", "pair") in kind_options()
    assert device_spec("pair", None, "realtime") == "pair:realtime"
    assert split_spec("pair:lockstep") == ("pair", "lockstep")
    with pytest.raises(UsageError, match="type the mode"):
        device_spec("pair", "/dev/ttyUSB0")  # the serial list is not its address


def test_its_parse_time_check_names_the_option(capsys):
    try:
        main(["eval", "--device", "pair:sideways"])
    except SystemExit as exc:
        assert exc.code == 2
    err = capsys.readouterr().err
    assert (
        "argument --device: unknown emulator mode 'sideways' (expected lockstep or realtime)" in err
    )


def test_the_tui_connects_through_it(profile):
    conn = Connection(profile, resolve_track("paper-train"))
    assert conn.connect("pair:lockstep"), conn.message
    assert conn.info.kind == "pair" and "hil emulator" in conn.info.identity
    frame = conn.device.start_episode(False, 0)
    assert frame.truth is not None and conn.link_summary()["frames"] >= 1
    conn.disconnect()
    assert conn.device is None
    assert pair_transport.PairRobot.thread_name not in {t.name for t in threading.enumerate()}


@pytest.mark.parametrize(
    "spec, message",
    [
        (
            "usb",
            "unknown device 'usb' (expected sim, serial:PORT[@BAUD], can:INTERFACE:CHANNEL,"
            " emulator[:realtime], firmware, mock:SCENARIO",
        ),
        ("serial", "device 'serial': expected serial:PORT[@BAUD]"),
        ("sim:fast", "device 'sim:fast': sim takes nothing after it (expected sim)"),
        ("firmware:v2", "device 'firmware:v2': firmware takes nothing after it"),
        ("can:socketcan", "can:socketcan: expected can:INTERFACE:CHANNEL"),
        ("emulator:sideways", "unknown emulator mode 'sideways'"),
    ],
)
def test_spec_errors_are_the_devices_own_and_setup_makes_them_usage_errors(profile, spec, message):
    with pytest.raises(DeviceSpecError, match=re.escape(message)):
        registry.resolve(spec)
    with pytest.raises(UsageError) as info:
        setup.device(spec, profile, resolve_track("paper-train"))
    assert not isinstance(info.value, DeviceSpecError) and message in str(info.value)


def test_each_built_in_kind_is_one_registered_module():
    names = [t.name for t in registry.transports()]
    assert names[:6] == list(registry.BUILTIN)
    for t in registry.transports():
        assert t.syntax.startswith(t.name) and t.help and t.entries()


def test_the_links_declare_the_link_protocol(profile):
    import socket

    a, b = socket.socketpair()
    try:
        assert isinstance(pair_transport.SocketLink(a, "pair:x"), Link)
    finally:
        a.close()
        b.close()
    mock = registry.make("mock:ok", profile, resolve_track("paper-train"))
    assert isinstance(mock.link, SerialLink) and isinstance(mock.link, Link)
    can_bus = can.Bus(interface="virtual", channel="link-protocol")
    try:
        assert isinstance(CanLink(can_bus, "can:virtual:link-protocol"), Link)
    finally:
        can_bus.shutdown()
    assert not isinstance(object(), Link)


def _install(tmp_path, monkeypatch, entry_points: str) -> None:
    """A distribution on sys.path whose metadata declares `entry_points`."""
    dist = tmp_path / "site" / "bench_extra-1.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: bench-extra\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(f"[{registry.ENTRY_POINT_GROUP}]\n{entry_points}")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))


def test_an_installed_transport_is_loaded_when_named(tmp_path, monkeypatch, capsys, profile):
    monkeypatch.delitem(registry._table, "pair")  # as if never imported: only the entry point
    _install(tmp_path, monkeypatch, "pair = pair_transport:TRANSPORT\n")
    assert registry.plugin_names() == ["pair"]  # named, not loaded, by the help text
    assert "pair" not in registry._table
    assert (
        build_parser().parse_args(["eval", "--device", "pair:lockstep"]).device == "pair:lockstep"
    )
    assert registry._table["pair"] is pair_transport.TRANSPORT
    assert eval_json(capsys, "pair:lockstep")["tries"][0]["end"] == "complete"


@pytest.mark.parametrize(
    "entry, message",
    [
        (
            "broken = no_such_module_for_hil:TRANSPORT",
            "transport 'broken' (no_such_module_for_hil:TRANSPORT, entry point group hil.transports)"
            " failed to load: ModuleNotFoundError: No module named 'no_such_module_for_hil'",
        ),
        (
            "broken = os:sep",
            "transport 'broken' (os:sep, entry point group hil.transports) is a str,"
            " expected a devices.transports.registry.Transport",
        ),
        ("broken = pair_transport:TRANSPORT", "registers the name 'pair'"),
    ],
)
def test_an_installed_transport_that_fails_to_load_is_one_clear_line(
    tmp_path, monkeypatch, capsys, entry, message
):
    _install(tmp_path, monkeypatch, entry + "\n")
    try:
        code = main(["eval", "--device", "broken:x", "--no-log"])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(error_lines(err)) == 1
    # the panel lists what loads and leaves the broken one out
    assert "broken" not in [kind for _, kind in kind_options()]
