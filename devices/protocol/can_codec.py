"""Protocol messages as CAN frames, from the DBC file devices/protocol/hil.dbc (read
with cantools), so the definitions firmware and tools use are the ones the
bench uses.

A sensor sample does not fit in 8 bytes: it goes as HIL_SENSOR_A, _B and _C
(and _TRUTH_A/B/C with ground truth), all with the same Seq, and the
receiver assembles them. CAN carries no identity text and no error detail.
"""

from __future__ import annotations

from functools import lru_cache
from importlib import resources

import cantools

from devices.protocol import messages as m


@lru_cache(maxsize=1)
def database():
    return cantools.database.load_file(str(resources.files("devices.protocol") / "hil.dbc"))


def _frame(name: str, signals: dict) -> tuple[int, bytes]:
    # raw values: the DBC scales the duties (1e-4 a step) and names the error
    # codes for CAN tools, while the bench speaks the protocol's integers
    msg = database().get_message_by_name(name)
    return msg.frame_id, msg.encode(signals, scaling=False)


def encode(msg: m.Message) -> list[tuple[int, bytes]]:
    """The CAN frames (arbitration id, data) that carry one message."""
    seq = msg.seq & 0xFFFF
    if isinstance(msg, m.Hello):
        return [_frame("HIL_HELLO", {"Seq": seq, "Version": msg.version})]
    if isinstance(msg, m.Info):
        return [
            _frame(
                "HIL_INFO",
                {
                    "Seq": seq,
                    "Version": msg.version,
                    "SensorCount": msg.sensor_count,
                    "TsUs": msg.ts_us,
                    "Capabilities": msg.capabilities,
                },
            )
        ]
    if isinstance(msg, m.EpisodeStart):
        return [
            _frame(
                "HIL_EPISODE_START", {"Seq": seq, "Direction": int(msg.reverse), "Seed": msg.seed}
            )
        ]
    if isinstance(msg, m.EpisodeReady):
        return [_frame("HIL_EPISODE_READY", {"Seq": seq})]
    if isinstance(msg, m.Sensor):
        flags = m.FLAG_TRUTH if msg.truth is not None else 0
        frames = [
            _frame(
                "HIL_SENSOR_A",
                {"Seq": seq, "Sensors": msg.sensors, "Markers": msg.markers, "Flags": flags},
            ),
            _frame("HIL_SENSOR_B", {"Seq": seq, "TimeUs": msg.time_us, "CmdSeq": msg.cmd_seq}),
            _frame("HIL_SENSOR_C", {"Seq": seq, "Sample": msg.sample}),
        ]
        if msg.truth is not None:
            x, y, heading, progress, off = msg.truth
            frames += [
                _frame("HIL_TRUTH_A", {"X": x, "Y": y}),
                _frame("HIL_TRUTH_B", {"Heading": heading, "Progress": progress}),
                _frame("HIL_TRUTH_C", {"Seq": seq, "OffTrack": off}),
            ]
        return frames
    if isinstance(msg, m.Command):
        return [
            _frame(
                "HIL_COMMAND",
                {"Seq": seq, "Left": msg.left, "Right": msg.right, "Sample": msg.sample},
            )
        ]
    if isinstance(msg, m.Stop):
        return [_frame("HIL_STOP", {"Seq": seq})]
    if isinstance(msg, m.Heartbeat):
        return [
            _frame(
                "HIL_HEARTBEAT",
                {
                    "Seq": seq,
                    "TimeUs": msg.time_us,
                    "WatchdogTrips": min(msg.watchdog_trips, 0xFFFF),
                },
            )
        ]
    if isinstance(msg, m.Error):
        return [_frame("HIL_ERROR", {"Seq": seq, "Code": msg.code})]
    raise TypeError(f"not a protocol message: {msg!r}")


class Assembler:
    """CAN frames in, messages out; counts frames it cannot use."""

    def __init__(self) -> None:
        self.parts: dict[str, dict] = {}
        self.unknown = 0
        self.malformed = 0

    def feed(self, arbitration_id: int, data: bytes) -> m.Message | None:
        db = database()
        try:
            spec = db.get_message_by_frame_id(arbitration_id)
        except KeyError:
            self.unknown += 1  # other traffic on a shared bus
            return None
        try:
            sig = spec.decode(bytes(data), decode_choices=False, scaling=False)
        except Exception:  # cantools raises several kinds on bad data
            self.malformed += 1
            return None
        name = spec.name
        if name == "HIL_HELLO":
            return m.Hello(sig["Seq"], sig["Version"])
        if name == "HIL_INFO":
            return m.Info(
                sig["Seq"],
                sig["Version"],
                sig["SensorCount"],
                sig["TsUs"],
                sig["Capabilities"],
                "CAN robot",
            )
        if name == "HIL_EPISODE_START":
            return m.EpisodeStart(sig["Seq"], bool(sig["Direction"]), sig["Seed"])
        if name == "HIL_EPISODE_READY":
            return m.EpisodeReady(sig["Seq"])
        if name == "HIL_COMMAND":
            return m.Command(sig["Seq"], sig["Left"], sig["Right"], sig["Sample"])
        if name == "HIL_STOP":
            return m.Stop(sig["Seq"])
        if name == "HIL_HEARTBEAT":
            return m.Heartbeat(sig["Seq"], sig["TimeUs"], 0, 0, sig["WatchdogTrips"])
        if name == "HIL_ERROR":
            return m.Error(sig["Seq"], sig["Code"], "")
        return self._sample(name, sig)

    def _sample(self, name: str, sig: dict) -> m.Message | None:
        if name == "HIL_SENSOR_A":
            self.parts = {"A": sig}
            return None
        part = name[len("HIL_") :]
        self.parts[part] = sig
        a = self.parts.get("A")
        if a is None:
            return None
        last = "TRUTH_C" if a["Flags"] & m.FLAG_TRUTH else "SENSOR_C"
        if part != last:
            return None
        parts, self.parts = self.parts, {}
        b, c = parts.get("SENSOR_B"), parts.get("SENSOR_C")
        seqs = {a["Seq"], (b or {}).get("Seq"), (c or {}).get("Seq")}
        truth = None
        if a["Flags"] & m.FLAG_TRUTH:
            ta, tb, tc = parts.get("TRUTH_A"), parts.get("TRUTH_B"), parts.get("TRUTH_C")
            if ta is None or tb is None or tc is None:
                self.malformed += 1
                return None
            seqs.add(tc["Seq"])
            truth = (ta["X"], ta["Y"], tb["Heading"], tb["Progress"], tc["OffTrack"])
        if b is None or c is None or len(seqs) != 1:
            self.malformed += 1  # parts of different samples: a frame was lost
            return None
        return m.Sensor(
            a["Seq"], b["TimeUs"], a["Sensors"], a["Markers"], b["CmdSeq"], c["Sample"], truth
        )
