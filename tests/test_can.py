import json
import time
from pathlib import Path

import cantools
import pytest
from test_protocol import ALL

from devices.protocol import can_codec, messages as m
from devices.robots.can_emulator import CanEmulator
from devices.robots.endpoint import Faults, RobotEndpoint
from devices.transports.can import CanDevice, parse_can
from devices.world.sim_device import SimDevice
from devices.world.tracks import resolve_track
from hil.cli import main
from hil.controllers.pd import make_pd
from hil.eval.episode import run_episode
from hil.rules import ArrayGeometry, EpisodeRules

TRACK = resolve_track("paper-train")
NO_FAULTS = Faults()  # a frozen record: one default for every emulator
ROOT = Path(__file__).resolve().parents[1]


def test_dbc_defines_every_message_in_8_bytes():
    db = can_codec.database()
    assert all(msg.length <= 8 for msg in db.messages)
    assert db.get_message_by_name("HIL_COMMAND").frame_id == 0x130


def test_can_tools_see_the_duties_as_floats_and_the_error_codes_by_name():
    """What cantools (and so any DBC tool) shows for the bench's own frames:
    the duty as a fraction, the error code by its name in docs/protocol.md."""
    db = cantools.database.load_file(str(ROOT / "devices" / "protocol" / "hil.dbc"))
    frame_id, data = can_codec.encode(m.Command(7, 10000, -2500, 3))[0]
    assert data == bytes([7, 0, 0x10, 0x27, 0x3C, 0xF6, 3, 0])  # the raw integers, unchanged
    assert db.decode_message(frame_id, data) == {"Seq": 7, "Left": 1.0, "Right": -0.25, "Sample": 3}
    left = db.get_message_by_name("HIL_COMMAND").get_signal_by_name("Left")
    assert (left.scale, left.unit, left.minimum, left.maximum) == (0.0001, "duty", -1, 1)
    names = {
        code: str(db.decode_message(*can_codec.encode(m.Error(1, code, ""))[0])["Code"])
        for code in range(1, 7)
    }
    assert names == {
        1: "bad frame",
        2: "unknown type",
        3: "not allowed now",
        4: "watchdog",
        5: "unsupported version",
        6: "device fault",
    }
    # a duty past full scale is refused by the DBC's range, as by the protocol
    with pytest.raises(cantools.database.EncodeError, match="Left"):
        can_codec.encode(m.Command(1, 10001, 0, 0))


def test_the_dbc_error_names_follow_the_protocol_docs():
    """The VAL_ table is the docs' error table, word for word in its first column."""
    import re

    rows = re.findall(r"^\| (\d) ([a-z ]+?) \|", (ROOT / "docs" / "protocol.md").read_text(), re.M)
    choices = (
        can_codec.database().get_message_by_name("HIL_ERROR").get_signal_by_name("Code").choices
    )
    assert {int(code): name for code, name in rows} == {k: str(v) for k, v in choices.items()}


@pytest.mark.parametrize("msg", ALL, ids=lambda x: type(x).__name__)
def test_messages_round_trip_through_can_frames(msg):
    a = can_codec.Assembler()
    out = [x for i, d in can_codec.encode(msg) for x in [a.feed(i, d)] if x is not None]
    if isinstance(msg, m.Info):  # CAN carries no identity text
        msg = m.Info(
            msg.seq, msg.version, msg.sensor_count, msg.ts_us, msg.capabilities, "CAN robot"
        )
    if isinstance(msg, m.Error):
        msg = m.Error(msg.seq, msg.code, "")
    if isinstance(msg, m.Heartbeat):
        msg = m.Heartbeat(msg.seq, msg.time_us, 0, 0, msg.watchdog_trips)
    if isinstance(msg, m.Sensor) and msg.truth is not None:
        assert out[0].truth == pytest.approx(msg.truth) and out[0].sensors == msg.sensors
        return
    assert out == [msg]


def test_a_lost_part_drops_the_sample_and_is_counted():
    a = can_codec.Assembler()
    frames = can_codec.encode(m.Sensor(5, 1, 1, 0, 0, 0))
    assert a.feed(*frames[0]) is None and a.feed(*frames[2]) is None  # B lost
    assert a.malformed == 1
    assert a.feed(0x7FF, b"\x00") is None and a.unknown == 1  # other bus traffic


def test_can_spec_parsing():
    assert parse_can("socketcan:can0") == ("socketcan", "can0", None)
    assert parse_can("pcan:PCAN_USBBUS1@500000") == ("pcan", "PCAN_USBBUS1", 500000)
    with pytest.raises(ValueError, match="expected can:INTERFACE:CHANNEL"):
        parse_can("socketcan")


@pytest.fixture
def can_robot(profile):
    emus = []

    def start(channel, faults=NO_FAULTS):
        emu = CanEmulator(
            RobotEndpoint(SimDevice(profile, TRACK), faults=faults), "virtual", channel
        )
        emus.append(emu)
        return emu, emu.start()

    yield start
    for e in emus:
        e.stop()


def test_lockstep_over_a_virtual_can_bus_gives_the_simulators_scores(can_robot, capsys):
    _, name = can_robot("hil-test-1")
    assert name == "can:virtual:hil-test-1"
    results = []
    # The emulator runs in this process (python-can's virtual bus is in-process
    # only), so on an empty numba cache a kernel its thread first needs mid-try
    # compiles while holding the GIL, longer than the bench's 2 s wait for a
    # frame on a virtual bus. The same two tries, unmeasured, compile whatever
    # they need; a robot in its own process (hil emulate) never stalls the
    # bench this way.
    main(
        [
            "eval",
            "--tries",
            "2",
            "--track",
            "paper-train",
            "--no-log",
            "--device",
            name,
            "--robot",
            "paper",
        ]
    )
    capsys.readouterr()
    for device in ("sim", name):
        assert (
            main(
                [
                    "eval",
                    "--tries",
                    "2",
                    "--track",
                    "paper-train",
                    "--json",
                    "--device",
                    device,
                    "--robot",
                    "paper",
                ]
            )
            == 0
        )  # the can_robot fixture's robot
        results.append(json.loads(capsys.readouterr().out)["tries"])
    assert results[0] == results[1]


