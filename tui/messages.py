"""What a run's worker thread tells the screen, as Textual messages
(post_message is the one thread-safe way into a widget). A worker posts
them to the panel its run shows in, in order; those the panel does not
handle bubble up to the app, whose reactive attributes the lines under the
tabs are bound to. So a run's last word (its state) arrives after all it
showed before."""

from __future__ import annotations

from textual.message import Message

from tui.connection import ConnectionView


class RunStatus(Message):
    """The run's state and the status line's message; None leaves either as
    it is. `suffix` is added to the message as it is then (a stop's reason,
    said by the key that stopped, then where to resume); `replacing` sets
    the message only while it is that one (the first run's compile note,
    once the run shows progress)."""

    def __init__(
        self,
        state: str | None = None,
        message: str | None = None,
        suffix: str = "",
        replacing: str | None = None,
    ) -> None:
        super().__init__()
        self.state, self.message, self.suffix, self.replacing = state, message, suffix, replacing


class ConnectionChanged(Message):
    """The connection's state, device or message changed (tui.connection)."""

    def __init__(self, view: ConnectionView) -> None:
        super().__init__()
        self.view = view


class LinkUpdated(Message):
    """The link's counters and the loop's rate, as the readout shows them."""

    def __init__(self, text: str) -> None:
        super().__init__()
        self.text = text


class RecordingUpdated(Message):
    """The log's name, size and messages so far, as the line shows them."""

    def __init__(self, text: str) -> None:
        super().__init__()
        self.text = text
