"""Bad command-line values: exit status 2 and one line naming the option and the problem."""

import pytest
from cli_output import error_lines

from devices.robots.emulator import tcp_port
from devices.transports.mock import scenario_faults
from devices.transports.serial import MAX_BAUD, parse_serial
from hil.cli import build_parser, main
from hil.options import setup

HUGE = "99999999999999999999"


def fails(capsys, argv) -> str:
    """stderr of a run that must exit 2 with one line and no traceback."""
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own checks exit directly
        code = exc.code
    out, err = capsys.readouterr()
    assert code == 2 and out == "", err
    assert len(error_lines(err)) == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize(
    "argv, message",
    [
        (["eval", "--tries", HUGE], f"argument --tries: expected at most 100000, got {HUGE}"),
        (["fil", "--tries", "100001"], "argument --tries: expected at most 100000, got 100001"),
        (
            ["train", "--controller", "sa-mimo", "--episodes", HUGE],
            f"argument --episodes: expected at most 1000000, got {HUGE}",
        ),
        (["tui", "--episodes", "1000001"], "argument --episodes: expected at most 1000000"),
        (
            ["train", "--controller", "sa-mimo", "--buckets", "100000000000"],
            "argument --buckets: expected at most 400, got 100000000000",
        ),
        (
            ["retrain", "a.mcap", "--controller", "sa-mimo", "--out", "a.npz", "--buckets", "401"],
            "argument --buckets: expected at most 400, got 401",
        ),
        (
            ["train", "--controller", "sa-mimo", "--seeds", "99999999999"],
            "argument --seeds: expected at most 1000, got 99999999999",
        ),
        (["reproduce", "--seeds", "1001"], "argument --seeds: expected at most 1000, got 1001"),
        (
            [
                "retrain",
                "a.mcap",
                "--controller",
                "sa-mimo",
                "--out",
                "a.npz",
                "--sweeps",
                "100001",
            ],
            "argument --sweeps: expected at most 100000, got 100001",
        ),
        (
            ["emulate", "--baud", "10000001"],
            "argument --baud: expected at most 10000000, got 10000001",
        ),
        (["fil", "--pwm-top", "65535"], "argument --pwm-top: expected at most 65534, got 65535"),
        # the messages for small and malformed counts are unchanged
        (
            ["train", "--controller", "sa-mimo", "--seeds", "0"],
            "argument --seeds: expected at least 1, got 0",
        ),
        (["fil", "--pwm-top", "-3"], "argument --pwm-top: expected at least 1, got -3"),
        (["emulate", "--baud", "fast"], "argument --baud: expected a whole number, got 'fast'"),
    ],
)
def test_counts_have_upper_bounds(capsys, argv, message):
    assert message in fails(capsys, argv)


def test_train_refuses_a_batch_whose_curves_would_not_fit(capsys):
    err = fails(
        capsys, ["train", "--controller", "sa-mimo", "--seeds", "1000", "--episodes", "10001"]
    )
    assert (
        "hil train: error: --seeds 1000 x --episodes 10001 = 10,001,000 episodes: expected at most"
        " 10,000,000 (the learning curves are held in memory)" in err
    )


def test_reproduce_counts_every_learner_in_the_batch(capsys):
    err = fails(capsys, ["reproduce", "--seeds", "1000", "--episodes", "2001"])
    assert "hil reproduce: error: 5 learners x --seeds 1000 x --episodes 2001" in err
    assert "(the learning curves are held in memory)" in err


def test_train_refuses_a_batch_whose_q_tables_would_not_fit(capsys):
    err = fails(
        capsys,
        ["train", "--controller", "sa-mimo", "--seeds", "15", "--buckets", "400", "--previous"],
    )
    assert (
        "--seeds 15 with 400 error buckets + 2 line-lost x previous frame = 161604 states:"
        " 101,810,520 Q-values, expected at most 100,000,000 (the Q-tables are held in memory)"
        in err
    )


