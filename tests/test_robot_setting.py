"""A robot whose hello names a track or robot profile other than the bench's
is refused with one line naming both and the option that fits
(devices/transports/identity.py, hil.eval.tries.check_fits_profile); and
the commands that reach a robot share one default track. Over a real pty to
the emulator, as `hil emulate` serves it."""

import json

import pytest

from devices.device import DeviceInfo, ProtocolViolation
from devices.robots.emulator import Emulator
from devices.transports.emulator import emulated_robot
from devices.transports.identity import IDENTITY_BYTES, identity_naming, named
from devices.world.profiles import resolve_profile
from devices.world.tracks import resolve_track
from hil.cli import build_parser, main
from hil.eval.tries import check_fits_profile
from hil.options.arguments import DEFAULT_TRACK, TRAINING_TRACK, training_track


def test_the_emulators_identity_names_its_robot_and_track_and_reads_back():
    text = identity_naming("hil emulator", "paper-real", "paper-complex", "lockstep")
    assert text == "hil emulator: robot paper-real, track paper-complex, lockstep"
    assert named(text) == {"robot": "paper-real", "track": "paper-complex"}
    assert named("hil-robot atmega64 firmware 1.0") == {}  # the firmware names neither
    assert named("mock robot (mock:ok)") == {}
    assert named("simulator: robot paper, track oval, exact kinematics") == {
        "robot": "paper",
        "track": "oval",
    }


def test_a_name_that_would_not_read_back_whole_is_left_out():
    long = "a-course-whose-name-is-rather-long-for-a-hello"
    text = identity_naming("hil emulator", "paper-real", long, "lockstep")
    assert len(text.encode()) <= IDENTITY_BYTES
    assert named(text) == {"robot": "paper-real"}  # no track, rather than a cut one
    assert named(identity_naming("hil emulator", "mine, v2", "paper-train", "realtime")) == {
        "track": "paper-train"
    }


def info_naming(profile, robot: str, track: str) -> DeviceInfo:
    return DeviceInfo(
        "serial",
        identity_naming("hil emulator", robot, track, "lockstep"),
        profile.sensor_count,
        profile.ts_s,
        False,
    )


def test_another_track_or_profile_is_refused_naming_both_and_the_option(profile):
    train, complex_ = resolve_track("paper-train"), resolve_track("paper-complex")
    with pytest.raises(ProtocolViolation) as exc:
        check_fits_profile(info_naming(profile, profile.name, "paper-complex"), profile, train)
    assert str(exc.value) == (
        "the robot's hello names the track paper-complex, and the bench's"
        " --track is paper-train: pass --track paper-complex"
    )
    other = "paper-real" if profile.name == "paper" else "paper"
    with pytest.raises(ProtocolViolation) as exc:
        check_fits_profile(info_naming(profile, other, "paper-train"), profile, train)
    assert str(exc.value) == (
        f"the robot's hello names the robot profile {other}, and the bench"
        f" uses {profile.name}: pass --robot {other}"
    )
    with pytest.raises(
        ProtocolViolation, match="pass --track the file that the robot's my-course was loaded from"
    ):
        check_fits_profile(info_naming(profile, profile.name, "my-course"), profile, complex_)
    check_fits_profile(info_naming(profile, profile.name, "paper-train"), profile, train)


@pytest.fixture
def emulator():
    """hil emulate's robot (paper-real on paper-complex, the defaults) on a real pty."""
    emu = Emulator(
        emulated_robot(resolve_profile("paper-real"), resolve_track(DEFAULT_TRACK), "lockstep"),
        "pty",
    )
    device = emu.start()
    yield device
    emu.stop()


def test_hil_eval_refuses_the_emulator_on_another_track_in_one_line(emulator, capsys):
    assert main(["eval", "--device", emulator, "--track", "paper-train", "--no-log"]) == 1
    out, err = capsys.readouterr()
    assert err == (
        "hil eval: device error: the robot's hello names the track paper-complex,"
        " and the bench's --track is paper-train: pass --track paper-complex\n"
    )


def test_hil_train_on_a_device_refuses_it_too(emulator, capsys, tmp_path):
    assert (
        main(
            [
                "train",
                "--controller",
                "sa-mimo",
                "--device",
                emulator,
                "--robot",
                "paper",
                "--episodes",
                "1",
                "--out",
                str(tmp_path / "a.npz"),
                "--no-log",
            ]
        )
        == 1
    )
    err = capsys.readouterr().err.splitlines()
    assert err[-1] == (
        "hil train: device error: the robot's hello names the robot profile"
        " paper-real, and the bench uses paper: pass --robot paper-real"
    )
    assert not (tmp_path / "a.npz").exists()


def test_with_the_defaults_the_bench_and_the_emulator_agree(emulator, capsys):
    assert main(["eval", "--device", emulator, "--tries", "1", "--json", "--no-log"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["track"] == DEFAULT_TRACK and doc["tries"][0]["end"] == "complete"


def test_every_command_that_reaches_a_robot_defaults_to_one_track():
    parser = build_parser()
    for argv in (["eval"], ["emulate"], ["tui"], ["fil"], ["check-robot", "--device", "sim"]):
        assert parser.parse_args(argv).track == DEFAULT_TRACK, argv
    train = ["train", "--controller", "sa-mimo"]
    assert training_track(parser.parse_args([*train, "--device", "emulator"])) == DEFAULT_TRACK
    assert training_track(parser.parse_args(train)) == TRAINING_TRACK  # the batched simulator
    assert training_track(parser.parse_args([*train, "--track", "x.toml"])) == "x.toml"
