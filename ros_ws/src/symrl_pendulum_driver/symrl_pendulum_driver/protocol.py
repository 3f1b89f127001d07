"""The pendulum device protocol, version 1: framing, CRC, message layouts, parser.

Pure Python, no ROS import: the driver, the emulator and the tests share it, and
the package README is its specification for firmware authors. Keep the two in
step: test_protocol.py checks the README's test vectors against this code.

Frame (all multi-byte fields little-endian, floats IEEE-754 binary32):

    0     0xA5            start of frame, byte 1
    1     0x5A            start of frame, byte 2
    2     LEN             payload length N, 0..MAX_PAYLOAD
    3     LEN ^ 0xFF      length check: rejects false starts found inside noise
    4     TYPE            message type
    5..6  SEQ             sequence number, u16, per direction, +1 per frame sent
    7..   PAYLOAD         N bytes
    7+N   CRC             u16, CRC-16/CCITT-FALSE over bytes 2 .. 6+N

The parser never raises on bad input: it counts what it throws away and
resynchronises on the next start-of-frame.
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass, field
from enum import IntEnum, IntFlag

PROTOCOL_VERSION = 1

SOF = b"\xa5\x5a"
HEADER_SIZE = 7  # SOF(2) LEN LEN^FF TYPE SEQ(2)
CRC_SIZE = 2
FRAME_OVERHEAD = HEADER_SIZE + CRC_SIZE
# Largest payload of version 1 is HELLO_ACK (28 bytes); 64 leaves room to grow
# while keeping a false start cheap (at most 73 bytes are waited for).
MAX_PAYLOAD = 64

SEQ_MODULO = 1 << 16
SETPOINT_SEQ_NONE = 0xFFFF  # telemetry: no set-point applied over the interval


class MsgType(IntEnum):
    # host -> device
    HELLO = 0x01
    CONFIG = 0x02
    START = 0x03
    STOP = 0x04
    SETPOINT = 0x05
    ESTOP = 0x06
    CLEAR_ESTOP = 0x07
    # device -> host
    HELLO_ACK = 0x81
    CONFIG_ACK = 0x82
    ACK = 0x83
    TELEMETRY = 0x90


class Flags(IntFlag):
    """Telemetry status flags: each is set if the condition held at any time
    during the interval that ended at the sample."""

    NONE = 0
    WATCHDOG = 0x0001  # device watchdog tripped: no SETPOINT within watchdog_us
    LIMIT = 0x0002  # a set-point was clipped to [u_min, u_max]
    ESTOP = 0x0004  # e-stop latched (ESTOP frame or hardware button)
    FAULT = 0x0008  # hardware fault (driver stage, encoder); voltage forced to 0
    RX_ERROR = 0x0010  # the device rejected a bad frame (CRC/length) in the interval


class SetpointMode(IntFlag):
    LATCHED = 0x00  # applied from the next sample tick (zero-order hold)
    IMMEDIATE = 0x01  # applied at once, replacing any pending set-point


class Result(IntEnum):
    """ACK result codes."""

    OK = 0
    BAD_VERSION = 1
    BAD_ARGUMENT = 2
    NOT_READY = 3  # no HELLO yet / not streaming
    ESTOP_ENGAGED = 4  # CLEAR_ESTOP refused: hardware e-stop still pressed
    UNKNOWN_TYPE = 5
    BUSY = 6  # CONFIG while streaming
    BAD_LENGTH = 7


class ProtocolError(ValueError):
    """A well-framed message whose content is not valid for its type."""


# --- CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, xorout 0 ----
# check value: crc16_ccitt(b"123456789") == 0x29B1. binascii.crc_hqx is this CRC
# (the CCITT polynomial, MSB first, no final xor) with the initial value given.


def crc16_ccitt(data: bytes, crc: int = 0xFFFF) -> int:
    return binascii.crc_hqx(data, crc)


# --- frames -------------------------------------------------------------------


@dataclass(frozen=True)
class Frame:
    type: int
    seq: int
    payload: bytes


def encode_frame(msg_type: int, seq: int, payload: bytes = b"") -> bytes:
    if not 0 <= msg_type <= 0xFF:
        raise ValueError(f"message type must be a byte, got {msg_type}")
    if not 0 <= seq < SEQ_MODULO:
        raise ValueError(f"sequence number must be in [0, 65535], got {seq}")
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes exceeds MAX_PAYLOAD={MAX_PAYLOAD}")
    n = len(payload)
    body = bytes((n, n ^ 0xFF, msg_type)) + struct.pack("<H", seq) + bytes(payload)
    return SOF + body + struct.pack("<H", crc16_ccitt(body))


@dataclass
class ParserStats:
    frames: int = 0  # frames that passed the CRC
    crc_errors: int = 0  # complete frames whose CRC did not match
    length_errors: int = 0  # start-of-frame with a bad LEN / LEN^FF pair
    garbage_bytes: int = 0  # bytes discarded while hunting for a frame start

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class FrameParser:
    """Streaming frame parser: feed it bytes as they arrive, get whole frames.

    Bad input never raises. After a CRC or length error the parser restarts its
    search one byte after the rejected start, so a good frame that follows a
    corrupted one (or hides inside its claimed length) is still found.
    """

    max_payload: int = MAX_PAYLOAD
    stats: ParserStats = field(default_factory=ParserStats)

    def __post_init__(self):
        self._buf = bytearray()

    @property
    def pending(self) -> int:
        """Bytes held back, waiting for the rest of a frame."""
        return len(self._buf)

    def reset(self) -> None:
        self._buf.clear()

    def feed(self, data: bytes) -> list[Frame]:
        buf = self._buf
        buf.extend(data)
        frames: list[Frame] = []
        while True:
            start = buf.find(SOF)
            if start < 0:
                # Keep a trailing 0xA5: it may be the first half of a start.
                keep = 1 if buf[-1:] == SOF[:1] else 0
                self.stats.garbage_bytes += len(buf) - keep
                del buf[: len(buf) - keep]
                return frames
            if start:
                self.stats.garbage_bytes += start
                del buf[:start]
            if len(buf) < HEADER_SIZE:
                return frames
            n, n_check = buf[2], buf[3]
            if n ^ 0xFF != n_check or n > self.max_payload:
                self.stats.length_errors += 1
                self._skip_one()
                continue
            total = FRAME_OVERHEAD + n
            if len(buf) < total:
                return frames
            body = bytes(buf[2 : HEADER_SIZE + n])
            (crc,) = struct.unpack_from("<H", buf, HEADER_SIZE + n)
            if crc != crc16_ccitt(body):
                self.stats.crc_errors += 1
                self._skip_one()
                continue
            (seq,) = struct.unpack_from("<H", buf, 5)
            frames.append(Frame(type=buf[4], seq=seq, payload=bytes(buf[HEADER_SIZE : HEADER_SIZE + n])))
            self.stats.frames += 1
            del buf[:total]

    def _skip_one(self) -> None:
        self.stats.garbage_bytes += 1
        del self._buf[:1]


# --- sequence numbers ---------------------------------------------------------


class SeqCounter:
    """The sender's side: 0, 1, ..., 65535, 0, ..."""

    def __init__(self, start: int = 0):
        self._next = start % SEQ_MODULO

    def next(self) -> int:
        seq = self._next
        self._next = (seq + 1) % SEQ_MODULO
        return seq

    def reset(self) -> None:
        self._next = 0


