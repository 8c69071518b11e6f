"""Every URL handler pyserial ships, as pyserial documents it: the bench goes
through the port object's own read() and write() (only a plain local port is
read through its descriptor), so spy:// logs the traffic and rfc2217://
escapes it; a setting a handler lacks is left unset and said. Each runs
`hil eval` against the emulated robot and scores as a plain pty does."""

import json
import re

import pytest
import serial
from rfc2217_server import PtyPort, Rfc2217Server

from devices.protocol import messages as m
from devices.protocol.framing import Deframer
from devices.robots.emulator import Emulator
from devices.robots.endpoint import RobotEndpoint
from devices.transports.serial import (
    WRITE_TIMEOUT_S,
    SerialDevice,
    is_loop_back,
    open_port,
    parse_serial,
)
from devices.transports.serial_link import READ_SLICE_S, SerialLink, port_fd
from devices.world.sim_device import SimDevice
from devices.world.tracks import resolve_track
from hil.cli import main

TRACK = resolve_track("paper-train")


@pytest.fixture
def robot_on(profile):
    """The emulated robot (the `profile` fixture's, paper) on a pty or tcp:0."""
    started = []

    def start(transport: str) -> Emulator:
        emu = Emulator(RobotEndpoint(SimDevice(profile, TRACK)), transport)
        emu.wire = emu.start().removeprefix("serial:")
        started.append(emu)
        return emu

    yield start
    for emu in started:
        emu.stop()


def evaluate(capsys, device: str):
    code = main(
        [
            "eval",
            "--tries",
            "2",
            "--track",
            "paper-train",
            "--robot",
            "paper",
            "--seed",
            "4",
            "--json",
            "--no-log",
            "--device",
            device,
        ]
    )
    out, err = capsys.readouterr()
    assert code == 0, err
    doc = json.loads(out)
    return [{k: v for k, v in t.items() if k != "link"} for t in doc["tries"]], doc, err


@pytest.fixture
def pty_scores(robot_on, capsys):
    tries, _, _ = evaluate(capsys, "serial:" + robot_on("pty").wire)
    assert [t["end"] for t in tries] == ["complete", "complete"]
    return tries


def spy_streams(text: str) -> dict[str, bytes]:
    """The TX and RX bytes of a spy:// file in pyserial's hex dump format
    (FormatHexdump: `000003.001 TX   0000  48 45 4C 4C 4F ...  HELLO`)."""
    streams = {"TX": b"", "RX": b""}
    for line in text.splitlines():
        row = re.fullmatch(
            r"\d{6}\.\d{3} (TX|RX)   ([0-9A-F]{4})  ((?:[0-9A-F]{2} ?|  ? ?)+?)  .*", line
        )
        if row:
            streams[row[1]] += bytes.fromhex(row[3])
    return streams


def test_spy_logs_every_byte_both_ways_in_pyserials_format(robot_on, capsys, tmp_path, pty_scores):
    spy = tmp_path / "spy.txt"
    tries, doc, _ = evaluate(capsys, f"serial:spy://{robot_on('pty').wire}?file={spy}")
    assert tries == pty_scores
    text = spy.read_text()
    assert "DTR  active" in text and "RTS  active" in text  # the lines, as set on opening
    streams = spy_streams(text)
    sent, received = Deframer().feed(streams["TX"]), Deframer().feed(streams["RX"])
    assert isinstance(sent[0], m.Hello) and isinstance(sent[-1], m.Stop)
    assert isinstance(received[0], m.Info)
    assert sum(isinstance(x, m.Command) for x in sent) == sum(t["steps"] for t in tries)
    assert len(received) == doc["link"]["frames"]  # every frame the bench took, in the spy's log


def test_socket_url_goes_through_pyserial(robot_on, capsys, pty_scores):
    emu = robot_on("tcp:0")
    assert emu.wire.startswith("socket://")
    port, notes = open_port(parse_serial(emu.wire), "serial:" + emu.wire)
    try:
        assert port_fd(port) is None and port.fileno() >= 0 and notes == []
    finally:
        port.close()
    assert evaluate(capsys, "serial:" + emu.wire)[0] == pty_scores


