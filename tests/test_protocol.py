import os
import struct

import pytest
from hypothesis import given, settings, strategies as st

from devices.protocol import cobs, messages as m
from devices.protocol.framing import MAX_FRAME, Deframer, LinkStats, SequenceCheck, crc16, frame


def test_cobs_known_vectors_and_round_trip():
    assert cobs.encode(b"\x00") == b"\x01\x01"
    assert cobs.encode(b"\x11\x22\x00\x33") == b"\x03\x11\x22\x02\x33"
    assert cobs.encode(b"\x11\x00\x00\x00") == b"\x02\x11\x01\x01\x01"
    assert cobs.encode(bytes(range(1, 255))) == b"\xff" + bytes(range(1, 255))
    assert cobs.encode(bytes(range(1, 256))) == b"\xff" + bytes(range(1, 255)) + b"\x02\xff"
    for n in (0, 1, 253, 254, 255, 600):
        data = os.urandom(n)
        assert 0 not in cobs.encode(data) and cobs.decode(cobs.encode(data)) == data


def test_crc_is_ccitt_false():
    assert crc16(b"123456789") == 0x29B1
    assert crc16(b"") == 0xFFFF


ALL = [
    m.Hello(1),
    m.Info(2, 1, 32, 10000, 3, "robot é"),
    m.EpisodeStart(3, True, 2**32 - 1),
    m.EpisodeReady(4),
    m.Sensor(5, 123456, 0xF000000F, 3, 7, 9),
    m.Sensor(6, 1, 1, 0, 0, 0, (1.5, -2.25, 3.0, 10.5, 0.125)),
    m.Command(7, -10000, 9000, 12),
    m.Stop(8),
    m.Heartbeat(9, 5, 1, 2, 3),
    m.Error(10, m.ERR_WATCHDOG, "motors at zero"),
]


@pytest.mark.parametrize("msg", ALL, ids=lambda x: type(x).__name__)
def test_every_message_round_trips_through_a_frame(msg):
    d = Deframer()
    assert d.feed(frame(msg)) == [msg]
    assert d.stats.frames == 1 and d.stats.errors == 0


def test_sensor_frame_layout_byte_for_byte():
    # type 0x20, seq 0x0102, time 1000 us, mask 0x80000001, markers 2, flags 0, cmd 5, sample 6
    raw = m.encode(m.Sensor(0x0102, 1000, 0x80000001, 2, 5, 6))
    assert raw == bytes([0x20, 0x02, 0x01]) + struct.pack("<IIBBHH", 1000, 0x80000001, 2, 0, 5, 6)
    assert len(raw) == 17
    wire = frame(m.Sensor(0x0102, 1000, 0x80000001, 2, 5, 6))
    assert wire[-1] == 0 and 0 not in wire[:-1] and len(wire) == 17 + 2 + 1 + 1


def test_resynchronises_after_garbage_and_counts_damage():
    bad_crc = bytearray(frame(m.Stop(3)))
    bad_crc[2] ^= 0x40
    stream = (
        b"\x13\x37garbage"
        + frame(m.Stop(1))  # garbage ruins the frame it runs into
        + frame(m.Stop(2))  # the next delimiter resynchronises
        + bytes(bad_crc)
        + b"\xff" * (MAX_FRAME + 10)
        + b"\x00"  # a runaway frame
        + frame(m.Stop(4))
    )
    d = Deframer()
    got = []
    for i in range(0, len(stream), 7):  # in arbitrary slices, as a port delivers them
        got += d.feed(stream[i : i + 7])
    assert got == [m.Stop(2), m.Stop(4)]
    assert d.stats.crc_errors + d.stats.cobs_errors == 2 and d.stats.overruns == 1
    assert "CRC mismatch" in d.last_error or "bytes without" in d.last_error


def test_sequence_gaps_and_duplicates():
    stats = LinkStats()
    seq = SequenceCheck(stats)
    assert [seq.accept(s) for s in (1, 2, 2, 5, 4, 65535 & 6)] == [
        True,
        True,
        False,
        True,
        False,
        True,
    ]
    assert stats.gaps == 2 and stats.duplicates == 2
    seq.reset()
    assert seq.accept(1)


def test_malformed_messages_name_the_problem():
    with pytest.raises(m.ProtocolError, match="unknown message type 0x99"):
        m.decode(b"\x99\x01\x00")
    with pytest.raises(m.ProtocolError, match="COMMAND duty 20000 outside"):
        m.decode(bytes([m.COMMAND, 1, 0]) + struct.pack("<hhH", 20000, 0, 0))
    with pytest.raises(m.ProtocolError, match="shorter than its 3-byte header"):
        m.decode(b"\x20")


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=600))
def test_deframer_never_raises_on_arbitrary_bytes(data):
    d = Deframer()
    msgs = d.feed(data) + d.feed(b"\x00")
    for msg in msgs:  # anything it lets through is a valid message
        assert m.decode(m.encode(msg)) == msg


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=80))
def test_decode_raises_only_protocol_errors(data):
    try:
        m.decode(data)
    except m.ProtocolError:
        pass


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.sampled_from(ALL), st.integers(0, 200), st.integers(0, 7))
def test_a_flipped_bit_is_caught_not_delivered(msg, where, bit):
    wire = bytearray(frame(msg))
    wire[where % (len(wire) - 1)] ^= 1 << bit  # any byte but the final delimiter
    d = Deframer()
    assert d.feed(bytes(wire)) + d.feed(b"\x00") == []
    assert d.stats.errors >= 1