class SeqTracker:
    """The receiver's side: counts frames missing between consecutive seqs.

    A serial line neither reorders nor duplicates, so any jump forward is loss.
    A repeated or backward seq (a device that restarted without a HELLO) is
    counted as ``out_of_order``, not as loss, and the count restarts from it.
    """

    def __init__(self):
        self.lost = 0
        self.out_of_order = 0
        self._last: int | None = None

    def reset(self) -> None:
        self._last = None

    def observe(self, seq: int) -> int:
        """Record a received seq; return how many frames were lost just before it."""
        if self._last is None:
            self._last = seq
            return 0
        gap = (seq - self._last - 1) % SEQ_MODULO
        if gap >= SEQ_MODULO // 2:  # seq <= last: repeated, or the sender restarted
            self.out_of_order += 1
            self._last = seq
            return 0
        self._last = seq
        self.lost += gap
        return gap


# --- messages -----------------------------------------------------------------


def _check_len(payload: bytes, size: int, what: str) -> None:
    if len(payload) != size:
        raise ProtocolError(f"{what} payload must be {size} bytes, got {len(payload)}")


@dataclass(frozen=True)
class Hello:
    """host -> device: open a session; the device stops streaming and resets its seq."""

    protocol_version: int = PROTOCOL_VERSION
    TYPE = MsgType.HELLO
    FORMAT = struct.Struct("<B")

    def pack(self) -> bytes:
        return self.FORMAT.pack(self.protocol_version)

    @classmethod
    def unpack(cls, payload: bytes) -> "Hello":
        _check_len(payload, cls.FORMAT.size, "HELLO")
        return cls(*cls.FORMAT.unpack(payload))


@dataclass(frozen=True)
class HelloAck:
    """device -> host: who the device is."""

    protocol_version: int
    firmware_version: int
    counts_per_rev: int  # encoder resolution the firmware knows of; 0 = unknown
    v_max: float  # largest |voltage| the power stage can apply
    name: str
    TYPE = MsgType.HELLO_ACK
    FORMAT = struct.Struct("<BBHIf16s")

    def pack(self) -> bytes:
        name = self.name.encode("ascii", "replace")[:16]
        return self.FORMAT.pack(self.protocol_version, 0, self.firmware_version, self.counts_per_rev, self.v_max, name)

    @classmethod
    def unpack(cls, payload: bytes) -> "HelloAck":
        _check_len(payload, cls.FORMAT.size, "HELLO_ACK")
        version, _reserved, fw, cpr, v_max, name = cls.FORMAT.unpack(payload)
        return cls(version, fw, cpr, v_max, name.rstrip(b"\0").decode("ascii", "replace"))


