import json
import signal
import subprocess
import sys
import time

import pytest
from conftest import eventually

from devices.device import LinkLost, MotorCommand, ProtocolViolation
from devices.protocol import messages as m
from devices.protocol.framing import Deframer, frame
from devices.robots.emulator import Emulator
from devices.robots.endpoint import WATCHDOG_S, Faults, RobotEndpoint
from devices.transports import registry as transports
from devices.transports.mock import mock_device
from devices.transports.serial import SerialDevice
from devices.world.sim_device import SimDevice
from devices.world.tracks import resolve_track
from hil.cli import main
from hil.controllers.pd import make_pd
from hil.eval.episode import run_episode
from hil.eval.tries import evaluate, on_device
from hil.rules import ArrayGeometry, EpisodeRules

TRACK = resolve_track("paper-train")
NO_FAULTS = Faults()  # a frozen record: one default for every emulator


@pytest.fixture
def emulator(profile):
    started = []

    def start(transport="pty", lockstep=True, faults=NO_FAULTS, baud=None):
        robot = RobotEndpoint(SimDevice(profile, TRACK), lockstep=lockstep, faults=faults)
        emu = Emulator(robot, transport, baud)
        name = emu.start()
        started.append(emu)
        return emu, name

    yield start
    for emu in started:
        emu.stop()


def tries(capsys, device, *extra):
    """hil eval on the robot of the `emulator` fixture (the `profile` fixture's, paper)."""
    assert (
        main(
            [
                "eval",
                "--tries",
                "3",
                "--track",
                "paper-train",
                "--json",
                "--device",
                device,
                "--robot",
                "paper",
                *extra,
            ]
        )
        == 0
    )
    doc = json.loads(capsys.readouterr().out)
    return doc["tries"], doc


def test_lockstep_over_a_real_pty_gives_the_simulators_scores(emulator, capsys):
    _, name = emulator("pty")
    assert name.startswith("serial:/dev/pts/")
    over_wire, _ = tries(capsys, name, "--seed", "4")
    in_process, _ = tries(capsys, "sim", "--seed", "4")
    assert over_wire == in_process
    assert all(t["end"] == "complete" for t in over_wire)


def test_hil_eval_serves_the_emulator_itself_with_device_emulator(capsys):
    over_wire, doc = tries(capsys, "emulator", "--seed", "4")
    in_process, _ = tries(capsys, "sim", "--seed", "4")
    assert over_wire == in_process and doc["device"] == "emulator"
    import threading

    assert not [t for t in threading.enumerate() if t.name == "hil-emulator"]  # ended with eval


def test_a_robot_this_process_serves_is_lost_after_2_s_not_250_ms(profile):
    """The emulator behind --device emulator is a thread of the bench's own
    process: a 250 ms silence there is the process stalled, not the robot gone."""
    served = transports.make("emulator", profile, TRACK)
    try:
        served.open()
        assert served.device.link_timeout_s == 2.0
    finally:
        served.close()
    assert SerialDevice("/dev/ttyUSB9").link_timeout_s == 0.25  # a robot on a wire: 250 ms


def test_tcp_transport(emulator, capsys):
    _, name = emulator("tcp:0")
    assert name.startswith("serial:socket://127.0.0.1:")
    over_wire, _ = tries(capsys, name)
    assert over_wire == tries(capsys, "sim")[0]


def test_a_bad_line_is_survived_and_counted(emulator, capsys, profile):
    emu, name = emulator(
        "pty", faults=Faults(bit_error_rate=2e-4, drop=0.02, duplicate=0.02, seed=3)
    )
    dev = SerialDevice(name[len("serial:") :])
    dev.open()
    rules = EpisodeRules.for_run(TRACK, profile)
    bad = run_episode(dev, make_pd(profile.ts_s), rules, ArrayGeometry.of(profile), False, 1, "")
    sim = SimDevice(profile, TRACK)
    sim.open()
    good = run_episode(sim, make_pd(profile.ts_s), rules, ArrayGeometry.of(profile), False, 1, "")
    assert (bad.segments, bad.time_s, bad.score, bad.end) == (
        good.segments,
        good.time_s,
        good.score,
        good.end,
    )
    s = dev.link.stats
    assert s.duplicates > 0 and s.crc_errors + s.cobs_errors > 0 and dev.loop.resends > 0
    dev.close()


def test_a_peer_that_vanishes_mid_episode(emulator, profile):
    emu, name = emulator("pty", faults=Faults(vanish_after_frames=100))
    dev = SerialDevice(name[len("serial:") :])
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
    assert res.end == "link-lost" and "no sensor frame for 250 ms" in res.detail
    assert res.steps == 99  # 100 frames: the first, then 99 answers
    # the bench commanded a stop on its way out, and the robot took it
    assert eventually(lambda: not emu.robot.in_episode and emu.robot.duty == (0.0, 0.0), 10)
    dev.close()


def test_a_port_that_goes_away(emulator, profile):
    emu, name = emulator("pty")
    dev = SerialDevice(name[len("serial:") :])
    dev.open()
    dev.start_episode(False, 0)
    emu.stop()  # the far side of the pty is gone
    with pytest.raises(
        LinkLost, match=r"serial:/dev/pts/\d+: (read|write) failed.*Input/output error"
    ):
        for k in range(50):
            dev.exchange(MotorCommand(k, 0.5, 0.5))
    dev.stop()  # safe on a dead link
    dev.close()


