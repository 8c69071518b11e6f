"""CAN logs for CAN tools: each format written by python-can's own writer and
read back with can.LogReader, from synthetic frames and from the /wire
channel of a real run over a python-can bus (read with the mcap library, as
a user of the log would)."""

import base64
import json

import can
import pytest
from mcap.reader import make_reader

from devices.robots.can_emulator import CanEmulator
from devices.robots.endpoint import RobotEndpoint
from devices.world.profiles import default_profile
from devices.world.sim_device import SimDevice
from devices.world.tracks import resolve_track
from hil.cli import main
from hil.errors import UsageError
from hil.files import OutputError
from hil.offline.can_export import can_format_for, can_log_formats, write_can_log

T0 = 1_700_000_000_123_456_789
SYNTHETIC = [
    (T0, "tx", 0x100, b"\x01\x00\x01"),  # a HELLO
    (T0 + 1_234_567, "rx", 0x101, bytes(range(8))),
    (T0 + 2_000_000_001, "tx", 0x130, b""),
    (T0 + 2_000_100_000, "rx", 0x160, b"\x05\x00\x04"),
]


def read_back(path):
    return list(can.LogReader(path))


def assert_same_frames(records, path, fmt):
    """ids, data, direction and times as written; ASC's times are from its first frame."""
    got = read_back(path)
    assert [(g.arbitration_id, bytes(g.data), g.is_rx) for g in got] == [
        (can_id, data, direction == "rx") for _, direction, can_id, data in records
    ]
    times = [t / 1e9 for t, _, _, _ in records]
    if fmt == "asc":
        times = [t - times[0] for t in times]
    assert [g.timestamp for g in got] == pytest.approx(times, abs=1.01e-6)  # microseconds kept
    assert {g.channel for g in got} == (
        {"can0"} if fmt == "candump" else {0}
    )  # channel 1 of the file


@pytest.mark.parametrize("fmt", ["asc", "blf", "candump"])
def test_synthetic_frames_read_back_as_written(tmp_path, fmt):
    path = tmp_path / f"bus{can_log_formats()[fmt]}"
    assert write_can_log(iter(SYNTHETIC), path, fmt) == 4  # a generator: streamed
    assert_same_frames(SYNTHETIC, path, fmt)


def test_candump_lines_are_what_can_utils_writes(tmp_path):
    path = tmp_path / "bus.log"
    write_can_log(SYNTHETIC[:2], path, channel="vcan0")
    assert path.read_text().splitlines() == [
        "(1700000000.123457) vcan0 100#010001 T",
        "(1700000000.124691) vcan0 101#0001020304050607 R",
    ]


def test_the_format_follows_the_suffix_and_others_are_named():
    assert can_log_formats() == {"asc": ".asc", "blf": ".blf", "candump": ".log"}
    assert [can_format_for(p) for p in ("a.asc", "b.BLF", "dir/c.log")] == ["asc", "blf", "candump"]
    with pytest.raises(
        UsageError,
        match=r"run.mf4: cannot tell the CAN log format from the suffix"
        r" '.mf4' \(expected .asc \(asc\), .blf \(blf\), .log \(candump\)\)",
    ):
        can_format_for("run.mf4")


def test_serial_traffic_and_an_existing_file_are_refused(tmp_path):
    path = tmp_path / "bus.asc"
    with pytest.raises(UsageError, match="wire record 2 has no CAN id: the log holds serial bytes"):
        write_can_log([SYNTHETIC[0], (T0, "rx", None, b"\x00")], path)
    assert not path.exists() and list(tmp_path.iterdir()) == []  # no partial file left
    write_can_log(SYNTHETIC, path)
    with pytest.raises(OutputError, match="exists"):
        write_can_log(SYNTHETIC, path)
    assert write_can_log(SYNTHETIC[:1], path, overwrite=True) == 1 and len(read_back(path)) == 1