def test_the_largest_batches_allowed_pass():
    parser = build_parser()
    for argv in (
        ["train", "--controller", "sa-mimo", "--seeds", "1000", "--episodes", "10000"],
        ["train", "--controller", "sa-mimo", "--buckets", "400", "--previous"],
        ["reproduce", "--seeds", "1000", "--episodes", "2000"],
    ):
        args = parser.parse_args(argv)
        args.check(args)


def test_setup_and_the_command_line_default_to_one_robot():
    # setup.robot(None) once gave the paper's robot while every command's
    # --robot defaulted to paper-real
    args = build_parser(with_config=False).parse_args(["eval"])
    assert args.robot == "paper-real"
    assert setup.robot(None).name == setup.robot(args.robot).name == "paper-real"
    assert setup.robot("paper").name == "paper"


@pytest.mark.parametrize("transport", ["tcp:99999", "tcp:65536", "tcp:-1", "tcp:abc", "tcp:"])
def test_a_bad_tcp_port_is_a_usage_error(capsys, transport):
    err = fails(capsys, ["emulate", "--transport", transport])
    assert f"hil emulate: error: --transport {transport}: expected a TCP port 0-65535" in err


def test_tcp_ports_in_range_parse():
    assert tcp_port("tcp:0") == 0  # any free port
    assert tcp_port("tcp:65535") == 65535


@pytest.mark.parametrize(
    "spec, message",
    [
        (
            "serial:/dev/ptmx@abc",
            (
                "bad baud rate 'abc' in serial:/dev/ptmx@abc (expected a whole number"
                " of bits per second, e.g. @115200)"
            ),
        ),
        (
            "serial:/dev/ptmx@-5",
            "bad baud rate '-5' in serial:/dev/ptmx@-5 (expected a whole number",
        ),
        ("serial:/dev/ptmx@", "bad baud rate '' in serial:/dev/ptmx@"),
        (
            "serial:/dev/ptmx@0",
            (
                "bad baud rate '0' in serial:/dev/ptmx@0 (expected 1 to 10000000 bits"
                " per second, e.g. @115200)"
            ),
        ),
        ("serial:COM3@20000000", "bad baud rate '20000000' in serial:COM3@20000000"),
    ],
)
def test_a_bad_baud_rate_is_refused(capsys, spec, message):
    assert f"argument --device: {message}" in fails(capsys, ["eval", "--device", spec])
    assert f"argument --device: {message}" in fails(capsys, ["tui", "--device", spec])


def parse_port(spec: str) -> tuple[str, int]:
    """(the URL pyserial opens, the baud rate) of 'PORT[@BAUD][?OPTIONS]'."""
    parsed = parse_serial(spec)
    return parsed.url, parsed.baud


def test_ports_still_parse():
    assert parse_port("/dev/ttyUSB0") == ("/dev/ttyUSB0", 115200)
    assert parse_port("/dev/ttyUSB0@57600") == ("/dev/ttyUSB0", 57600)
    assert parse_port("socket://127.0.0.1:5000") == ("socket://127.0.0.1:5000", 115200)
    assert parse_port("COM3") == ("COM3", 115200)
    assert parse_port("COM3@9600") == ("COM3", 9600)
    assert parse_port("socket://127.0.0.1:5000@57600") == ("socket://127.0.0.1:5000", 57600)
    assert parse_port("rfc2217://host:2217?logging=debug") == (
        "rfc2217://host:2217?logging=debug",
        115200,
    )
    assert parse_port(f"/dev/ttyUSB0@{MAX_BAUD}") == (
        "/dev/ttyUSB0",
        MAX_BAUD,
    )  # emulate's top --baud
    assert parse_port("odd@name@115200") == ("odd@name", 115200)
    with pytest.raises(ValueError):
        parse_port("/dev/ttyUSB0@１１５２００")  # digits, but not ASCII ones


