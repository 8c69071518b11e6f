"""The recorder's own MCAP writer: files any MCAP reader reads, every index
pointing where it should, and the fast JSON path byte-identical to orjson."""

import struct
import zlib

import orjson
import pytest
import zstandard
from mcap.reader import make_reader
from mcap.records import Chunk, Footer, MessageIndex
from mcap.stream_reader import StreamReader

from logs import frame_json as fj
from logs.reader import read_log
from logs.recorder import Recorder


@pytest.fixture
def recorded(tmp_path):
    """A file with several chunks, out-of-order log times, metadata, an attachment."""
    path = tmp_path / "w.mcap"
    sent = []
    with Recorder(path) as rec:
        rec.metadata("run", {"run": 1, "seed": 3})
        for k in range(3000):
            t = 1_000_000 + k * 10 - (7 if k % 5 == 0 else 0)  # a few steps back in time
            payload = {"run": 1, "episode": 1, "seq": k, "left": k / 3000, "right": 0.5}
            rec.write("/command", payload, t)
            sent.append(("/command", t, payload))
            if k % 1000 == 999:
                rec.flush()
        rec.wire("rx", b"\x00\x01\x02", can_id=0x120)
        rec.attach("agent.npz", b"abc")
    return path, sent


def test_the_mcap_library_reads_back_every_message_in_time_order(recorded):
    path, sent = recorded
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        got = [
            (c.topic, m.log_time, orjson.loads(m.data))
            for _, c, m in reader.iter_messages(log_time_order=True)
        ]
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = {a.name: a.data for a in reader.iter_attachments()}
    assert sorted(got[:-1], key=lambda x: x[1]) == sorted(sent, key=lambda x: x[1])
    assert [t for _, t, _ in got] == sorted(t for _, t, _ in got)
    assert got[-1][2] == {"direction": "rx", "data_b64": "AAEC", "can_id": 0x120}
    assert summary.statistics.message_count == 3001 and summary.statistics.chunk_count >= 3
    assert meta["run"] == {"run": "1", "seed": "3"} and attachments == {"agent.npz": b"abc"}
    assert read_log(path).topic("/command") == [p for _, _, p in sent]


def test_every_index_points_at_its_record(recorded):
    path, _ = recorded
    data = path.read_bytes()
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
        f.seek(0)
        records = list(StreamReader(f, emit_chunks=True).records)
    opcode_at = lambda offset: data[offset]
    for index in summary.chunk_indexes:
        assert opcode_at(index.chunk_start_offset) == 0x06
        assert all(opcode_at(o) == 0x07 for o in index.message_index_offsets.values())
    # each message index entry: a message record of that channel at that log time
    chunk = None
    for record in records:
        if isinstance(record, Chunk):
            chunk = zstandard.ZstdDecompressor().decompress(
                record.data, max_output_size=record.uncompressed_size
            )
            assert zlib.crc32(chunk) == record.uncompressed_crc
        elif isinstance(record, MessageIndex):
            times = [t for t, _ in record.records]
            assert times == sorted(times)
            for t, offset in record.records:
                opcode, _, channel, _, log_time = struct.unpack_from("<BQHIQ", chunk, offset)
                assert (opcode, channel, log_time) == (0x05, record.channel_id, t)
    footer = next(r for r in records if isinstance(r, Footer))
    footer_at = len(data) - 8 - 29  # the footer record (29 bytes), then the magic
    crc = zlib.crc32(data[footer.summary_start : footer_at + 25])  # up to its own crc
    assert crc == footer.summary_crc


def test_the_frame_templates_write_what_orjson_writes_for_the_dicts():
    now, x, y, h = 1_765_000_000_123_456_789, 0.30000001192092896, -1.25, 2.9876543283462524
    sec, nsec, _, _, z, w = fj.pose(now, x, y, h)
    truth = {"x": x, "y": y, "heading": h, "progress_m": 4.5, "off_track_m": 1e-3}
    expected = [
        {
            "timestamp": {"sec": sec, "nsec": nsec},
            "parent_frame_id": "track",
            "child_frame_id": "robot",
            "translation": {"x": x, "y": y, "z": 0.0},
            "rotation": {"x": 0.0, "y": 0.0, "z": z, "w": w},
        },
        {
            "run": 1,
            "episode": 2,
            "seq": 65535,
            "t_s": 12.34,
            "sensors": 2**32 - 1,
            "markers": 3,
            "truth": truth,
        },
        {"run": 1, "episode": 2, "seq": 7, "t_s": 0.01, "sensors": 0, "markers": 0, "truth": None},
        {"run": 1, "episode": 2, "seq": 7, "left": -1.0, "right": 0.123456789},
        {
            "run": 1,
            "episode": 2,
            "error": -0.5,
            "seen": False,
            "reward": 1e-12,
            "segments": 4,
            "t_s": 3.0,
            "state": None,
            "action": None,
            "explored": False,
            "exploration": None,
            "q_value": None,
        },
        {
            "run": 3,
            "episode": 100,
            "error": 0.25,
            "seen": None,
            "reward": -2.0,
            "segments": None,
            "t_s": 3.0,
            "state": 12,
            "action": [4, 20],
            "explored": True,
            "exploration": None,
            "q_value": None,
        },
    ]
    rows = [
        (sec, nsec, x, y, z, w),
        (1, 2, 65535, 12.34, 2**32 - 1, 3, *truth.values()),
        (1, 2, 7, 0.01, 0, 0),
        (1, 2, 7, -1.0, 0.123456789),
        (1, 2, -0.5, False, 1e-12, 4, 3.0),
        (3, 100, 0.25, -2.0, 3.0, 12, 4, 20, True),
    ]
    templates = [
        fj.TF,
        fj.SENSOR,
        fj.SENSOR_NO_TRUTH,
        fj.COMMAND,
        fj.TELEMETRY,
        fj.TELEMETRY_TRAINING,
    ]
    for template, values, payload in zip(templates, fj.rendered(rows), expected):
        assert template % tuple(values) == orjson.dumps(payload)