def wire_records(log_path):
    """(t_ns, direction, can_id, data) of each /wire message, by the mcap library."""
    with open(log_path, "rb") as f:
        for _, _, message in make_reader(f).iter_messages(topics=["/wire"]):
            doc = json.loads(message.data)
            yield (
                message.log_time,
                doc["direction"],
                doc["can_id"],
                base64.b64decode(doc["data_b64"]),
            )


@pytest.fixture(scope="module")
def can_run_log(tmp_path_factory):
    """A `hil eval` over a python-can virtual bus to the emulated robot, logged."""
    log = tmp_path_factory.mktemp("can-run") / "bench.mcap"
    robot = RobotEndpoint(SimDevice(default_profile(), resolve_track("paper-train")))
    emu = CanEmulator(robot, "virtual", "can-export")
    emu.start()
    try:
        assert (
            main(
                [
                    "eval",
                    "--device",
                    "can:virtual:can-export",
                    "--track",
                    "paper-train",
                    "--robot",
                    "paper",
                    "--tries",
                    "1",
                    "--log",
                    str(log),
                    "--json",
                ]
            )
            == 0
        )
    finally:
        emu.stop()
    return log


@pytest.mark.parametrize("fmt", ["asc", "blf", "candump"])
def test_a_real_can_runs_wire_traffic_reads_back(tmp_path, can_run_log, fmt, capsys):
    records = list(wire_records(can_run_log))
    capsys.readouterr()
    ids = {can_id for _, _, can_id, _ in records}
    assert {0x100, 0x101, 0x130, 0x120, 0x121, 0x122} <= ids  # hello, info, commands, samples
    assert {d for _, d, _, _ in records} == {"rx", "tx"}
    path = tmp_path / f"run{can_log_formats()[fmt]}"
    assert write_can_log(wire_records(can_run_log), path) == len(records)
    assert_same_frames(records, path, fmt)


@pytest.mark.parametrize("suffix", [".asc", ".blf", ".log"])
def test_hil_export_writes_a_can_runs_frames_by_the_suffix(tmp_path, can_run_log, suffix, capsys):
    records = list(wire_records(can_run_log))
    out = tmp_path / f"frames{suffix}"
    capsys.readouterr()
    assert main(["export", str(can_run_log), "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["frames"] == len(records) and doc["format"] == can_format_for(out)
    assert_same_frames(records, out, doc["format"])


def test_hil_export_refuses_a_serial_log_as_can_and_an_unknown_suffix(tmp_path, capsys):
    serial_log = tmp_path / "serial.mcap"
    assert (
        main(
            [
                "eval",
                "--device",
                "mock:ok",
                "--track",
                "paper-train",
                "--tries",
                "1",
                "--log",
                str(serial_log),
                "--json",
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert main(["export", str(serial_log), "--out", str(tmp_path / "x.asc")]) == 2
    assert "serial bytes, not CAN frames" in capsys.readouterr().err
    assert not (tmp_path / "x.asc").exists()
    assert main(["export", str(serial_log), "--out", str(tmp_path / "x.csv")]) == 2
    assert "no format for '.csv'" in capsys.readouterr().err


def test_hil_export_of_a_folder_with_a_bad_log_writes_the_good_ones_frames(
    tmp_path, can_run_log, capsys
):
    records = list(wire_records(can_run_log))
    runs = tmp_path / "runs"
    runs.mkdir()
    (runs / "a.mcap").write_bytes(can_run_log.read_bytes())
    (runs / "b.mcap").write_text("not a log")
    out = tmp_path / "frames.asc"
    capsys.readouterr()
    assert main(["export", str(runs), "--out", str(out)]) == 1
    text = capsys.readouterr().out
    assert f"exported {len(records)} CAN frames from 1 logs" in text
    assert "NOT USED: " in text and "b.mcap: not an MCAP file" in text
    assert_same_frames(records, out, "asc")
    assert main(["export", str(runs), "--out", str(out), "--force", "--strict"]) == 2
    assert "b.mcap: not an MCAP file" in capsys.readouterr().err
