"""--foxglove: the log's channels live over Foxglove's WebSocket protocol
(logs/live.py, by foxglove-sdk), checked with a real WebSocket client
speaking that protocol to a real `hil eval`."""

from __future__ import annotations

import json
import socket
import struct
import threading

import jsonschema
import pytest
from mcap.reader import make_reader
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from hil import run_log
from hil.cli import build_parser, main
from hil.commands.tui import numbered_logs
from hil.options.log import close_log, records
from logs.schemas import TOPICS, schema_bytes

EVAL = ["eval", "--device", "sim", "--tries", "1", "--track", "paper-train"]
MESSAGE_DATA = 0x01  # the server's binary op: subscription id, timestamp, payload
SUBPROTOCOL = "foxglove.sdk.v1"  # the SDK's name for the protocol (once foxglove.websocket.v1)
WAIT_S = 15


class LiveClient:
    """Foxglove's side of the protocol: reads the server's advertised channels,
    subscribes to `topics` and keeps every message data frame until the server
    closes (the run's end)."""

    def __init__(self, port: int, topics: tuple[str, ...]) -> None:
        self.port, self.topics = port, topics
        self.channels: dict[str, dict] = {}  # topic -> its advertisement
        self.received: list[tuple[str, int, bytes]] = []  # topic, timestamp, payload
        self.got = {t: threading.Event() for t in topics}
        self.subscribed = threading.Event()
        self.failure: BaseException | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        assert self.subscribed.wait(WAIT_S), f"no subscription: {self.failure!r}"

    def _run(self) -> None:
        try:
            with connect(
                f"ws://127.0.0.1:{self.port}", subprotocols=[SUBPROTOCOL], open_timeout=WAIT_S
            ) as ws:
                while not self.channels:  # serverInfo first, then the channels
                    msg = json.loads(ws.recv(timeout=WAIT_S))
                    if msg["op"] == "advertise":
                        self.channels = {c["topic"]: c for c in msg["channels"]}
                topic_of = dict(enumerate(self.topics, 1))  # subscription id -> topic
                ws.send(
                    json.dumps(
                        {
                            "op": "subscribe",
                            "subscriptions": [
                                {"id": k, "channelId": self.channels[t]["id"]}
                                for k, t in topic_of.items()
                            ],
                        }
                    )
                )
                self.subscribed.set()
                for frame in ws:  # until the server closes: the run's end
                    if isinstance(frame, bytes) and frame[0] == MESSAGE_DATA:
                        sub, t_ns = struct.unpack_from("<IQ", frame, 1)
                        self.received.append((topic_of[sub], t_ns, frame[13:]))
                        self.got[topic_of[sub]].set()
        except ConnectionClosed:
            pass
        except BaseException as exc:  # said by the waiting test, not lost in a thread
            self.failure = exc

    def on(self, topic: str) -> list[tuple[int, bytes]]:
        return [(t, data) for tp, t, data in self.received if tp == topic]


@pytest.fixture
def watched(monkeypatch):
    """Runs a command (`hil eval`, `hil train`) in this process with a client
    that subscribes to `topics` once the run has recorded its setting (after
    RunLog.begin or TrainingLog.begin: the scene is written, no frame yet), so
    that every frame is sent after the subscription."""
    clients: list[LiveClient] = []
    topics = ["/sensor", "/track", "/episode"]

    def subscribing(begin):
        def begin_then_subscribe(self, *args, **kwargs):
            begin(self, *args, **kwargs)
            self.rec.flush()  # the scene is with the server: no one to see it yet
            client = LiveClient(self.rec.live_port, tuple(topics))
            # the latched /track reaches a client that subscribed after it was
            # sent: proof that the server has taken the subscriptions
            assert client.got["/track"].wait(WAIT_S), "the track was not sent to a late subscriber"
            clients.append(client)

        return begin_then_subscribe

    for cls in (run_log.RunLog, run_log.TrainingLog):
        monkeypatch.setattr(cls, "begin", subscribing(cls.begin))

    def run(argv: list[str], to: tuple[str, ...] | None = None) -> LiveClient:
        if to is not None:
            topics[:] = to
        assert main(argv) == 0
        assert len(clients) == 1
        clients[0].thread.join(WAIT_S)  # the server closes at the run's end
        assert not clients[0].thread.is_alive() and clients[0].failure is None
        return clients[0]

    return run