@pytest.mark.parametrize(
    "scenario, message",
    [
        (
            "vanish:-1",
            (
                "mock scenario 'vanish:-1': bad parameter '-1' (expected N, a whole number of"
                " sensor frames >= 0)"
            ),
        ),
        ("vanish:2.5", "mock scenario 'vanish:2.5': bad parameter '2.5' (expected N"),
        (
            "disconnect:-1",
            (
                "mock scenario 'disconnect:-1': bad parameter '-1' (expected S, a finite"
                " number of seconds >= 0)"
            ),
        ),
        ("disconnect:nan", "mock scenario 'disconnect:nan': bad parameter 'nan' (expected S"),
        ("disconnect:inf", "mock scenario 'disconnect:inf': bad parameter 'inf' (expected S"),
        ("disconnect:-inf", "mock scenario 'disconnect:-inf': bad parameter '-inf' (expected S"),
    ],
)
def test_mock_parameters_are_checked(capsys, scenario, message):
    assert f"hil eval: error: {message}" in fails(capsys, ["eval", "--device", f"mock:{scenario}"])


def test_mock_parameters_in_range_parse():
    assert scenario_faults("vanish")[0].vanish_after_frames == 50
    assert scenario_faults("vanish:0")[0].vanish_after_frames == 0
    assert scenario_faults("disconnect:0.25")[0].disconnect_after_s == 0.25


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--latency-ms", "-5"], "argument --latency-ms: expected a finite number >= 0, got -5"),
        (["--latency-ms", "inf"], "argument --latency-ms: expected a finite number >= 0, got inf"),
        (["--latency-ms", "soon"], "argument --latency-ms: expected a number, got 'soon'"),
        (
            ["--disconnect-after", "-1"],
            "argument --disconnect-after: expected a finite number > 0, got -1",
        ),
        (
            ["--disconnect-after", "0"],
            "argument --disconnect-after: expected a finite number > 0, got 0",
        ),
        (
            ["--disconnect-after", "nan"],
            "argument --disconnect-after: expected a finite number > 0, got nan",
        ),
    ],
)
def test_emulator_faults_are_checked(capsys, argv, message):
    assert message in fails(capsys, ["emulate", *argv])


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["eval", "--controller", ""],
            ("argument --controller: expected p, pd or an agent file, got an empty string"),
        ),
        (["tui", "--controller", ""], "argument --controller: expected p, pd or an agent file"),
        (
            ["export-policy", "", "--out", "p.h"],
            "expected p, pd or an agent file, got an empty string",
        ),
        (
            ["eval", "--track", ""],
            "argument --track: expected a track name or file, got an empty string",
        ),
        (
            ["train", "--controller", "sa-mimo", "--track", ""],
            "argument --track: expected a track name",
        ),
        (["reproduce", "--eval-track", ""], "argument --eval-track: expected a track name or file"),
        (
            ["eval", "--robot", ""],
            ("argument --robot: expected a robot profile name or file, got an empty string"),
        ),
        (["eval", "--log", ""], "argument --log: expected a log file path, got an empty string"),
        (["emulate", "--log", ""], "argument --log: expected a log file path, got an empty string"),
    ],
)
def test_empty_names_are_refused(capsys, argv, message):
    assert message in fails(capsys, argv)


def test_a_bad_baud_typed_where_no_parser_checks_it_is_a_usage_error(profile):
    """The TUI's address field reaches hil.options.setup.device without argparse."""
    from devices.world.tracks import resolve_track
    from hil.errors import UsageError
    from hil.options import setup

    with pytest.raises(UsageError, match="bad baud rate 'abc' in serial:/dev/ptmx@abc"):
        setup.device("serial:/dev/ptmx@abc", profile, resolve_track("paper-train"))


@pytest.mark.parametrize(
    "url", ["socket://nohost:99999", "socket://", "socket://host:abc", "socket://:5000"]
)
def test_a_malformed_socket_url_is_named_before_pyserial_sees_it(url):
    with pytest.raises(
        ValueError, match=rf"bad socket URL in serial:{url} \(expected socket://HOST:PORT"
    ):
        parse_port(url)
    assert parse_port("socket://127.0.0.1:5000@9600") == ("socket://127.0.0.1:5000", 9600)
