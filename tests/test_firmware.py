"""The reference firmware (devices/firmware/) on simavr: the protocol, the
watchdog, resynchronisation, and five tries in the loop against the
simulator's scores. Needs gcc-avr, avr-libc, libsimavr-dev and libelf-dev
(`.ci/run` installs them)."""

from __future__ import annotations

import json
import random
import signal
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from devices.protocol import cobs, messages as m
from devices.protocol.framing import Deframer, crc16, frame
from devices.robots.fil import board
from devices.robots.fil.build import build
from devices.robots.fil.loop import FirmwareLoop
from devices.robots.fil.rig import Rig
from hil.cli import main
from hil.options import setup
from logs.reader import read_log

pytestmark = pytest.mark.firmware  # needs the AVR toolchain and simavr (pyproject.toml)

TS = 160_000  # cycles in 10 ms at 16 MHz


def symbol_address(elf: Path, name: str) -> int:
    """Data-space address of a variable in the firmware (avr-nm's 0x800000
    offset removed), to read the firmware's own counters."""
    done = subprocess.run(["avr-nm", str(elf)], capture_output=True, text=True, check=True)
    for line in done.stdout.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == name:
            return int(parts[0], 16) - 0x800000
    raise KeyError(f"{elf.name} has no symbol '{name}'")


@pytest.fixture(scope="module")
def firmware():
    return build()


@pytest.fixture()
def rig(firmware):
    profile, track = setup.robot("paper", None), setup.track("paper-train")
    r = Rig(firmware, profile, track)
    yield r
    r.close()


class Wire:
    """The bench's end of USART0, without a pty: bytes in, messages out."""

    def __init__(self, rig: Rig) -> None:
        self.rig, self.seq, self.deframer = rig, 0, Deframer()

    def send(self, msg_type, *fields) -> None:
        self.seq += 1
        self.rig.h.give_rx(frame(msg_type(self.seq, *fields)))

    def run(self, seconds: float) -> list:
        """Run the chip, reading its UART every millisecond as the loop does."""
        h = self.rig.h
        end = h.cycle + h.cycles(seconds)
        received = bytearray()
        while h.cycle < end:
            self.rig.advance(min(end, h.cycle + h.cycles(0.001)))
            received += self.rig.take_tx()[0]
        return self.deframer.feed(bytes(received))


def start_episode(rig: Rig, wire: Wire) -> list:
    wire.send(m.Hello)
    wire.send(m.EpisodeStart, False, 3)
    rig.start(False, 3)
    return wire.run(0.1)


def test_hello_answers_info_and_a_wrong_version_an_error(rig):
    wire = Wire(rig)
    wire.send(m.Hello)
    info = [x for x in wire.run(0.02) if isinstance(x, m.Info)]
    assert info == [
        m.Info(info[0].seq, 1, 32, 10_000, m.CAP_OPERATOR, "hil-robot atmega64 firmware 1.0")
    ]
    wire.send(m.Hello, 2)
    errors = [x for x in wire.run(0.02) if isinstance(x, m.Error)]
    assert [e.code for e in errors] == [m.ERR_VERSION]


def test_episode_waits_for_the_button_then_samples_every_ts(rig):
    wire = Wire(rig)
    wire.send(m.Hello)
    wire.send(m.EpisodeStart, False, 3)
    before = wire.run(0.015)  # the operator presses 20 ms after "start"
    assert not any(isinstance(x, (m.EpisodeReady, m.Sensor)) for x in before)
    rig.start(False, 3)
    got = wire.run(0.1)
    sensors = [x for x in got if isinstance(x, m.Sensor)]
    ready = next(i for i, x in enumerate(got) if isinstance(x, m.EpisodeReady))
    assert ready < got.index(sensors[0])
    assert [s.sample for s in sensors] == list(range(len(sensors)))
    assert [s.time_us for s in sensors] == [10_000 * k for k in range(len(sensors))]
    assert all(s.cmd_seq == 0 and s.truth is None for s in sensors)
    # the world's first reading is on the pins: the line under the middle sensors
    assert sensors[0].sensors == rig.world.device.start_episode(False, 3).sensors