def logged(path) -> tuple[dict, dict[str, list[tuple[int, bytes]]]]:
    """The log's channels (topic -> schema name, encoding, data) and messages."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
        messages: dict[str, list[tuple[int, bytes]]] = {}
        for _, channel, message in reader.iter_messages():
            messages.setdefault(channel.topic, []).append((message.log_time, message.data))
    return channels, messages


def test_a_client_receives_the_logs_sensor_frames_with_its_schemas_and_times(watched, tmp_path):
    log = tmp_path / "run.mcap"
    client = watched([*EVAL, "--log", str(log), "--foxglove", "0"])
    schemas, messages = logged(log)
    # every channel of the log is advertised, on the same schema
    assert set(client.channels) == set(schemas) == set(TOPICS)
    for topic, ad in client.channels.items():
        assert (ad["encoding"], ad["schemaEncoding"], ad["schemaName"]) == (
            "json",
            schemas[topic].encoding,
            schemas[topic].name,
        )
        assert ad["schema"].encode() == schemas[topic].data
    # the frames came live, byte for byte and at the log's times; the run's
    # ~865 frames fit the client's backlog, so none was dropped
    live = client.on("/sensor")
    assert len(live) == len(messages["/sensor"]) > 800
    assert live == messages["/sensor"]
    frame = json.loads(live[0][1])
    assert set(frame) == set(json.loads(schemas["/sensor"].data)["properties"])
    assert frame["run"] == 1 and frame["episode"] == 1 and frame["seq"] == 0
    assert client.on("/track") == messages["/track"]  # re-sent once, as logged
    assert client.on("/episode") == messages["/episode"]  # to the run's last message


def test_with_no_log_the_live_view_still_gets_every_frame(watched, tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    client = watched([*EVAL, "--no-log", "--foxglove", "0"])
    assert not (tmp_path / "runs").exists()  # no file, not even the folder
    assert "no log kept (--no-log)" in capfd.readouterr().err
    schema = json.loads(client.channels["/sensor"]["schema"])
    assert schema == json.loads(schema_bytes("hil.SensorFrame"))
    live = client.on("/sensor")
    frames = [json.loads(data) for _, data in live]
    for frame in frames:
        jsonschema.validate(frame, schema)
    assert [f["seq"] for f in frames] == list(range(len(frames))) and len(frames) > 800
    times = [t for t, _ in live]
    assert times == sorted(times) and times[0] > 0  # the log's clock: in order
    # the try's end, the run's last message, came before the server closed
    events = [json.loads(data) for _, data in client.on("/episode")]
    assert [(e["event"], e["try"]) for e in events] == [("start", 1), ("end", 1)]
    assert events[1]["end"] == "complete" and events[1]["segments"] == 8


def test_training_streams_every_episodes_end_as_logged(watched, tmp_path):
    log = tmp_path / "train.mcap"
    # /episode and /track alone: 200 end events fit a client's backlog of
    # 1,024 messages however slowly it reads (the sampled frames would not)
    client = watched(
        [
            "train",
            "--controller",
            "sa-mimo",
            "--episodes",
            "200",
            "--no-figure",
            "--out",
            str(tmp_path / "a.npz"),
            "--log",
            str(log),
            "--foxglove",
            "0",
        ],
        to=("/track", "/episode"),
    )
    _, messages = logged(log)
    live = client.on("/episode")
    assert live == messages["/episode"]
    events = [json.loads(data) for _, data in live]  # the sampled ones' starts too
    assert {e["episode"] for e in events if e["event"] == "end"} == set(range(1, 201))


def test_a_taken_port_is_one_line_before_the_run_and_leaves_no_log(tmp_path, capfd):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        log = tmp_path / "run.mcap"
        assert main([*EVAL, "--log", str(log), "--foxglove", str(port)]) == 2
    out, err = capfd.readouterr()
    assert out == ""  # no try ran
    assert err.splitlines() == [
        f"hil eval: error: --foxglove {port}: cannot listen on 127.0.0.1:{port}: address"
        f" already in use (os error 98); choose another port (--foxglove PORT; 0: any free one)"
    ]
    assert not log.exists()


def test_an_address_that_is_not_this_machines_is_one_line(capfd):
    argv = [*EVAL, "--no-log", "--foxglove", "0", "--foxglove-host", "no-such-host.invalid"]
    assert main(argv) == 2
    (line,) = capfd.readouterr().err.splitlines()
    assert line.startswith(
        "hil eval: error: --foxglove 0: cannot listen on no-such-host.invalid:0: "
    )
    assert line.endswith("; check --foxglove-host")


def test_without_the_sdk_the_error_says_what_to_install(tmp_path, monkeypatch, capfd):
    shadow = tmp_path / "shadow" / "foxglove"  # as if foxglove-sdk were missing
    shadow.mkdir(parents=True)
    (shadow / "__init__.py").write_text("raise ImportError('no foxglove-sdk here')\n")
    monkeypatch.setenv("PYTHONPATH", str(shadow.parent))  # the recorder process imports it
    assert main([*EVAL, "--no-log", "--foxglove", "0"]) == 2
    assert capfd.readouterr().err.splitlines() == [
        "hil eval: error: --foxglove: the Foxglove SDK is not installed:"
        " pip install 'hil[foxglove]' (or pip install foxglove-sdk)"
    ]


@pytest.mark.parametrize(
    "argv, port",
    [([], None), (["--foxglove"], 8765), (["--foxglove", "0"], 0), (["--foxglove", "9000"], 9000)],
)
def test_the_option_and_its_default_port(argv, port):
    for command in ("eval", "train", "tui"):
        args = build_parser().parse_args(
            [command, *(["--controller", "sa-mimo"] if command == "train" else []), *argv]
        )
        assert (args.foxglove, args.foxglove_host) == (port, "127.0.0.1")


def test_the_tui_streams_each_run_it_records_even_with_no_log(tmp_path):
    args = build_parser().parse_args(["tui", "--log", str(tmp_path / "s.mcap"), "--foxglove", "0"])
    factory = numbered_logs(args)
    recorders = [factory("first"), factory("second")]
    try:
        assert [r.path.name for r in recorders] == ["s.mcap", "s-2.mcap"]
        assert all(r.live_port for r in recorders)  # --log PATH-2 keeps --foxglove
        client = LiveClient(recorders[1].live_port, ("/sensor",))
        assert "/sensor" in client.channels
    finally:
        for r in recorders:
            close_log(r)
    no_log = build_parser().parse_args(["tui", "--no-log", "--foxglove"])
    assert records(no_log) and not records(build_parser().parse_args(["tui", "--no-log"]))
