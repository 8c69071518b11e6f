"""`hil replay --wire` across the 16-bit sequence number's wrap."""

import json

from devices.protocol import messages as m
from devices.protocol.framing import frame
from hil.cli import main
from hil.offline.wire_check import Unwrapped
from logs.recorder import Recorder


def unwrap_seq(seqs: list[int], near: int | None = None) -> list[int]:
    """16-bit sequence numbers as one count that does not wrap: each step is
    taken as the nearest one modulo 65536 (a repeat is 0, a small step back is
    negative), starting from the count nearest `near` (default: the first as is)."""
    counter = Unwrapped(near)
    return [counter.next(seq) for seq in seqs]


FRAMES = 66_000  # more than 65536: raw seqs repeat with other content


def _sensor(k: int) -> m.Sensor:
    return m.Sensor(
        (60_000 + k) & 0xFFFF, k * 10_000, (k * 2_654_435_761) & 0xFFFFFFFF, k % 4, 0, k & 0xFFFF
    )


def _log(path, tamper_at: int | None = None) -> None:
    with Recorder(path) as rec:
        rec.wire("rx", b"".join(frame(_sensor(k)) for k in range(FRAMES)))
        for k in range(FRAMES):
            s = _sensor(k)
            sensors = s.sensors ^ 1 if k == tamper_at else s.sensors
            rec.write(
                "/sensor",
                {
                    "run": 1,
                    "episode": 1,
                    "seq": s.seq,
                    "t_s": s.time_us / 1e6,
                    "sensors": sensors,
                    "markers": s.markers,
                    "truth": None,
                },
                k,
            )


def test_unwrap_counts_on_through_the_wrap():
    assert unwrap_seq([65534, 65535, 0, 0, 1, 65535, 2]) == [
        65534,
        65535,
        65536,
        65536,
        65537,
        65535,
        65538,
    ]
    assert unwrap_seq([3, 4], near=65535) == [65539, 65540]
    assert unwrap_seq([]) == []


def test_the_wire_check_follows_seq_across_65535(tmp_path, capsys):
    good = tmp_path / "wrap.mcap"
    _log(good)
    assert main(["replay", str(good), "--wire", "--json"]) == 0
    w = json.loads(capsys.readouterr().out)
    assert w["matches"] and w["sensor_frames_on_wire"] == w["sensor_frames_logged"] == FRAMES
    # a frame after the wrap that differs from its bytes is still caught, and named
    bad = tmp_path / "tampered.mcap"
    _log(bad, tamper_at=65_900)
    assert main(["replay", str(bad), "--wire", "--json"]) == 1
    w = json.loads(capsys.readouterr().out)
    assert w["mismatches"] == [f"sensor frame seq {_sensor(65_900).seq} differs from its bytes"]


def test_a_reused_seq_the_bench_dropped_is_no_mismatch(tmp_path, capsys):
    """A robot that sends a second frame under a seq it used already: the
    live bench dropped it as a duplicate and logged the first, so the wire
    check compares the log with the first."""
    first = m.Sensor(8, 70_000, 0x3C000, 0, 7, 7)
    reused = m.Sensor(8, 80_000, 0x78000, 1, 8, 8)
    path = tmp_path / "reused.mcap"
    with Recorder(path) as rec:
        rec.wire("rx", frame(first) + frame(reused))
        rec.write(
            "/sensor",
            {
                "run": 1,
                "episode": 1,
                "seq": 8,
                "t_s": 0.07,
                "sensors": 0x3C000,
                "markers": 0,
                "truth": None,
            },
            0,
        )
    assert main(["replay", str(path), "--wire", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["matches"]