def test_a_command_drives_the_pwm_pins_and_the_watchdog_zeroes_them(rig):
    wire = Wire(rig)
    start_episode(rig, wire)
    wire.send(m.Command, 9000, -2500, 0)
    wire.run(0.005)
    applied = rig.h.cycle
    assert board.motor_duties(rig.h) == (0.9, -0.25)
    # fast PWM is high for OCR + 1 counts of TOP + 1 = 10000: 9000 counts take OCR 8999
    assert (rig.h.peek16(board.OCR1A), rig.h.peek16(board.OCR1B)) == (8999, 2499)
    assert rig.h.peek(board.PORTG) >> board.DIR_RIGHT_BIT & 1  # right motor in reverse
    # the bench falls silent: 200 ms after the command both outputs are off
    wire.run(0.19)
    assert board.motor_duties(rig.h) == (0.9, -0.25)
    got = wire.run(0.02)
    assert board.motor_duties(rig.h) == (0.0, 0.0)
    assert [x.code for x in got if isinstance(x, m.Error)] == [m.ERR_WATCHDOG]
    # not a zero-width pulse train: the timer no longer drives either pin, both pins low
    assert rig.h.peek(board.TCCR1A) >> board.COM1B_SHIFT & 0xF == 0
    assert rig.h.peek(board.PORTB) >> board.PWM_LEFT_BIT & 3 == 0
    trips = rig.h.peek16(symbol_address(rig.elf, "watchdog_trips"))
    assert trips == 1 and rig.h.cycle - applied > 0.2 * 16e6
    # the next command drives the motors again
    wire.send(m.Command, 5000, 5000, 0)
    wire.run(0.005)
    assert board.motor_duties(rig.h) == (0.5, 0.5)


def test_garbage_and_damaged_frames_are_counted_and_the_firmware_resynchronises(rig):
    wire = Wire(rig)
    wire.send(m.Hello)
    wire.run(0.01)
    rnd = random.Random(7)
    good = frame(m.Hello(wire.seq + 1))
    damaged = bytearray(good)
    damaged[5] ^= 0x10  # a bit error in the CRC: a mismatch
    garbage = bytes(rnd.randrange(1, 256) for _ in range(40)) + b"\x00"  # not COBS at all
    overlong = bytes(rnd.randrange(1, 256) for _ in range(300)) + b"\x00"  # an overrun
    payload = m.encode(m.Command(wire.seq + 1, 0, 0, 0))[:4]  # truncated body
    truncated = cobs.encode(payload + struct.pack("<H", crc16(payload))) + b"\x00"
    for chunk in (bytes(damaged), garbage, overlong, truncated):
        rig.h.give_rx(chunk)
    wire.run(0.1)
    wire.seq += 1  # the damaged HELLO's number is spent
    wire.send(m.Hello)
    answers = wire.run(0.02)
    assert any(isinstance(x, m.Info) for x in answers)  # in step again after all that
    crc, cobs_errors, overruns, malformed = struct.unpack(
        "<4H", bytes(rig.h.peek(symbol_address(rig.elf, "errors") + i) for i in range(8))
    )
    assert (crc, cobs_errors, overruns, malformed) == (
        1,
        1,
        1,
        1,
    )  # the tail of an overrun is skipped
    heartbeat = [x for x in wire.run(0.6) if isinstance(x, m.Heartbeat)]
    assert heartbeat and heartbeat[-1].crc_errors == 1


def test_a_command_outside_an_episode_is_refused(rig):
    wire = Wire(rig)
    wire.send(m.Hello)
    wire.send(m.Command, 5000, 5000, 0)
    errors = [x for x in wire.run(0.02) if isinstance(x, m.Error)]
    assert [e.code for e in errors] == [m.ERR_BAD_STATE]
    assert board.motor_duties(rig.h) == (0.0, 0.0)