def test_lost_can_frames_are_resent(can_robot, profile):
    emu, name = can_robot("hil-test-2", Faults(drop=0.03, seed=2))
    dev = CanDevice(name[len("can:") :])
    dev.open()
    res = run_episode(
        dev,
        make_pd(profile.ts_s),
        EpisodeRules.for_run(TRACK, profile),
        ArrayGeometry.of(profile),
        False,
        0,
        "",
    )
    assert res.end == "complete" and dev.loop.resends > 0
    dev.close()


def test_an_in_process_virtual_bus_is_lost_after_2_s_not_250_ms(can_robot, profile):
    """Its robot is a thread of this process, so a 250 ms silence is this
    process stalled; a robot that truly went silent still ends the try."""
    _, name = can_robot("hil-test-silent", Faults(vanish_after_frames=50))
    dev = CanDevice(name[len("can:") :])
    assert dev.link_timeout_s == 2.0 and CanDevice("socketcan:can0").link_timeout_s == 0.25
    dev.open()
    started = time.monotonic()
    res = run_episode(
        dev,
        make_pd(profile.ts_s),
        EpisodeRules.for_run(TRACK, profile),
        ArrayGeometry.of(profile),
        False,
        0,
        "",
    )
    waited = time.monotonic() - started
    dev.close()
    assert res.end == "link-lost" and "no sensor frame for 2000 ms" in res.detail
    assert res.steps == 49 and waited >= 2.0


def test_the_can_emulator_records_its_side_of_the_bus(tmp_path, capsys):
    """`hil emulate --transport can:virtual:...` records every CAN frame with
    its id on /wire; the bench runs in a thread of the same process (the
    virtual bus is per process) and ends the emulator with SIGTERM."""
    import os
    import signal
    import threading
    import time

    from hil.offline.wire_check import check_wire
    from logs.reader import read_log

    path, bench_log = tmp_path / "emu.mcap", tmp_path / "bench.mcap"
    codes = []

    def bench():
        try:
            deadline = time.monotonic() + 30
            while not path.exists() and time.monotonic() < deadline:
                time.sleep(0.05)  # the log opens once the bus is up
            codes.append(
                main(
                    [
                        "eval",
                        "--device",
                        "can:virtual:emu-log",
                        "--track",
                        "paper-train",
                        "--tries",
                        "2",
                        "--log",
                        str(bench_log),
                        "--json",
                    ]
                )
            )
        finally:
            os.kill(os.getpid(), signal.SIGTERM)

    thread = threading.Thread(target=bench)
    thread.start()
    assert (
        main(
            [
                "emulate",
                "--transport",
                "can:virtual:emu-log",
                "--track",
                "paper-train",
                "--log",
                str(path),
            ]
        )
        == 0
    )
    thread.join(timeout=30)
    assert codes == [0]
    err = capsys.readouterr().err
    # not "pass --device can:virtual:emu-log to hil eval": no other process could
    assert (
        "can:virtual:emu-log is python-can's virtual bus, which only this process sees: a hil"
        " eval in another process cannot reach it. Across processes use --transport"
        " can:serial:pty"
    ) in err and "pass --device" not in err
    log = read_log(path)
    assert log.complete and log.metadata["run"]["perspective"] == "robot"
    assert "robot_report" in log.metadata
    wire = log.topic("/wire")
    assert wire and all(w["can_id"] is not None for w in wire)
    robot = check_wire(log)  # rx: what the bench sent; tx: what the robot sent
    bench = read_log(bench_log)
    assert robot.sensor_frames_on_wire >= len(bench.topic("/sensor"))
    assert robot.rx_messages == check_wire(bench).tx_messages  # every frame the bench sent
    assert main(["replay", str(path), "--wire"]) == 0


def test_python_cans_serial_interface_on_a_pty_pair_reaches_a_bench_in_another_process(capsys):
    """What the virtual bus cannot do: `hil emulate --transport can:serial:pty`
    in its own process, `hil eval --device can:serial:/dev/pts/N` in this one,
    python-can's serial interface on both ends; lockstep scores as the simulator."""
    import subprocess
    import sys

    emu = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hil",
            "emulate",
            "--transport",
            "can:serial:pty",
            "--track",
            "paper-train",
            "--robot",
            "paper",
            "--no-log",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        device = emu.stdout.readline().strip()  # waits while the child compiles, if it must
        assert device.startswith("can:serial:/dev/pts/")
        results = []
        for name in (device, "sim"):
            assert (
                main(
                    [
                        "eval",
                        "--tries",
                        "2",
                        "--track",
                        "paper-train",
                        "--json",
                        "--device",
                        name,
                        "--robot",
                        "paper",
                        "--seed",
                        "4",
                        "--no-log",
                    ]
                )
                == 0
            )
            results.append(
                [
                    {k: v for k, v in t.items() if k != "link"}
                    for t in json.loads(capsys.readouterr().out)["tries"]
                ]
            )
        assert results[0] == results[1]
        assert [t["end"] for t in results[0]] == ["complete", "complete"]
    finally:
        emu.terminate()
        _, err = emu.communicate(timeout=30)
    assert emu.returncode == 0
    assert f"pass --device {device} to hil eval" in err