def test_a_second_bench_on_a_tcp_emulator_is_told_it_is_busy(robot_on, capsys):
    emu = robot_on("tcp:0")
    first = SerialDevice(emu.wire)
    first.open()  # the first bench holds the robot
    try:
        assert main(["eval", "--device", "serial:" + emu.wire, "--no-log"]) == 1
        err = capsys.readouterr().err
        assert f"serial:{emu.wire}: busy: another bench is connected" in err
        assert "no answer to hello" not in err
        first.start_episode(False, 1)  # the first bench's session goes on
    finally:
        first.close()
    second = SerialDevice(emu.wire)  # and once it has gone, the next is served
    try:
        assert second.open().identity.startswith("hil emulator")
    finally:
        second.close()


def test_rfc2217_runs_without_the_write_timeout_it_lacks_and_says_so(robot_on, capsys, pty_scores):
    emu = robot_on("pty")
    server = Rfc2217Server(PtyPort(emu.wire, timeout=0.05)).start()
    try:
        tries, _, err = evaluate(capsys, f"serial:{server.url}?dtr=0")
        assert tries == pty_scores
        assert (
            f"serial:{server.url}?dtr=0: no write timeout (write_timeout is currently not"
            f" supported)"
        ) in err
        # the client's settings reached the server's port through RFC 2217
        assert server.serial.baudrate == 115200
        assert server.serial.dtr_levels[-1] is False and server.serial.rts_levels[-1] is True
    finally:
        server.stop()
        server.serial.close()


def test_loop_url_echoes_through_the_port_object_with_the_settings_applied():
    port, notes = open_port(parse_serial("loop://@57600?dtr=0&rts=0"), "serial:loop://")
    try:
        assert type(port).__module__ == "serial.urlhandler.protocol_loop" and notes == []
        assert (port.baudrate, port.dtr, port.rts) == (57600, False, False)
        assert (port.timeout, port.write_timeout) == (READ_SLICE_S, WRITE_TIMEOUT_S)
        link = SerialLink(port, "serial:loop://")
        assert link.fd is None
        link.send(m.Command(1, 5000, -5000, 0))
        assert link.receive(0.5) == [m.Command(1, 5000, -5000, 0)]  # its own frame, echoed
    finally:
        port.close()


def test_a_handlers_own_options_go_to_pyserial_and_ours_do_not():
    spec = parse_serial("rfc2217://host:2217?logging=debug&boot=1.5&ign_set_control&dtr=0")
    assert (spec.url, spec.boot_s, spec.dtr) == (
        "rfc2217://host:2217?logging=debug&ign_set_control",
        1.5,
        False,
    )
    with pytest.raises(serial.SerialException, match="unknown option"):
        serial.serial_for_url("spy://x?boot=1", do_not_open=True)  # why ours are taken out


@pytest.mark.parametrize("url", ["loop://", "loop://@57600?logging=debug", "spy://loop://?file=x"])
def test_loop_back_is_refused_as_a_loop_back_not_a_silent_robot(capsys, url):
    with pytest.raises(SystemExit) as exit_info:
        main(["eval", "--device", f"serial:{url}", "--no-log"])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and len(err.strip().splitlines()) == 1
    assert (
        f"argument --device: serial:{url} is pyserial's loop-back: every frame the bench sends"
        f" comes back to it, and no robot is there to answer; name the robot's port (hil ports"
        f" lists them) or an emulator's (hil emulate)"
    ) in err
    assert "boot" not in err


def test_a_port_whose_name_holds_loop_is_no_loop_back():
    assert not is_loop_back("/dev/ttyloop0") and not is_loop_back("socket://loop:7")
    assert is_loop_back("LOOP://") and is_loop_back("spy://loop://")
