"""The terminal UI's pieces that need no screen: device strings from the
device panel, the controller choice, and the one-line readouts."""

from pathlib import Path

import pytest

from hil.errors import UsageError
from tui.connection import Connection, device_spec, split_spec
from tui.controller_choice import ControllerChoice, parse_number
from tui.readouts import RateMeter, link_lines, recording_line


def test_device_strings_from_the_panels_choices():
    assert device_spec("sim") == "sim"
    assert device_spec("emulator:realtime") == "emulator:realtime"
    assert device_spec("serial", "/dev/ttyUSB0") == "serial:/dev/ttyUSB0"
    assert device_spec("serial", "/dev/ttyUSB0", " /dev/pts/4@9600 ") == "serial:/dev/pts/4@9600"
    assert device_spec("can", None, "can:virtual:bench") == "can:virtual:bench"
    assert device_spec("mock", None, "noisy") == "mock:noisy"
    with pytest.raises(UsageError, match="no serial port"):
        device_spec("serial")
    with pytest.raises(UsageError, match="INTERFACE:CHANNEL"):
        device_spec("can", "/dev/ttyUSB0")
    with pytest.raises(UsageError, match="unknown device kind 'usb'"):
        device_spec("usb")


def test_a_device_string_splits_back_into_the_panels_fields():
    for spec in ("sim", "emulator", "serial:/dev/ttyUSB0@9600", "can:socketcan:can0", "mock:noisy"):
        kind, typed = split_spec(spec)
        assert device_spec(kind, None, typed) == spec
    with pytest.raises(UsageError, match="unknown device 'usb:3'"):
        split_spec("usb:3")


def test_a_connection_that_fails_says_why_and_can_connect_again(profile):
    from devices.world.tracks import resolve_track

    conn = Connection(profile, resolve_track("paper-train"))
    assert not conn.connect("serial:/dev/ttyNOPE9")
    assert conn.state == "failed" and "cannot open the port" in conn.message
    assert not conn.connect("emulator:sideways")
    assert "unknown emulator mode 'sideways'" in conn.message
    assert conn.connect("sim") and conn.info.kind == "sim" and conn.link_summary() is None
    conn.disconnect()
    assert conn.state == "disconnected" and conn.device is None


def test_the_tap_sees_the_wire_of_an_open_link_until_it_is_removed(profile):
    from devices.protocol import messages as m
    from devices.protocol.framing import Deframer
    from devices.world.tracks import resolve_track

    track = resolve_track("paper-train")
    conn = Connection(profile, track)
    assert conn.connect("mock:ok")
    seen = []
    conn.set_tap(lambda direction, data, can_id=None: seen.append((direction, bytes(data))))
    conn.device.start_episode(False, 0)
    received = b"".join(d for direction, d in seen if direction == "rx")
    assert any(isinstance(x, m.Sensor) for x in Deframer().feed(received))
    assert {direction for direction, _ in seen} == {"tx", "rx"}
    conn.set_tap(None)
    count = len(seen)
    conn.device.stop()
    assert len(seen) == count  # the tap is off
    conn.disconnect()
    assert conn.connect("sim")
    conn.set_tap(seen.append)  # no wire: nothing to see, no error
    conn.device.start_episode(False, 0)
    assert len(seen) == count
    conn.disconnect()


def test_numbers_typed_into_fields():
    assert parse_number("0.5", "kp") == 0.5
    assert parse_number("200", "episodes", low=1, whole=True) == 200
    with pytest.raises(UsageError, match="episodes '2.5': expected a whole number"):
        parse_number("2.5", "episodes", low=1, whole=True)
    with pytest.raises(UsageError, match="episodes 0: expected at least 1"):
        parse_number("0", "episodes", low=1, whole=True)


def test_the_controller_choice_builds_what_the_cli_builds(profile):
    choice = ControllerChoice("pd")
    choice.gains = {"base": 0.8, "kp": 2.0, "kd": 0.01}
    assert choice.controller(profile).config() == {
        "controller": "pd",
        "base": 0.8,
        "kp": 2.0,
        "kd": 0.01,
    }
    choice.choose("p")
    assert choice.controller(profile).config()["kd"] == 0.0
    choice.choose("sa-mimo")
    with pytest.raises(UsageError, match="no sa-mimo agent yet"):
        choice.controller(profile)
    choice.beta = 0.2
    assert choice.learner_config().beta == 0.2 and choice.learner_name == "sa-mimo"
    with pytest.raises(UsageError, match="no agent to save"):
        choice.save("x.npz", overwrite=False)
    with pytest.raises(UsageError, match="unknown controller 'pid'"):
        choice.choose("pid")


def test_readouts():
    summary = {
        "crc_errors": 2,
        "cobs_errors": 1,
        "malformed": 0,
        "overruns": 0,
        "gaps": 3,
        "duplicates": 4,
        "resends": 5,
        "watchdog_trips": 1,
        "rtt_p50_ms": 0.4,
        "rtt_p99_ms": 1.25,
    }
    assert link_lines(summary, 99.6) == (
        "crc 2 (3 damaged)  gaps 3  dups 4  resent 5"
        "  watchdog 1\n"
        "loop   100 Hz  rtt 0.40/1.25 ms p50/p99"
    )
    assert link_lines(None, None).startswith("link  in-process")
    assert (
        recording_line(Path("logs/a.mcap"), 20480, 1234, True)
        == "recording a.mcap  20 KiB  1,234 msgs"
    )
    assert recording_line(None, None, 0, False) == "not recording"


def test_the_rate_meter_counts_over_its_window():
    now = [0.0]
    meter = RateMeter(window_s=1.0, clock=lambda: now[0])
    assert meter.update(0) is None
    for k in range(1, 31):
        now[0] = k * 0.1
        rate = meter.update(k * 50)  # 50 frames every 0.1 s
    assert rate == pytest.approx(500.0)
