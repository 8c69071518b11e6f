"""The live view: the log's channels streamed to Foxglove while the run goes
on, over Foxglove's WebSocket protocol, by Foxglove's own SDK (`foxglove-sdk`,
the `foxglove` extra). It runs in the recorder's process beside the MCAP
writer (logs.recorder_process), so the bench's loop does no work for it.

Every message the recorder writes is handed to the SDK as the same JSON bytes,
on a channel of the same topic and JSON schema, at the same log time. The SDK
queues each client's messages and drops a slow client's oldest (its message
backlog): a client never holds up the recorder, so never the bench, and the
MCAP file still gets everything.
"""

from __future__ import annotations

import time

from logs.schemas import TOPICS, schema_bytes

DEFAULT_PORT = 8765  # Foxglove's default for a WebSocket connection
DEFAULT_HOST = "127.0.0.1"  # this machine only, unless told otherwise
# written once, at a run's start, and drawn for the whole run: a client that
# connects later would never see the track or the robot's body, so each new
# subscriber is sent the last of each again (to every subscriber: a repeated
# SceneUpdate replaces its entities, so the others see no change)
LATCHED = ("/track", "/robot")
# the SDK's stop drops what its clients have not yet been sent: with a
# subscriber, the server stays up this long after the run's last message, for
# a backlog (1024 messages at most) to go out (loopback takes milliseconds)
LINGER_S = 0.5
INSTALL = "pip install 'hil[foxglove]' (or pip install foxglove-sdk)"


class LiveError(Exception):
    """The live view cannot start: the SDK is missing, or the address is taken."""


def ws_url(host: str, port: int) -> str:
    return f"ws://{'localhost' if host == DEFAULT_HOST else host}:{port}"


class LiveServer:
    """A Foxglove WebSocket server of the log's channels; `channels` maps each
    topic to the channel id the recorder writes it under."""

    def __init__(self, host: str, port: int, channels: dict[str, int]) -> None:
        try:
            import foxglove
            from foxglove.websocket import ServerListener
        except ImportError:
            raise LiveError(f"--foxglove: the Foxglove SDK is not installed: {INSTALL}") from None
        self.context = foxglove.Context()  # ours alone: nothing else logs to these sinks
        self.channels = {}  # recorder's channel id -> the SDK's channel
        for topic, channel_id in channels.items():
            schema = foxglove.Schema(
                name=TOPICS[topic], encoding="jsonschema", data=schema_bytes(TOPICS[topic])
            )
            self.channels[channel_id] = foxglove.Channel(
                topic, schema=schema, message_encoding="json", context=self.context
            )
        # the channel's own log (BaseChannel.log, typed in the SDK's stubs): a
        # fifth of Channel.log's time, whose checks are for dicts and strings,
        # and this is per message (benchmarks/live_overhead.py)
        self.log = {k: c.base.log for k, c in self.channels.items()}
        self.latched = frozenset(channels[t] for t in LATCHED if t in channels)
        self.latest: dict[int, tuple[bytes, int]] = {}  # latched channel id -> data, log time
        self.messages = 0
        self.subscriptions = 0  # clients' subscriptions now (any channel)
        by_sdk_id = {c.id(): k for k, c in self.channels.items() if k in self.latched}
        live = self

        class Subscribers(ServerListener):
            def on_subscribe(self, client, channel) -> None:
                live.subscriptions += 1
                k = by_sdk_id.get(channel.id)
                if k is not None and k in live.latest:
                    live.log[k](*live.latest[k])

            def on_unsubscribe(self, client, channel) -> None:  # also at a disconnect
                live.subscriptions -= 1

        try:
            self.server = foxglove.start_server(
                name="hil",
                host=host,
                port=port,
                context=self.context,
                server_listener=Subscribers(),
            )
        except RuntimeError as exc:  # the SDK's words: the port is taken, no such host
            reason = str(exc).removeprefix("FoxgloveError: ").removeprefix("Failed to bind port: ")
            advice = (
                "choose another port (--foxglove PORT; 0: any free one)"
                if "in use" in reason
                else "check --foxglove-host"
            )
            raise LiveError(
                f"--foxglove {port}: cannot listen on {host}:{port}:"
                f" {reason[:1].lower()}{reason[1:]}; {advice}"
            ) from None
        self.port = self.server.port  # the one bound, when asked for 0 (any)

    def send(self, channel_id: int, data: bytes, t_ns: int) -> None:
        """One message, as the recorder writes it."""
        self.messages += 1
        if channel_id in self.latched:
            self.latest[channel_id] = (data, t_ns)
        self.log[channel_id](data, t_ns)

    def stop(self) -> None:
        """Close the server (its clients see the connection close), once the
        last messages had their time to reach a subscriber."""
        if self.subscriptions > 0:
            time.sleep(LINGER_S)
        self.server.stop()