@dataclass(frozen=True)
class Config:
    """host -> device CONFIG, and device -> host CONFIG_ACK (the values accepted)."""

    ts_us: int  # sampling period
    watchdog_us: int  # zero the voltage this long after the last SETPOINT
    u_min: float  # set-point limits in V; must contain 0
    u_max: float
    FORMAT = struct.Struct("<IIff")

    def pack(self) -> bytes:
        return self.FORMAT.pack(self.ts_us, self.watchdog_us, self.u_min, self.u_max)

    @classmethod
    def unpack(cls, payload: bytes) -> "Config":
        _check_len(payload, cls.FORMAT.size, "CONFIG")
        return cls(*cls.FORMAT.unpack(payload))


@dataclass(frozen=True)
class Setpoint:
    """host -> device: the voltage to apply."""

    voltage: float
    mode: int = SetpointMode.LATCHED
    TYPE = MsgType.SETPOINT
    FORMAT = struct.Struct("<fB")

    def pack(self) -> bytes:
        return self.FORMAT.pack(self.voltage, int(self.mode))

    @classmethod
    def unpack(cls, payload: bytes) -> "Setpoint":
        _check_len(payload, cls.FORMAT.size, "SETPOINT")
        voltage, mode = cls.FORMAT.unpack(payload)
        return cls(voltage, mode)


@dataclass(frozen=True)
class Ack:
    """device -> host: answer to CONFIG (on error), START, STOP, ESTOP, CLEAR_ESTOP,
    and to any frame of unknown type or wrong length."""

    acked_type: int
    result: int
    acked_seq: int
    TYPE = MsgType.ACK
    FORMAT = struct.Struct("<BBH")

    def pack(self) -> bytes:
        return self.FORMAT.pack(self.acked_type, self.result, self.acked_seq)

    @classmethod
    def unpack(cls, payload: bytes) -> "Ack":
        _check_len(payload, cls.FORMAT.size, "ACK")
        return cls(*cls.FORMAT.unpack(payload))


@dataclass(frozen=True)
class Telemetry:
    """device -> host, once per Ts while streaming."""

    sample: int  # sample index since START, 0 first
    t_us: int  # device clock at the sampling instant, us, wraps at 2**32
    count: int  # encoder count, cumulative, raw (device zero and direction)
    u_applied: float  # mean voltage applied over the interval that ended here
    flags: int  # Flags
    setpoint_seq: int  # SEQ of the SETPOINT in force at the end of the interval
    rx_errors: int  # device's count of rejected frames, wraps at 2**16
    TYPE = MsgType.TELEMETRY
    FORMAT = struct.Struct("<IIifHHHH")

    def pack(self) -> bytes:
        return self.FORMAT.pack(
            self.sample & 0xFFFFFFFF,
            self.t_us & 0xFFFFFFFF,
            self.count,
            self.u_applied,
            int(self.flags),
            self.setpoint_seq,
            self.rx_errors & 0xFFFF,
            0,
        )

    @classmethod
    def unpack(cls, payload: bytes) -> "Telemetry":
        _check_len(payload, cls.FORMAT.size, "TELEMETRY")
        sample, t_us, count, u, flags, sp_seq, rx_err, _reserved = cls.FORMAT.unpack(payload)
        return cls(sample, t_us, count, u, flags, sp_seq, rx_err)


EMPTY_TYPES = (MsgType.START, MsgType.STOP, MsgType.ESTOP, MsgType.CLEAR_ESTOP)

_DECODERS = {
    MsgType.HELLO: Hello.unpack,
    MsgType.HELLO_ACK: HelloAck.unpack,
    MsgType.CONFIG: Config.unpack,
    MsgType.CONFIG_ACK: Config.unpack,
    MsgType.SETPOINT: Setpoint.unpack,
    MsgType.ACK: Ack.unpack,
    MsgType.TELEMETRY: Telemetry.unpack,
}


def decode(frame: Frame):
    """The message a frame carries, or ProtocolError naming what is wrong.

    Frames of the empty types (START, STOP, ESTOP, CLEAR_ESTOP) decode to None.
    """
    try:
        msg_type = MsgType(frame.type)
    except ValueError:
        raise ProtocolError(f"unknown message type 0x{frame.type:02x}") from None
    if msg_type in EMPTY_TYPES:
        _check_len(frame.payload, 0, msg_type.name)
        return None
    return _DECODERS[msg_type](frame.payload)


__all__ = [
    "Ack",
    "Config",
    "EMPTY_TYPES",
    "FRAME_OVERHEAD",
    "Flags",
    "Frame",
    "FrameParser",
    "HEADER_SIZE",
    "Hello",
    "HelloAck",
    "MAX_PAYLOAD",
    "MsgType",
    "PROTOCOL_VERSION",
    "ParserStats",
    "ProtocolError",
    "Result",
    "SEQ_MODULO",
    "SETPOINT_SEQ_NONE",
    "SOF",
    "SeqCounter",
    "SeqTracker",
    "Setpoint",
    "SetpointMode",
    "Telemetry",
    "crc16_ccitt",
    "decode",
    "encode_frame",
]
