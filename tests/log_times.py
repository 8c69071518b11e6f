"""Reading a log's messages back as the mcap library gives them in FILE order
(what `mcap doctor --strict-message-order` checks), for the log-time tests."""

import orjson
from mcap.reader import make_reader


def in_file_order(path) -> list[tuple[str, int, dict]]:
    """(topic, log time, payload) of every message, in the order of the file."""
    with open(path, "rb") as f:
        return [
            (channel.topic, message.log_time, orjson.loads(message.data))
            for _, channel, message in make_reader(f).iter_messages(log_time_order=False)
        ]


def steps_back(messages) -> list[tuple[int, str, int, int]]:
    """Each message logged earlier than the one before it in the file: (its
    index, topic, its log time, the one before's)."""
    return [
        (k, messages[k][0], messages[k][1], messages[k - 1][1])
        for k in range(1, len(messages))
        if messages[k][1] < messages[k - 1][1]
    ]


def assert_in_log_time_order(path) -> list[tuple[str, int, dict]]:
    messages = in_file_order(path)
    assert messages, f"{path}: no messages"
    back = steps_back(messages)
    assert not back, (
        f"{path}: {len(back)} of {len(messages)} messages logged before the one before them, first {back[:3]}"
    )
    return messages


def episodes_frames(messages) -> dict[tuple[int, int], list[tuple[int, dict]]]:
    """(run, episode) -> the (log time, payload) of its /sensor frames, in file order."""
    out: dict = {}
    for topic, t, p in messages:
        if topic == "/sensor":
            out.setdefault((p["run"], p["episode"]), []).append((t, p))
    return out