def test_five_tries_over_a_pty_score_exactly_as_the_simulator(firmware, capsys):
    profile, track = setup.robot("paper", None), setup.track("paper-train")
    loop = FirmwareLoop(firmware, profile, track)
    device = loop.start()
    try:
        assert (
            main(
                [
                    "eval",
                    "--device",
                    device,
                    "--track",
                    "paper-train",
                    "--seed",
                    "4",
                    "--robot",
                    "paper",
                    "--json",
                    "--no-log",
                ]
            )
            == 0
        )
        on_firmware = json.loads(capsys.readouterr().out)
    finally:
        loop.stop()
        report = loop.report()
    # the firmware sends no ground truth, so its tries are judged by the markers
    assert (
        main(
            [
                "eval",
                "--track",
                "paper-train",
                "--seed",
                "4",
                "--json",
                "--no-log",
                "--robot",
                "paper",
                "--judge",
                "markers",
            ]
        )
        == 0
    )
    on_sim = json.loads(capsys.readouterr().out)
    keys = ("score", "segments", "time_s", "end", "direction", "steps")
    assert [{k: t[k] for k in keys} for t in on_firmware["tries"]] == [
        {k: t[k] for k in keys} for t in on_sim["tries"]
    ]
    assert all(t["end"] == "complete" for t in on_sim["tries"])
    # every sample answered within the virtual clock's hold, well inside Ts/2
    assert report["hold_timeouts"] == 0
    assert report["sample_to_sent_us_max"] < 5000
    assert 0 < report["cpu_busy_max"] < 0.5


def test_the_timing_figures_are_in_simulated_cycles(rig):
    wire = Wire(rig)
    start_episode(rig, wire)
    for _ in range(20):
        wire.send(m.Command, 5000, 5000, 0)
        wire.run(0.01)
    t = rig.timing.summary(rig.h.frequency)
    # 21-byte SENSOR frames at simavr's 93 us a byte: about 2 ms from sample to last bit
    assert 1800 < t["sample_to_sent_us_p50"] < 2600
    assert t["sample_to_queued_us_max"] < t["sample_to_sent_us_p50"]
    assert np.isfinite(t["cpu_busy_p50"])