def test_device_watchdog_zeroes_the_motors(profile):
    robot = RobotEndpoint(SimDevice(profile, TRACK))
    t = 100.0
    for msg in (m.Hello(1), m.EpisodeStart(2, False, 0), m.Command(3, 10000, 10000, 0)):
        robot.receive(frame(msg), t)
    assert robot.duty == (1.0, 1.0)
    robot.poll(t + WATCHDOG_S / 2)
    assert robot.duty == (1.0, 1.0)
    robot.poll(t + WATCHDOG_S + 0.01)
    assert robot.duty == (0.0, 0.0) and robot.watchdog_trips == 1
    sent = Deframer().feed(robot.due(t + 1))
    assert any(isinstance(x, m.Error) and x.code == m.ERR_WATCHDOG for x in sent)
    assert robot.device.sim.w_left[0] == 0


@pytest.mark.parametrize("scenario", ["ok", "noisy", "garbage", "truncated"])
def test_mock_links_that_still_work(scenario, profile):
    dev = mock_device(scenario, profile, TRACK)
    dev.open()
    rules = EpisodeRules.for_run(TRACK, profile)
    res = evaluate(
        on_device(dev, make_pd(profile.ts_s), rules, ArrayGeometry.of(profile)), TRACK, rules, 2, 0
    )
    assert [r.end for r in res] == ["complete", "complete"]
    dev.close()


@pytest.mark.parametrize(
    "scenario, error, message",
    [
        ("wrong-version", ProtocolViolation, "INFO says protocol version 99; this bench speaks 1"),
        ("silent", LinkLost, "no answer to hello after 3 tries"),
    ],
)
def test_mock_peers_that_fail_the_hello(scenario, error, message, profile):
    with pytest.raises(error, match=message):
        mock_device(scenario, profile, TRACK).open()


def test_mock_disconnect_ends_the_run_with_link_lost(capsys):
    code = main(["eval", "--tries", "2", "--device", "mock:disconnect:0.02"])
    out, err = capsys.readouterr()
    assert code == 1
    assert "link-lost" in out and "try 1 ended link-lost: mock:disconnect:0.02:" in err


def test_realtime_mode_reports_loop_statistics(emulator, profile):
    _, name = emulator("pty", lockstep=False)
    dev = SerialDevice(name[len("serial:") :])
    dev.open()
    assert not dev.lockstep
    res = run_episode(
        dev,
        make_pd(profile.ts_s),
        EpisodeRules.for_run(TRACK, profile),
        ArrayGeometry.of(profile),
        False,
        0,
        "",
    )
    stats = dev.loop.summary()
    # the robot drove on its own clock; timings are measured (benchmarks/link_loop.py),
    # not asserted here: the figures are present and consistent
    assert res.segments > 0 and res.end in ("complete", "line-lost")
    assert stats["frames"] == res.steps + 1
    assert len(dev.loop.rtt_s) + stats["missed_deadlines"] == res.steps
    assert 0 < stats["rtt_p50_ms"] <= stats["rtt_p99_ms"]
    assert stats["rate_hz"] > 0
    dev.close()


def test_sigterm_stops_the_robot_before_exit(emulator):
    emu, name = emulator("pty", lockstep=False)
    proc = subprocess.Popen(
        [sys.executable, "-m", "hil", "eval", "--device", name, "--track", "paper-train"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    deadline = time.time() + 60
    # wait until the bench drives (a fresh install compiles its kernels first)
    while not (emu.robot.in_episode and emu.robot.duty != (0.0, 0.0)) and time.time() < deadline:
        time.sleep(0.02)
    assert emu.robot.in_episode and emu.robot.duty != (0.0, 0.0)
    time.sleep(0.2)
    trips = emu.robot.watchdog_trips
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=10) == 130
    # the emulator's thread may still be reading the bench's last bytes
    assert eventually(lambda: not emu.robot.in_episode and emu.robot.duty == (0.0, 0.0), 10)
    assert emu.robot.watchdog_trips == trips  # stopped by the bench, not by the watchdog


def test_ports_lists_what_pyserial_finds(capsys):
    assert main(["ports", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert all({"device", "description", "hwid"} <= set(r) for r in rows)


def test_the_mock_runs_in_virtual_time_so_a_scenario_repeats_exactly(profile):
    from devices.transports.mock import BYTE_S

    def run():
        dev = mock_device("truncated", profile, TRACK)
        dev.open()
        rules = EpisodeRules.for_run(TRACK, profile)
        res = evaluate(
            on_device(dev, make_pd(profile.ts_s), rules, ArrayGeometry.of(profile)),
            TRACK,
            rules,
            2,
            0,
        )
        dev.close()
        return [r.as_dict() for r in res], dev.loop.resends, dev.link.stats.as_dict(), dev.now()

    first, second = run(), run()
    assert first == second  # the same resends, counters and times
    results, resends, stats, elapsed = first
    assert resends > 0 and stats["malformed"] + stats["crc_errors"] + stats["cobs_errors"] > 0
    # virtual time passes as the bench's bytes cross the line and as it waits
    assert elapsed >= stats["bytes_out"] * BYTE_S


def test_quantize_one_is_quantize_duty_for_one_value():
    import numpy as np

    from devices.device import quantize_duty, quantize_one

    # every half step of 1e-4 (the ties round to even), out of range and beyond
    values = np.concatenate(
        [
            np.arange(-10001, 10002) / 1e4 + 0.5e-4,
            np.linspace(-3, 3, 1001),
            [0.0, -0.0, 1.0, -1.0, 0.12345, -0.98765],
        ]
    )
    ours = np.array([quantize_one(float(v)) for v in values])
    assert np.array_equal(ours, quantize_duty(values))
    assert quantize_one(float("nan")) != quantize_one(float("nan"))
