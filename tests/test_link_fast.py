"""The lean paths of the link loop behave exactly as the plain ones: the
simulator device's own buffers, the serial link's direct reads and writes,
deadline waits, and the emulator's paced lockstep line."""

import os
import threading
import time
import tty

import numpy as np
import pytest
import serial
from sensor_masks import pack_sensors

from devices.device import LinkLost, MotorCommand
from devices.protocol import messages as m
from devices.protocol.framing import Deframer, frame
from devices.robots.deadline import wait_readable
from devices.robots.emulator import BITS_PER_BYTE, Emulator
from devices.robots.endpoint import RobotEndpoint
from devices.transports.mock import InMemoryPort
from devices.transports.serial import SerialDevice
from devices.transports.serial_link import SerialLink, port_fd
from devices.world.sim.batch import BatchSim
from devices.world.sim_device import SimDevice
from devices.world.tracks import resolve_track

TRACK = resolve_track("paper-train")


def reference_frame(r, seq):
    """SensorFrame fields the way BatchSim's readings convert to the wire."""
    f32 = lambda a: float(np.float32(a[0]))
    truth = (f32(r.x), f32(r.y), f32(r.heading), f32(r.progress_m), f32(r.off_track_m))
    markers = int(r.markers[0, 0]) | (int(r.markers[0, 1]) << 1)
    return seq, round(float(r.t_s[0]) * 1e6) / 1e6, pack_sensors(r.sensors[0]), markers, truth


@pytest.mark.parametrize("reverse", [False, True])
def test_sim_device_steps_like_batch_sim(profile, reverse):
    dev = SimDevice(profile, TRACK)
    dev.open()
    ref = BatchSim(profile, TRACK, n=1, seed=0)
    ref.reseed(0, 11)
    first = dev.start_episode(reverse, 11)
    r = ref.reset(np.ones(1, bool), np.array([reverse]))
    got = lambda f: (
        f.seq,
        f.t_s,
        f.sensors,
        f.markers,
        (f.truth.x, f.truth.y, f.truth.heading, f.truth.progress_m, f.truth.off_track_m),
    )
    assert got(first) == reference_frame(r, 0)
    rng = np.random.default_rng(3)
    seen_line = 0
    for k in range(1, 400):
        left, right = (float(v) for v in rng.uniform(-0.2, 1.0, 2))
        f = dev.exchange(MotorCommand(k, left, right))
        r = ref.step(np.array([left]), np.array([right]))
        assert got(f) == reference_frame(r, k)
        seen_line += f.sensors != 0
    assert seen_line > 0  # the comparison covered frames that see the line


def pty_pair():
    master, slave = os.openpty()
    tty.setraw(slave)
    port = serial.serial_for_url(os.ttyname(slave), baudrate=115200, timeout=0.002)
    return master, slave, port


def test_serial_link_reads_and_writes_a_pty_through_its_descriptor():
    master, slave, port = pty_pair()
    try:
        link = SerialLink(port, "pty")
        assert link.fd == port.fileno()
        link.send(m.Command(1, 10000, 7000, 1))
        assert os.read(master, 100) == frame(m.Command(1, 10000, 7000, 1))
        sensor = m.Sensor(1, 10000, 0x3C000, 0, 1, 1, (1.0, 2.0, 3.0, 4.0, 5.0))
        wire = frame(sensor) + frame(m.Heartbeat(2, 5, 0, 0, 0))
        os.write(master, wire[:7])  # a frame split across reads
        assert link.receive(0.05) == []
        os.write(master, wire[7:])
        got = link.receive(0.5)
        got += link.receive(0.5) if len(got) == 1 else []
        assert got == [sensor, m.Heartbeat(2, 5, 0, 0, 0)]
        assert link.stats.bytes_in == len(wire) and link.stats.bytes_out == 13
    finally:
        port.close()
        os.close(slave)
        os.close(master)


def test_serial_link_reports_a_vanished_pty_as_link_lost():
    master, slave, port = pty_pair()
    link = SerialLink(port, "pty")
    os.close(slave)
    os.close(master)  # the far end is gone
    try:
        with pytest.raises(LinkLost):
            link.receive(0.5)
    finally:
        port.close()


def test_ports_without_a_descriptor_use_the_port_itself(profile):
    assert port_fd(InMemoryPort(RobotEndpoint(SimDevice(profile, TRACK)))) is None
    assert port_fd(serial.serial_for_url("loop://")) is None


def test_wait_readable_returns_at_data_or_at_the_deadline():
    r, w = os.pipe()
    try:
        deadline = time.monotonic() + 0.02
        assert wait_readable(r, deadline) is False
        assert time.monotonic() >= deadline
        assert wait_readable(r, time.monotonic() - 1.0) is False  # past: checks once
        os.write(w, b"x")
        assert wait_readable(r, time.monotonic() + 10.0) is True
        assert wait_readable(r, time.monotonic() - 1.0) is True
    finally:
        os.close(r)
        os.close(w)


def test_paced_lockstep_holds_each_answer_for_both_frames_line_time(profile):
    baud = 38400  # slow: the line time (14 ms) dwarfs everything else,
    # and stays under the bench's 30 ms resend time
    emu = Emulator(RobotEndpoint(SimDevice(profile, TRACK)), "pty", baud)
    name = emu.start()
    dev = SerialDevice(name[len("serial:") :])
    try:
        dev.open()
        dev.start_episode(False, 5)
        line_s = (len(frame(m.Command(1, 0, 0, 0))) + 41) * BITS_PER_BYTE / baud
        for k in range(3):
            sent = time.monotonic()
            f = dev.exchange(MotorCommand(k + 1, 0.5, 0.5))
            assert time.monotonic() - sent >= line_s
            assert f.truth is not None and f.t_s == pytest.approx((k + 1) * profile.ts_s)
        assert dev.loop.resends == 0
    finally:
        dev.stop()
        dev.close()
        emu.stop()


def test_emulator_never_blocks_on_a_bench_that_stopped_reading(profile):
    emu = Emulator(RobotEndpoint(SimDevice(profile, TRACK)), "pty")
    emu.open()
    writer = threading.Thread(target=lambda: [emu._write(b"\x01" * 4096) for _ in range(64)])
    writer.start()
    writer.join(timeout=10)
    try:
        assert not writer.is_alive()  # 256 KiB into a pty nobody reads: dropped, not waited on
        # and the robot still hears the bench
        os.write(emu._slave, frame(m.Hello(1)))
        assert wait_readable(emu.fd, time.monotonic() + 1.0)
        d = Deframer()
        assert d.feed(os.read(emu.fd, 100)) == [m.Hello(1)]
    finally:
        emu.stop()