def test_hil_fil_prints_its_device_first_and_ends_cleanly_on_sigterm(firmware, tmp_path):
    log = tmp_path / "fil.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hil", "fil", "--track", "paper-train", "--log", str(log)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        device = proc.stdout.readline().strip()
        assert device.startswith("serial:/dev/")
        bench = subprocess.run(
            [
                sys.executable,
                "-m",
                "hil",
                "eval",
                "--device",
                device,
                "--track",
                "paper-train",
                "--tries",
                "1",
                "--json",
                "--no-log",
            ],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        assert bench.returncode == 0, bench.stderr
        assert json.loads(bench.stdout)["tries"][0]["end"] == "complete"
    finally:
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0
    report = json.loads(err.strip().splitlines()[-1].removeprefix("hil fil: "))
    assert report["samples"] >= 500 and report["hold_timeouts"] == 0
    # the robot's side of the link is in the log, byte for byte
    contents = read_log(log)
    assert contents.complete
    assert {w["direction"] for w in contents.topic("/wire")} == {"rx", "tx"}
    assert contents.metadata["run"]["command"] == "fil"
    wire_check = subprocess.run(
        [sys.executable, "-m", "hil", "replay", str(log), "--wire"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert wire_check.returncode == 0 and "the raw bytes agree" in wire_check.stdout
    episodes = subprocess.run(
        [sys.executable, "-m", "hil", "replay", str(log)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert episodes.returncode == 2 and "robot's side (fil)" in episodes.stderr


def test_a_repeated_start_is_ignored_while_waiting_and_restarts_an_unanswered_episode(rig):
    wire = Wire(rig)
    wire.send(m.Hello)
    wire.send(m.EpisodeStart, False, 3)
    wire.run(0.005)
    wire.send(m.EpisodeStart, False, 3)  # the host's repeat, while the robot waits
    rig.start(False, 3)
    got = wire.run(0.06)
    assert sum(isinstance(x, m.EpisodeReady) for x in got) == 1
    # our READY crossed another repeat on the wire: nothing has moved, start over at 0
    wire.send(m.EpisodeStart, False, 3)
    got = wire.run(0.035)
    ready = [i for i, x in enumerate(got) if isinstance(x, m.EpisodeReady)]
    assert len(ready) == 1
    after = [x for x in got[ready[0] :] if isinstance(x, m.Sensor)]
    assert [x.sample for x in after][:3] == [0, 1, 2]
    assert after[0].time_us == 0
    # once a command has been applied, a START ends the episode and waits for the button
    wire.send(m.Command, 5000, 5000, 0)
    wire.run(0.005)
    wire.send(m.EpisodeStart, False, 3)
    wire.run(0.005)
    assert board.motor_duties(rig.h) == (0.0, 0.0)
    assert not any(isinstance(x, m.Sensor) for x in wire.run(0.05))


def test_the_hosts_sequence_gaps_and_unknown_types_are_counted(rig):
    wire = Wire(rig)
    wire.send(m.Hello)
    wire.seq += 4  # four host messages lost on the way
    wire.send(m.Stop)
    wire.seq -= 1  # and an old one arriving late: dropped
    wire.send(m.Stop)
    junk = bytes([0x7E, 0x01, 0x00])  # type 0x7e does not exist
    rig.h.give_rx(cobs.encode(junk + struct.pack("<H", crc16(junk))) + b"\x00")
    got = wire.run(0.6)
    assert [e.code for e in got if isinstance(e, m.Error)] == [m.ERR_UNKNOWN_TYPE]
    beat = [x for x in got if isinstance(x, m.Heartbeat)][-1]
    assert beat.gaps == 4
    # seq_check_t on AVR (1-byte alignment): last u16, fresh u8, gaps u16, duplicates u16
    assert rig.h.peek16(symbol_address(rig.elf, "host_seq") + 5) == 1  # one duplicate


def test_the_watchdog_trips_just_after_200_ms(rig):
    wire = Wire(rig)
    start_episode(rig, wire)
    wire.send(m.Command, 4000, 4000, 0)
    h = rig.h
    while board.motor_duties(h) == (0.0, 0.0):  # the command lands
        h.run(h.cycle + 16)
    landed = h.cycle
    while board.motor_duties(h) != (0.0, 0.0):
        rig.advance(h.cycle + 160)
    assert 0.200 < h.seconds(h.cycle - landed) <= 0.2015


def test_hil_eval_serves_the_firmware_itself_with_device_firmware(firmware, capsys):
    argv = ["eval", "--track", "paper-train", "--tries", "2", "--seed", "9", "--json", "--no-log"]
    assert main(argv + ["--device", "firmware"]) == 0
    served = json.loads(capsys.readouterr().out)
    assert main(argv + ["--judge", "markers"]) == 0  # the firmware sends no ground truth
    on_sim = json.loads(capsys.readouterr().out)
    assert [t["score"] for t in served["tries"]] == [t["score"] for t in on_sim["tries"]]


@pytest.mark.parametrize("name", ["eps-miso", "sa-miso", "sa-mimo"])
def test_training_over_the_firmware_is_the_emulators_judged_by_the_markers(
    firmware, name, tmp_path, capsys
):
    """Issue 13: the firmware sends no ground truth, like a real robot; judged
    from the frames alone, the emulator in lockstep trains the same agent. The
    loop plays the operator (it presses the start button), so nobody is asked."""
    agents = {}
    for device in ("firmware", "emulator"):
        out = tmp_path / f"{device}.npz"
        assert (
            main(
                [
                    "train",
                    "--controller",
                    name,
                    "--device",
                    device,
                    "--judge",
                    "markers",
                    "--episodes",
                    "6",
                    "--seed",
                    "2",
                    "--track",
                    "paper-train",
                    "--out",
                    str(out),
                    "--no-log",
                ]
            )
            == 0
        )
        agents[device] = np.load(out)
    fw, em = agents["firmware"], agents["emulator"]
    assert np.array_equal(fw["q"], em["q"]) and np.array_equal(fw["train_rng"], em["train_rng"])
    assert (tmp_path / "firmware.csv").read_text() == (tmp_path / "emulator.csv").read_text()
    assert len(set(fw["curve_steps"])) > 2  # six different episodes
    assert "place the robot" not in capsys.readouterr().out


def test_the_firmware_keeps_every_clause_of_the_protocol(capsys):
    """hil check-robot against the reference firmware on simavr: a real-time
    robot with an operator (the loop presses its start button)."""
    assert main(["check-robot", "--device", "firmware", "--json", "--start-wait", "10"]) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert "start button" not in captured.err  # no one is asked: the loop presses it
    outcomes = {c["clause"]: c["outcome"] for c in doc["clauses"]}
    assert doc["broken"] == 0 and doc["kept"] == 7
    assert (
        outcomes["answers a resent COMMAND with its latest SENSOR, not a second step"]
        == "not applicable"
    )
